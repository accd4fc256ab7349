"""``stagecell launch-file SCENARIO``: a ROS 2 Python launch description of the cell, for a full ROS 2 install.

The file starts the nodes ``stagecell launch SCENARIO --layout LAYOUT`` starts, made by the same function
(:func:`stage_cell.engine.ros.cell_nodes`): the same node names, namespaces and ``ros__parameters`` (written at
launch time to ``RUN/params/<label>.yaml`` exactly as the launcher writes them,
:func:`~stage_cell.launch.process_group.params_document`), the same composed processes with the same host
manifests (``RUN/hosts/<process>.yaml``, :func:`~stage_cell.launch.process_group.host_manifest`) and the recorder
in a process of its own. A node of its own process is a ``launch_ros.actions.Node`` of package ``stage_cell`` whose
executable is the console script of its module (setup.py; an installed package puts them in ``lib/stage_cell``); a
composed process is a ``launch.actions.ExecuteProcess`` of the node host (``stagecell-host MANIFEST``). No
remappings: the cell's topic names are its nodes' own (namespaces and parameters).

The ``launch`` and ``launch_ros`` packages are not installable here (they are not on PyPI for Jazzy), so the file
is for a full ROS 2 install with both packages built in a colcon workspace (scripts/colcon_build.sh); the project's
own launcher (``stagecell launch``, :mod:`stage_cell.launcher`) is what is tested, and the file is checked against
its node list (test/unit/test_launch_file.py) with stand-ins for ``launch``.

What ``ros2 launch`` does not do that ``stagecell launch`` does, and what the file keeps of it:

- Readiness (:mod:`.readiness`): the launcher waits for every node's ``READY <name>`` line and fails naming the
  nodes that are not ready within the start-up timeout. ``ros2 launch`` starts the processes and waits for nothing;
  the lockstep itself still never advances with a missing input (the nodes' own ``startup_timeout_s`` and
  ``input_timeout_s`` end a run that does not start or stalls, with an error naming the topic and tick).
- Supervision and stop policy (:mod:`.stop_policy`): the launcher stops the cell when any process exits and stops
  the recorder after the others (SIGTERM, a grace period, SIGKILL). The file shuts the launch down when any of its
  processes exits and when the recorder prints ``COMPLETE`` (the end of a run, as the launcher does); the shutdown
  signals every process at once (launch's own SIGINT, SIGTERM, SIGKILL escalation): no recorder-last order.
  A Ctrl-C does not stop the cell at a tick (:mod:`.stop_tick`, which the launcher decides): the bag is closed
  and readable, but its topics end where each stood.
- Domain (:mod:`.domain`): the launcher leases a free ``ROS_DOMAIN_ID`` with localhost-only discovery and the
  cell's Fast DDS discovery profile. The file does the same when ``stage_cell`` is importable by ``ros2 launch``
  (it is, in the workspace's install space) and ``ROS_DOMAIN_ID`` is not set; the lease lasts as long as the
  launch. Otherwise the cell runs in the user's domain, where two cells hear each other.
- CPU pinning (:func:`stage_cell.engine.ros.cpu_sets`), the per-node logs of the nodes of their own processes
  (they go to launch's log and screen; a composed process's nodes still write ``RUN/logs/<label>.log``), the moves
  that ``stagecell run`` sends over ``~/move`` (``stagecell launch`` sends none either) and ``--interactive``.

The run folder is ``$STAGECELL_RUN_DIR``, else ``$STAGECELL_RUNS/<stamp>-<scenario>`` (default root ``runs``);
the parameters are the launcher's, the scenario file named by its absolute path where the file was generated.
"""

from __future__ import annotations

import pprint
import textwrap
from importlib import metadata
from pathlib import Path

from stage_cell.engine.layouts import DEFAULT_LAYOUT, LAYOUTS
from stage_cell.launch.process_group import HOST_MODULE, NodeProcess, host_manifest, params_document
from stage_cell.launch.spec import NodeSpec
from stage_cell.scenario import Scenario

__all__ = ["CAVEAT", "RUN_DIR_MARK", "executables", "launch_file", "launch_nodes"]

PACKAGE = "stage_cell"
#: Stands for the run folder in the paths of the node list; the launch file replaces it when it runs.
RUN_DIR_MARK = "@RUN_DIR@"
#: One paragraph for --help and the file's docstring.
CAVEAT = ("The launch and launch_ros packages are not installable here (not on PyPI for Jazzy): the file is for a "
          "full ROS 2 install (both packages built in a colcon workspace, scripts/colcon_build.sh). It starts the "
          "nodes, parameters and processes of `stagecell launch`, but ros2 launch has no readiness handshake (it "
          "waits for no READY line), no stop at a tick and no recorder-last stop (a shutdown signals every process "
          "at once); the file shuts down when any process exits or the recorder says COMPLETE, and leases a ROS "
          "domain of its own when stage_cell is importable and ROS_DOMAIN_ID is unset. No CPU pinning.")


