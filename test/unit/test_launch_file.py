"""``stagecell launch-file``: the generated launch description starts what ``stagecell launch`` starts.

``launch`` and ``launch_ros`` are not installable here, so the generated file is executed with stand-in modules
for them (injected in ``sys.modules``) that record each ``Node``/``ExecuteProcess`` it makes; what is tested is
the generator's output, compared with the node list of ``stagecell launch`` (``engine.ros.cell_nodes``, with the
launcher's own options) and with the params files and host manifests the launcher would write
(``launch.process_group``).
"""

from __future__ import annotations

import subprocess
import sys
import types
from pathlib import Path

import pytest
import yaml

from stage_cell.engine.ros import CellOptions, cell_nodes
from stage_cell.launch.launch_file import launch_file, launch_nodes
from stage_cell.launch.process_group import NodeProcess, host_manifest, params_document
from stage_cell.scenario import load_scenario

CASES = [(name, layout) for name in ("master_slave_ver4_disturbed", "gantry_multirate_vsptc")
         for layout in ("per-node", "single")]


class _Action:
    def __init__(self, *args: object, **kwargs: object) -> None:
        self.args, self.kwargs = args, kwargs


def _stand_ins() -> dict[str, types.ModuleType]:
    """Minimal ``launch``/``launch_ros`` with the names the generated file uses; each action records its arguments."""
    modules = {name: types.ModuleType(name) for name in (
        "launch", "launch.actions", "launch.event_handlers", "launch_ros", "launch_ros.actions",
        "launch_ros.substitutions")}

    class LaunchDescription:
        def __init__(self, actions: list) -> None:
            self.actions = list(actions)

    modules["launch"].LaunchDescription = LaunchDescription
    for name in ("ExecuteProcess", "LogInfo", "RegisterEventHandler", "SetEnvironmentVariable", "Shutdown"):
        setattr(modules["launch.actions"], name, type(name, (_Action,), {}))
    modules["launch.event_handlers"].OnProcessIO = type("OnProcessIO", (_Action,), {})
    modules["launch_ros.actions"].Node = type("Node", (_Action,), {})
    modules["launch_ros.substitutions"].ExecutableInPackage = type("ExecutableInPackage", (_Action,), {})
    return modules


def _execute(text: str, run_dir: Path, monkeypatch: pytest.MonkeyPatch) -> list[_Action]:
    """Run the generated file's ``generate_launch_description()`` with the stand-ins; its actions."""
    for name, module in _stand_ins().items():
        monkeypatch.setitem(sys.modules, name, module)
    monkeypatch.setenv("STAGECELL_RUN_DIR", str(run_dir))
    monkeypatch.setenv("ROS_DOMAIN_ID", "77")  # the user's domain: no lease taken by the test
    namespace: dict = {"__name__": "cell_launch"}
    exec(compile(text, "cell.launch.py", "exec"), namespace)  # noqa: S102 - the generated file, under test
    return namespace["generate_launch_description"]().actions


def _expected(name: str, layout: str) -> list:
    """What ``stagecell launch NAME --layout LAYOUT`` starts (cmd_launch's options)."""
    scenario = load_scenario(name)
    options = CellOptions(layout=layout, pin_cpus=False)
    return cell_nodes(scenario, Path("/RUN/bag"), options)


