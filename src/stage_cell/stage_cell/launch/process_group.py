"""The node processes of one cell: spawn, signal, reap, exit codes, log tails.

A node of its own process runs as ``python -m MODULE --ros-args --params-file
run_dir/params/LABEL.yaml -r __node:=NAME`` (plus ``-r __ns:=/NAMESPACE`` for a node in a
namespace), with stdout and stderr going to ``run_dir/logs/LABEL.log``. The nodes of a
composed process (``NodeSpec.process``) run as ``python -m stage_cell.nodes.host
run_dir/hosts/PROCESS.yaml`` (the manifest: each node's module, name, namespace, params
file and log), with the process's own output in ``run_dir/logs/PROCESS.log`` and each node's
lines in its own ``logs/LABEL.log`` as before. Every process leads a POSIX process group (and
session) of its own; signals go to that whole group. The rclpy wheels re-execute the
interpreter once at import (``execv``); the PID, and so the process group, stay the same, so
nothing here has to know about it.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import time
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import yaml

from stage_cell.launch.spec import CellError, NodeSpec, check_specs

__all__ = ["HOST_MODULE", "TAIL_LINES", "NodeProcess", "ProcessGroup", "host_manifest", "node_command",
           "params_document"]

#: The node host of a composed process (:mod:`stage_cell.nodes.host`).
HOST_MODULE = "stage_cell.nodes.host"

_log = logging.getLogger("stage_cell.launcher")  # one logger for the whole launcher

TAIL_LINES = 20  # default length of a log tail


def params_document(spec: NodeSpec) -> dict[str, Any]:
    """The contents of the node's params file.

    Parameters
    ----------
    spec : NodeSpec
        The node.

    Returns
    -------
    dict
        ``{key: {"ros__parameters": parameters}}`` with tuples, paths and nested mappings
        turned into plain YAML lists, strings and maps. ``key`` is the node's name in the
        root namespace and its fully qualified name ``/<namespace>/<name>`` otherwise: rclpy
        matches params files by fully qualified name, and a bare name only matches a node
        in the root namespace.
    """
    key = spec.fully_qualified_name if spec.ros_namespace else spec.name
    return {key: {"ros__parameters": _plain(spec.parameters)}}


def node_command(spec: NodeSpec, params_path: Path, python: str = sys.executable) -> list[str]:
    """The command line of the node's process.

    Parameters
    ----------
    spec : NodeSpec
        The node.
    params_path : Path
        Its params file.
    python : str
        The interpreter (default: the launcher's own).

    Returns
    -------
    list of str
        ``python -m MODULE --ros-args --params-file PARAMS -r __node:=NAME``, followed by
        ``-r __ns:=/NAMESPACE`` for a node in a namespace.
    """
    command = [python, "-m", spec.module, "--ros-args", "--params-file", str(params_path), "-r", f"__node:={spec.name}"]
    if spec.ros_namespace:
        command += ["-r", f"__ns:={spec.ros_namespace}"]
    return command


def host_manifest(process: str, members: list[NodeProcess]) -> dict[str, Any]:
    """The manifest of a composed process: its label, whether samples go to its own readers directly
    (``intra_process``, the first node's :attr:`NodeSpec.intra_process`) and, in order, each node's module, name,
    namespace and files (and its lockstep group, :attr:`NodeSpec.lockstep`)."""
    return {"process": process, "intra_process": members[0].spec.intra_process, "nodes": [
        {"label": m.label, "module": m.spec.module, "name": m.spec.name, "namespace": m.spec.ros_namespace,
         "params_file": str(m.params_path), "log_file": str(m.log_path),
         **({"lockstep": m.spec.lockstep} if m.spec.lockstep else {})} for m in members]}


def _plain(value: Any) -> Any:
    """Turn tuples (and nested containers) into what ``yaml.safe_dump`` writes as YAML lists/maps."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


class NodeProcess:
    """One node of the cell: its spec, its files and, once spawned, its process.

    Parameters
    ----------
    spec : NodeSpec
        The node.
    run_dir : Path
        The run folder; the node's files are ``params/<label>.yaml`` and ``logs/<label>.log`` in it.

    Attributes
    ----------
    spec : NodeSpec
    label : str
        ``spec.label``.
    log_path, params_path : Path
    proc : subprocess.Popen or None
        The process, ``None`` until spawned.
    exit_seen_at : float or None
        The monotonic time the launcher first saw the process's exit.
    expected_exit : bool
        The exit is not a failure (``Cell.wait_for`` returned for it).
    """

    def __init__(self, spec: NodeSpec, run_dir: Path) -> None:
        self.spec = spec
        self.label = spec.label
        self.log_path = run_dir / "logs" / f"{self.label}.log"
        self.params_path = run_dir / "params" / f"{self.label}.yaml"
        self.proc: subprocess.Popen[bytes] | None = None
        self.exit_seen_at: float | None = None
        self.expected_exit = False

    def returncode(self) -> int | None:
        """The exit code, ``None`` while it runs or before it was spawned; notes when the exit was first seen."""
        if self.proc is None:
            return None
        rc = self.proc.poll()
        if rc is not None and self.exit_seen_at is None:
            self.exit_seen_at = time.monotonic()
        return rc

    def signal(self, sig: signal.Signals, quiet: bool = False) -> None:
        """Send ``sig`` to the node's process group; a group that is gone is no error.

        Parameters
        ----------
        sig : signal.Signals
            The signal.
        quiet : bool
            Do not log a warning if the group may not be signalled.
        """
        assert self.proc is not None
        try:
            os.killpg(self.proc.pid, sig)
        except ProcessLookupError:
            pass
        except PermissionError:
            if not quiet:
                _log.warning("cannot signal node %s (pid %d)", self.label, self.proc.pid)

    def reap(self, timeout_s: float) -> bool:
        """Wait up to ``timeout_s`` for the process to exit; return whether it did (and was reaped)."""
        assert self.proc is not None
        try:
            self.proc.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            return False
        return True


class ProcessGroup:
    """The node processes of one cell, by label (each node leads a POSIX process group of its own).

    Parameters
    ----------
    specs : iterable of NodeSpec
        The nodes.
    run_dir : Path
        The run folder (``params/`` and ``logs/`` are created in it at :meth:`spawn_all`).
    env : dict
        The base environment of every node; each ``NodeSpec.env`` is laid over it,
        ``PYTHONUNBUFFERED=1`` is set and ``ROS_LOG_DIR`` defaults to ``run_dir/logs/ros``.

    Raises
    ------
    ValueError
        If two nodes have the same label or a name or namespace is invalid.
    """

    def __init__(self, specs: Iterable[NodeSpec], run_dir: Path, env: dict[str, str]) -> None:
        self.specs = list(specs)
        check_specs(self.specs)
        self.run_dir = Path(run_dir)
        self.env = env
        self.nodes = {s.label: NodeProcess(s, self.run_dir) for s in self.specs}
        #: process label -> its nodes in order (one node for a node of its own process)
        self.processes: dict[str, list[NodeProcess]] = {}
        for node in self.nodes.values():
            self.processes.setdefault(node.spec.process_label, []).append(node)

    def members(self, node: NodeProcess) -> list[NodeProcess]:
        """Every node of ``node``'s process (itself alone if it has a process of its own)."""
        return self.processes[node.spec.process_label]

    def process_log_path(self, process: str) -> Path:
        """The log of a composed process's own output (``logs/<process>.log``)."""
        return self.run_dir / "logs" / f"{process}.log"

    def failure(self, node: NodeProcess, reason: str | None = None) -> CellError:
        """The error for ``node``'s process having exited: in a composed process it names the node that failed.

        The host writes ``FAILED <label>`` to its log when a node's body raised; that node is named,
        with its own log's tail. Without that line (the process was killed, or exited otherwise) every
        node the process held is named, with the process log's tail.
        """
        rc = node.returncode()
        members = self.members(node)
        if len(members) == 1 and not node.spec.process:
            return CellError(node.label, rc, self.last_lines(node.label), reason=reason)
        process = node.spec.process_label
        held = [m.label for m in members]
        failed = _failed_label(self.process_log_path(process), held)
        what = reason or f"exited with code {rc}"
        if failed is not None:
            return CellError(failed, rc, self.last_lines(failed),
                             reason=f"failed: process {process} (holding {', '.join(held)}) {what}", nodes=held)
        tail = _tail(self.process_log_path(process), TAIL_LINES)
        return CellError(", ".join(held), rc, tail, reason=f"stopped with their process {process}: {what}",
                         nodes=held)

    def node(self, label: str) -> NodeProcess:
        """The node called ``label``; ``KeyError`` naming it if there is none."""
        try:
            return self.nodes[label]
        except KeyError:
            raise KeyError(f"no node {label!r} in this cell") from None

    def spawned(self) -> list[NodeProcess]:
        """The nodes that have a process, in the order of the specs."""
        return [n for n in self.nodes.values() if n.proc is not None]

    def spawn_all(self) -> None:
        """Write every node's params file, then spawn every node (in the order of the specs)."""
        (self.run_dir / "params").mkdir(parents=True, exist_ok=True)
        (self.run_dir / "logs").mkdir(parents=True, exist_ok=True)
        for node in self.nodes.values():
            node.params_path.write_text(
                yaml.safe_dump(params_document(node.spec), sort_keys=False, default_flow_style=False)
            )
        for process, members in self.processes.items():
            if members[0].spec.process:
                self._spawn_host(process, members)
            else:
                self._spawn(members[0])

    def _spawn_host(self, process: str, members: list[NodeProcess]) -> None:
        manifest = self.run_dir / "hosts" / f"{process}.yaml"
        manifest.parent.mkdir(exist_ok=True)
        manifest.write_text(yaml.safe_dump(host_manifest(process, members), sort_keys=False))
        for member in members:
            member.log_path.write_bytes(b"")
        with open(self.process_log_path(process), "wb", buffering=0) as log:
            proc = subprocess.Popen(
                [sys.executable, "-m", HOST_MODULE, str(manifest)],
                stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT, env=self._node_env(members[0]),
                start_new_session=True, preexec_fn=_die_with_parent,
            )
        for member in members:
            member.proc = proc
        self._pin(members[0])
        _log.debug("started process %s (pid %d) with %s", process, proc.pid, [m.label for m in members])

    def _node_env(self, node: NodeProcess) -> dict[str, str]:
        env = dict(self.env)
        env.update({str(k): str(v) for k, v in (node.spec.env or {}).items()})
        env["PYTHONUNBUFFERED"] = "1"
        env.setdefault("ROS_LOG_DIR", str(self.run_dir / "logs" / "ros"))
        return env

    def _spawn(self, node: NodeProcess) -> None:
        with open(node.log_path, "wb", buffering=0) as log:
            node.proc = subprocess.Popen(
                node_command(node.spec, node.params_path),
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=self._node_env(node),
                start_new_session=True,
                preexec_fn=_die_with_parent,
            )
        self._pin(node)
        _log.debug("started %s (pid %d)", node.label, node.proc.pid)

    def _pin(self, node: NodeProcess) -> None:
        if node.spec.cpus and node.proc is not None:
            try:
                os.sched_setaffinity(node.proc.pid, node.spec.cpus)
            except OSError as exc:  # the CPUs may not exist or be allowed here: run unpinned
                _log.warning("cannot pin %s to CPUs %s: %s", node.spec.process_label, node.spec.cpus, exc)

    def pids(self) -> dict[str, int]:
        """PID (= process group id) of every spawned node, by label."""
        return {n.label: n.proc.pid for n in self.spawned() if n.proc is not None}

    def returncodes(self) -> dict[str, int | None]:
        """Exit code of every spawned node by label, ``None`` while it runs."""
        return {n.label: n.returncode() for n in self.spawned()}

    def cpu_seconds(self) -> dict[str, float]:
        """The CPU time (user + system, every thread) each process has used so far, by process label; a
        process that has exited (or whose ``/proc`` entry cannot be read) is left out."""
        used = {}
        for process, members in self.processes.items():
            proc = members[0].proc
            if proc is not None and proc.returncode is None:  # not proc.poll(): reaping is the watcher's
                seconds = process_cpu_seconds(proc.pid)
                if seconds is not None:
                    used[process] = seconds
        return used

    def last_lines(self, label: str, n: int = TAIL_LINES) -> list[str]:
        """The last lines of a node's log.

        Parameters
        ----------
        label : str
            The node.
        n : int
            How many lines.

        Returns
        -------
        list of str
            Up to ``n`` lines, without line ends; empty if the log does not exist (yet).
        """
        return _tail(self.node(label).log_path, n)


def proc_stat_fields(pid: int | str) -> list[str] | None:
    """The fields of ``/proc/<pid>/stat`` from field 3 (the state) on, so that field n is at index n - 3 (the
    command name, field 2, may hold spaces and parentheses); ``pid`` may be ``"self"``; None if there is none."""
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except (OSError, IndexError):
        return None


def process_cpu_seconds(pid: int) -> float | None:
    """User + system CPU seconds of process ``pid``, every thread (``/proc/<pid>/stat`` fields 14 and 15, in clock
    ticks: 10 ms here), or None where there is no such process."""
    fields = proc_stat_fields(pid)
    if fields is None:
        return None
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def _tail(path: Path, n: int) -> list[str]:
    """The last ``n`` lines of the file ``path`` (empty if it does not exist)."""
    if n <= 0:
        return []
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            size = fh.tell()
            chunk = max(8192, 256 * n)
            while True:
                start = max(0, size - chunk)
                fh.seek(start)
                data = fh.read(size - start)
                if start == 0 or data.count(b"\n") > n:
                    break
                chunk *= 4
    except FileNotFoundError:
        return []
    lines = data.decode("utf-8", errors="replace").splitlines()
    if start > 0:
        lines = lines[1:]  # the first one is probably cut
    return lines[-n:]


def _failed_label(process_log: Path, labels: list[str]) -> str | None:
    """The node the host named in its ``FAILED <label>`` line, if it wrote one."""
    for line in reversed(_tail(process_log, TAIL_LINES)):
        if line.startswith("FAILED "):
            label = line.split(" ", 1)[1].strip()
            if label in labels:
                return label
    return None


def _die_with_parent() -> None:
    """In the child before exec: SIGTERM when the launcher dies, even by SIGKILL (Linux ``PR_SET_PDEATHSIG``).

    The nodes live in sessions of their own, so nothing else would stop them if the
    launcher vanished without its ``stop()``; a SIGTERM is a clean stop (the bag closes).
    """
    if sys.platform.startswith("linux"):
        import ctypes

        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, int(signal.SIGTERM))  # 1 = PR_SET_PDEATHSIG
        except OSError:
            pass