def launch_nodes(scenario: Scenario, layout: str = DEFAULT_LAYOUT) -> list[NodeSpec]:
    """The node list of ``stagecell launch SCENARIO --layout LAYOUT`` (its default options, no pinning), with the
    run folder as :data:`RUN_DIR_MARK`."""
    from stage_cell.engine.ros import CellOptions, cell_nodes

    if layout not in LAYOUTS:
        raise ValueError(f"unknown layout {layout!r}; layouts are {', '.join(LAYOUTS)}")
    # as cmd_launch builds them without --interactive: the scenario's own trajectory, as fast as possible
    options = CellOptions(interactive=False, max_real_time_factor=0.0, timeout_s=10.0, network=False, layout=layout,
                          intra_process=True, step_together=True, pin_cpus=False)
    return cell_nodes(scenario, Path(RUN_DIR_MARK) / "bag", options)


def executables() -> dict[str, str]:
    """Module -> the console script of package ``stage_cell`` that runs it (its ``main``), from the installed
    package's entry points (setup.py); the first script of a module wins."""
    found: dict[str, str] = {}
    try:
        points = metadata.distribution(PACKAGE).entry_points
    except metadata.PackageNotFoundError:
        return found
    for point in points:
        if point.group == "console_scripts" and point.value.endswith(":main"):
            found.setdefault(point.value.split(":", 1)[0], point.name)
    return found


def _plan(nodes: list[NodeSpec]) -> tuple[list[dict], dict[str, dict]]:
    """The processes to start: the nodes of their own processes, and the manifest of each composed process."""
    run_dir = Path(RUN_DIR_MARK)
    scripts = executables()
    own: list[dict] = []
    composed: dict[str, list[NodeProcess]] = {}
    for spec in nodes:
        member = NodeProcess(spec, run_dir)
        if spec.process:
            composed.setdefault(spec.process, []).append(member)
        own.append({
            "label": spec.label, "name": spec.name, "namespace": spec.ros_namespace, "module": spec.module,
            "executable": scripts.get(spec.module, ""), "process": spec.process, "recorder": spec.stop_last,
            "params_file": str(member.params_path), "log_file": str(member.log_path),
            "params": params_document(spec),
        })
    hosts = {process: host_manifest(process, members) for process, members in composed.items()}
    return own, hosts


def launch_file(scenario: Scenario, layout: str = DEFAULT_LAYOUT) -> str:
    """The text of the launch description (Python) of ``scenario`` in ``layout``."""
    nodes, hosts = _plan(launch_nodes(scenario, layout))
    host_script = executables().get(HOST_MODULE, "stagecell-host")
    command = f"stagecell launch-file {scenario.name} --layout {layout}"
    caveat = "\n".join(textwrap.wrap(CAVEAT, 112))
    return _TEMPLATE.format(
        command=command, scenario=scenario.name, layout=layout, caveat=caveat,
        scenario_literal=repr(scenario.name), layout_literal=repr(layout), mark=repr(RUN_DIR_MARK),
        package=repr(PACKAGE), host_script=repr(host_script), host_module=repr(HOST_MODULE),
        nodes=pprint.pformat(nodes, width=116, sort_dicts=False),
        hosts=pprint.pformat(hosts, width=116, sort_dicts=False),
    )