@pytest.mark.parametrize(("name", "layout"), CASES)
def test_launch_file_starts_the_nodes_of_stagecell_launch(name: str, layout: str, tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    scenario = load_scenario(name)
    text = launch_file(scenario, layout)
    actions = _execute(text, tmp_path, monkeypatch)
    expected = _expected(name, layout)
    run_dir = tmp_path.resolve()

    def at_run(value: object) -> object:  # the expected list's /RUN is the launch's run folder
        return yaml.safe_load(yaml.safe_dump(value).replace("/RUN", str(run_dir)))

    nodes = [a for a in actions if type(a).__name__ == "Node"]
    processes = [a for a in actions if type(a).__name__ == "ExecuteProcess"]
    own = [n for n in expected if not n.process]
    composed = sorted({n.process for n in expected if n.process})
    # per-node: every node is a launch_ros Node of its own; composed: the recorder alone, one host per process
    assert [(n.kwargs["name"], n.kwargs["namespace"] or "") for n in nodes] == [(s.name, s.ros_namespace)
                                                                                  for s in own]
    assert len(own) == (len(expected) if layout == "per-node" else 1)
    assert {p.kwargs["name"] for p in processes} == set(composed)
    for node, spec in zip(nodes, own, strict=True):
        assert node.kwargs["package"] == "stage_cell"
        script = node.kwargs["executable"]
        assert script in _console_scripts() and _console_scripts()[script] == f"{spec.module}:main"
        (params_file,) = node.kwargs["parameters"]
        assert yaml.safe_load(Path(params_file).read_text()) == at_run(params_document(spec))
        assert Path(params_file) == run_dir / "params" / f"{spec.label}.yaml"
        assert node.kwargs["on_exit"], "a node that exits ends the launch, as the launcher's supervision does"
    recorder = [n for n in nodes if n.kwargs["executable"] == "bag_recorder"]
    assert len(recorder) == 1 and any(type(a).__name__ == "RegisterEventHandler" for a in actions)
    # the composed processes: the node host with the manifest the launcher writes, the same params files
    group = {}
    for spec in expected:
        if spec.process:
            group.setdefault(spec.process, []).append(NodeProcess(spec, run_dir))
    for process in processes:
        executable, manifest_path = process.kwargs["cmd"]
        assert executable.kwargs == {"executable": "stagecell-host", "package": "stage_cell"}
        manifest = yaml.safe_load(Path(manifest_path).read_text())
        members = group[process.kwargs["name"]]
        assert manifest == at_run(host_manifest(process.kwargs["name"], [
            NodeProcess(m.spec, Path("/RUN")) for m in members]))
        for member in members:
            assert yaml.safe_load(member.params_path.read_text()) == at_run(params_document(member.spec))
    if name.startswith("master_slave"):  # two plants in their namespaces, a synchronizer
        assert {s.ros_namespace for s in expected} >= {"/master", "/slave"}
        assert any(s.module == "stage_cell.nodes.synchronizer" for s in expected)


def _console_scripts() -> dict[str, str]:
    from importlib import metadata

    return {p.name: p.value for p in metadata.distribution("stage_cell").entry_points if p.group == "console_scripts"}


def test_launch_nodes_are_the_launchers_and_name_the_scenario_file_absolutely() -> None:
    scenario = load_scenario("master_slave_ver4_disturbed")
    ours = launch_nodes(scenario, "per-plant")
    theirs = cell_nodes(scenario, Path("@RUN_DIR@/bag"), CellOptions(layout="per-plant", pin_cpus=False))
    assert [(n.label, n.module, n.process, n.lockstep) for n in ours] == [
        (n.label, n.module, n.process, n.lockstep) for n in theirs]
    for a, b in zip(ours, theirs, strict=True):
        assert a.parameters == b.parameters
        if "scenario_file" in a.parameters:  # ros2 launch may be started anywhere
            assert Path(a.parameters["scenario_file"]).is_absolute()
            assert Path(a.parameters["scenario_file"]).samefile(load_scenario("master_slave_ver4_disturbed").file)


def test_command_prints_a_compilable_file_and_names_bad_input(python: str, tmp_path: Path) -> None:
    cli = [python, "-m", "stage_cell.cli", "launch-file"]
    result = subprocess.run([*cli, "gantry_multirate_vsptc", "--layout", "per-plant"], capture_output=True,
                            text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    compile(result.stdout, "cell.launch.py", "exec")
    assert "def generate_launch_description" in result.stdout and "launch_ros.actions import Node" in result.stdout
    bad = subprocess.run([*cli, "no_such_scenario"], capture_output=True, text=True, timeout=120)
    assert bad.returncode == 2 and "no_such_scenario" in bad.stderr
    layout = subprocess.run([*cli, "gantry_multirate_vsptc", "--layout", "sideways"], capture_output=True,
                            text=True, timeout=120)
    assert layout.returncode == 2 and "sideways" in layout.stderr
    helped = subprocess.run([*cli, "--help"], capture_output=True, text=True, timeout=120)
    assert "not installable here" in helped.stdout