_TEMPLATE = '''\
"""ROS 2 launch description of the stage cell, scenario {scenario}, layout {layout}.

Generated by `{command}` from the node list `stagecell launch` starts
(stage_cell.engine.ros.cell_nodes); regenerate it after a change of the scenario or of the cell.

    ros2 launch ./cell.launch.py          (after sourcing the workspace's install/setup.sh)

{caveat}

The run folder: $STAGECELL_RUN_DIR, else $STAGECELL_RUNS/<stamp>-<scenario> (default root: runs).
"""

import os
import time
from pathlib import Path

import yaml
from launch import LaunchDescription
from launch.actions import ExecuteProcess, LogInfo, RegisterEventHandler, SetEnvironmentVariable, Shutdown
from launch.event_handlers import OnProcessIO
from launch_ros.actions import Node
from launch_ros.substitutions import ExecutableInPackage

SCENARIO = {scenario_literal}
LAYOUT = {layout_literal}
PACKAGE = {package}
HOST_EXECUTABLE = {host_script}
HOST_MODULE = {host_module}
#: stands for the run folder in NODES and HOSTS
RUN_DIR_MARK = {mark}
#: every node: its ROS name and namespace, the console script (or module) that runs it, its composed process
#: ("": a process of its own), its params file's contents and its files in the run folder
NODES = {nodes}
#: the manifest of each composed process (stage_cell.nodes.host)
HOSTS = {hosts}

_lease = None  # the leased ROS domain, held while this launch runs


def _in_run_dir(value, run_dir):
    if isinstance(value, str):
        return value.replace(RUN_DIR_MARK, str(run_dir))
    if isinstance(value, list):
        return [_in_run_dir(v, run_dir) for v in value]
    if isinstance(value, dict):
        return {{k: _in_run_dir(v, run_dir) for k, v in value.items()}}
    return value


def _run_dir():
    given = os.environ.get("STAGECELL_RUN_DIR")
    root = Path(os.environ.get("STAGECELL_RUNS", "runs"))
    path = Path(given) if given else root / f"{{time.strftime('%Y%m%d-%H%M%S')}}-{{SCENARIO}}"
    for folder in ("params", "logs", "hosts"):
        (path / folder).mkdir(parents=True, exist_ok=True)
    return path.resolve()


def _domain(run_dir):
    """A ROS domain of the cell's own (stage_cell.launch.domain), unless ROS_DOMAIN_ID is set."""
    global _lease
    try:
        from stage_cell.launch.domain import DISCOVERY_PROFILE, PROFILE_VARIABLES, lease_domain
    except ImportError:
        return [LogInfo(msg="stage_cell is not importable: the cell runs in the user's ROS domain")]
    _lease = lease_domain(SCENARIO, run_dir)
    settings = {{"ROS_DOMAIN_ID": str(_lease.domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": _lease.discovery}}
    if not any(os.environ.get(name) for name in PROFILE_VARIABLES):
        settings[PROFILE_VARIABLES[0]] = str(DISCOVERY_PROFILE)
    actions = [SetEnvironmentVariable(name, value) for name, value in settings.items()]
    return actions + [LogInfo(msg=_lease.describe())]


def _on_recorder_output(event):
    if b"COMPLETE bag_recorder" in event.text:
        return [Shutdown(reason="the recorder holds every topic to the run's last tick")]
    return None


def generate_launch_description():
    run_dir = _run_dir()
    actions = _domain(run_dir)
    actions.append(LogInfo(msg=f"stage cell {{SCENARIO}} ({{LAYOUT}}): run folder {{run_dir}}"))
    for node in NODES:
        Path(_in_run_dir(node["params_file"], run_dir)).write_text(
            yaml.safe_dump(_in_run_dir(node["params"], run_dir), sort_keys=False, default_flow_style=False))
    for node in NODES:
        if node["process"]:
            continue
        params_file = _in_run_dir(node["params_file"], run_dir)
        exited = Shutdown(reason=f"node {{node['label']}} exited")
        if node["executable"]:
            action = Node(package=PACKAGE, executable=node["executable"], name=node["name"],
                          namespace=node["namespace"] or None, parameters=[params_file], output="screen",
                          on_exit=[exited])
        else:
            command = ["python3", "-m", node["module"], "--ros-args", "--params-file", params_file,
                       "-r", f"__node:={{node['name']}}"]
            if node["namespace"]:
                command += ["-r", f"__ns:={{node['namespace']}}"]
            action = ExecuteProcess(cmd=command, name=node["label"], output="screen", on_exit=[exited])
        actions.append(action)
        if node["recorder"]:
            actions.append(RegisterEventHandler(OnProcessIO(target_action=action, on_stdout=_on_recorder_output,
                                                            on_stderr=_on_recorder_output)))
    for process, manifest in HOSTS.items():
        manifest = _in_run_dir(manifest, run_dir)
        for entry in manifest["nodes"]:
            Path(entry["log_file"]).write_bytes(b"")
        path = run_dir / "hosts" / f"{{process}}.yaml"
        path.write_text(yaml.safe_dump(manifest, sort_keys=False))
        actions.append(ExecuteProcess(
            cmd=[ExecutableInPackage(executable=HOST_EXECUTABLE, package=PACKAGE), str(path)], name=process,
            output="screen", on_exit=[Shutdown(reason=f"process {{process}} exited")]))
    return LaunchDescription(actions)
'''
