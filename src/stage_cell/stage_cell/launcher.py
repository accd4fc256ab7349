"""Start, watch and stop the processes of a stage cell (the project's own ``ros2 launch``).

Every node runs as ``python -m MODULE --ros-args --params-file run_dir/params/NAME.yaml
-r __node:=NAME`` in a process group of its own, with stdout and stderr going to
``run_dir/logs/NAME.log``. A node is ready when its log holds the line ``READY NAME``
(see ``docs/ros_cell.md``).

Stopping sends SIGTERM to each node's process group, waits ``grace_s`` and then sends
SIGKILL to whatever is left: first for the ordinary nodes, then for the ``stop_last``
ones (the bag recorder), so these see everything the others produced.

Because the nodes live in sessions of their own, a Ctrl-C at the terminal reaches only
the launcher; it surfaces as ``KeyboardInterrupt``, and every path out of a ``Cell``
(``start()`` failing, ``__exit__``, an explicit ``stop()`` in an ``except
KeyboardInterrupt``) stops the nodes. While a cell runs in the main thread, a SIGTERM
to the launcher (when no other handler is installed) is turned into
``KeyboardInterrupt`` too, so it also ends in a clean stop. A second Ctrl-C during
``stop()`` skips the grace period and kills at once.

The rclpy wheels re-execute the interpreter once at import (``execv``); the PID, and so
the process group, stay the same, so nothing here has to know about it.

This module does not import rclpy.
"""

from __future__ import annotations

import atexit
import logging
import os
import re
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from types import FrameType, TracebackType
from typing import Any

import yaml

__all__ = ["Cell", "CellError", "NodeSpec", "make_run_dir", "supervise"]

_log = logging.getLogger(__name__)

_POLL_S = 0.02
_KILL_WAIT_S = 5.0  # how long to wait for the kernel to reap a SIGKILLed process
_TAIL_LINES = 20


class CellError(RuntimeError):
    """A node of the cell failed: it exited while the cell was running, or never became ready.

    ``node`` is the node's name (for several nodes, their names joined with ``", "``;
    ``nodes`` holds them as a tuple), ``returncode`` its exit code (negative: killed by
    that signal; ``None`` if it had not exited), ``log_tail`` the last lines of its log.
    """

    def __init__(
        self,
        node: str,
        returncode: int | None,
        log_tail: list[str],
        reason: str | None = None,
        nodes: Iterable[str] | None = None,
    ) -> None:
        self.node = node
        self.nodes = tuple(nodes) if nodes is not None else (node,)
        self.returncode = returncode
        self.log_tail = list(log_tail)
        if reason is None:
            reason = f"exited with code {returncode}"
        self.reason = reason
        label = "nodes" if len(self.nodes) > 1 else "node"
        tail = "\n".join(self.log_tail) if self.log_tail else "(log is empty)"
        super().__init__(f"{label} {node} {reason}; last log lines:\n{tail}")


@dataclass
class NodeSpec:
    """One node process of the cell.

    ``parameters`` become ``run_dir/params/<name>.yaml`` as ``{name: {"ros__parameters":
    parameters}}``. ``stop_last`` nodes are stopped after all the others have exited.
    If a ``required`` node exits, with any code, while the cell is running, the cell
    fails. ``env`` is laid over the cell's environment for this node only. ``cpus``, if
    given, is the set of CPUs the process (and every thread it starts) may run on.
    """

    name: str
    module: str
    parameters: dict[str, Any] = field(default_factory=dict)
    stop_last: bool = False
    required: bool = True
    env: dict[str, str] | None = None
    cpus: tuple[int, ...] | None = None


def make_run_dir(root: Path, scenario: str) -> Path:
    """Create ``root/<YYYYmmdd-HHMMSS>-<scenario>[-N]/`` with ``params/`` and ``logs/``."""
    root = Path(root)
    root.mkdir(parents=True, exist_ok=True)
    base = f"{datetime.now():%Y%m%d-%H%M%S}-{scenario}"
    candidate = root / base
    suffix = 1
    while True:
        try:
            candidate.mkdir()
            break
        except FileExistsError:
            suffix += 1
            candidate = root / f"{base}-{suffix}"
    (candidate / "params").mkdir()
    (candidate / "logs").mkdir()
    return candidate


def _plain(value: Any) -> Any:
    """Turn tuples (and nested containers) into what ``yaml.safe_dump`` writes as YAML lists/maps."""
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, Path):
        return str(value)
    return value


class _Node:
    """Run-time state of one spawned node."""

    def __init__(self, spec: NodeSpec, log_path: Path, params_path: Path) -> None:
        self.spec = spec
        self.log_path = log_path
        self.params_path = params_path
        self.proc: subprocess.Popen[bytes] | None = None
        self.ready = False
        self.scan_offset = 0
        self.scan_partial = b""
        self.exit_seen_at: float | None = None  # monotonic time the launcher first saw the exit
        self.expected_exit = False  # wait_for() returned for it: its exit is not a failure

    def returncode(self) -> int | None:
        if self.proc is None:
            return None
        rc = self.proc.poll()
        if rc is not None and self.exit_seen_at is None:
            self.exit_seen_at = time.monotonic()
        return rc


class Cell:
    """The node processes of one run. Use as a context manager: ``with Cell(...) as cell:``.

    ``env`` (default ``os.environ``) is the base environment of every node; each
    ``NodeSpec.env`` is laid over it and ``PYTHONUNBUFFERED=1`` is set.
    """

    def __init__(
        self,
        nodes: Iterable[NodeSpec],
        run_dir: Path,
        env: Mapping[str, str] | None = None,
        ready_timeout_s: float = 60,
        grace_s: float = 5,
    ) -> None:
        self.specs = list(nodes)
        names = [s.name for s in self.specs]
        dupes = sorted({n for n in names if names.count(n) > 1})
        if dupes:
            raise ValueError(f"duplicate node names: {', '.join(dupes)}")
        for name in names:
            if not re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", name):
                raise ValueError(f"invalid ROS node name {name!r}")
        self.run_dir = Path(run_dir)
        self.env = dict(os.environ if env is None else env)
        self.ready_timeout_s = ready_timeout_s
        self.grace_s = grace_s
        self._nodes = {
            s.name: _Node(s, self.run_dir / "logs" / f"{s.name}.log", self.run_dir / "params" / f"{s.name}.yaml")
            for s in self.specs
        }
        self._started = False
        self._stopping = False
        self._hurry = False
        self._result: dict[str, int | None] | None = None
        self._prev_sigterm: Any = None
        self._sigterm_installed = False

    # -- context manager --------------------------------------------------------------------

    def __enter__(self) -> Cell:
        self.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()

    # -- paths and inspection ---------------------------------------------------------------

    def log_path(self, name: str) -> Path:
        return self._node(name).log_path

    def params_path(self, name: str) -> Path:
        return self._node(name).params_path

    @property
    def pids(self) -> dict[str, int]:
        """PID (= process group id) of every spawned node."""
        return {name: n.proc.pid for name, n in self._nodes.items() if n.proc is not None}

    def returncodes(self) -> dict[str, int | None]:
        """Exit code of every spawned node, ``None`` while it runs."""
        return {name: n.returncode() for name, n in self._nodes.items() if n.proc is not None}

    def last_lines(self, name: str, n: int = _TAIL_LINES) -> list[str]:
        """The last ``n`` lines of the node's log (without line ends)."""
        path = self._node(name).log_path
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

    # -- start ------------------------------------------------------------------------------

    def start(self) -> None:
        """Write the parameter files, spawn every node and wait until all are ready.

        Raises ``CellError`` (after stopping everything) if a node exits before it is
        ready, if a required node exits, or if some node is not ready within
        ``ready_timeout_s``.
        """
        if self._started:
            raise RuntimeError("a Cell can be started only once")
        self._started = True
        atexit.register(self.stop)
        self._install_sigterm()
        try:
            (self.run_dir / "params").mkdir(parents=True, exist_ok=True)
            (self.run_dir / "logs").mkdir(parents=True, exist_ok=True)
            for node in self._nodes.values():
                self._write_params(node)
            for node in self._nodes.values():
                self._spawn(node)
            self._wait_ready()
        except BaseException:
            self.stop()
            raise

    def _write_params(self, node: _Node) -> None:
        doc = {node.spec.name: {"ros__parameters": _plain(node.spec.parameters)}}
        node.params_path.write_text(yaml.safe_dump(doc, sort_keys=False, default_flow_style=False))

    def _command(self, node: _Node) -> list[str]:
        return [
            sys.executable,
            "-m",
            node.spec.module,
            "--ros-args",
            "--params-file",
            str(node.params_path),
            "-r",
            f"__node:={node.spec.name}",
        ]

    def _node_env(self, node: _Node) -> dict[str, str]:
        env = dict(self.env)
        env.update({str(k): str(v) for k, v in (node.spec.env or {}).items()})
        env["PYTHONUNBUFFERED"] = "1"
        env.setdefault("ROS_LOG_DIR", str(self.run_dir / "logs" / "ros"))
        return env

    def _spawn(self, node: _Node) -> None:
        with open(node.log_path, "wb", buffering=0) as log:
            node.proc = subprocess.Popen(
                self._command(node),
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=self._node_env(node),
                start_new_session=True,
                preexec_fn=_die_with_parent,
            )
        if node.spec.cpus:
            try:
                os.sched_setaffinity(node.proc.pid, node.spec.cpus)
            except OSError as exc:  # the CPUs may not exist or be allowed here: run unpinned
                _log.warning("cannot pin %s to CPUs %s: %s", node.spec.name, node.spec.cpus, exc)
        _log.debug("started %s (pid %d)", node.spec.name, node.proc.pid)

    def _scan_ready(self, node: _Node) -> bool:
        """Read what the node wrote since the last scan; True once ``READY <name>`` was seen."""
        if node.ready:
            return True
        try:
            with open(node.log_path, "rb") as fh:
                fh.seek(node.scan_offset)
                data = fh.read()
        except FileNotFoundError:
            return False
        if not data:
            return False
        node.scan_offset += len(data)
        lines = (node.scan_partial + data).split(b"\n")
        node.scan_partial = lines.pop()  # not yet ended by a newline
        want = f"READY {node.spec.name}".encode()
        if any(line.strip() == want for line in lines):
            node.ready = True
        return node.ready

    def _final_scan(self, node: _Node) -> bool:
        """After the node exited: also count an unterminated last line."""
        if self._scan_ready(node):
            return True
        want = f"READY {node.spec.name}".encode()
        if node.scan_partial.strip() == want:
            node.ready = True
        return node.ready

    def _wait_ready(self) -> None:
        deadline = time.monotonic() + self.ready_timeout_s
        while True:
            for node in self._nodes.values():
                rc = node.returncode()
                if rc is None:
                    self._scan_ready(node)
                    continue
                ready = self._final_scan(node)
                if not ready:
                    raise self._fail(node, rc, "exited with code {rc} before it was ready")
                if node.spec.required:
                    raise self._fail(node, rc, "exited with code {rc} while the cell was starting")
            if all(n.ready for n in self._nodes.values()):
                _log.debug("all %d nodes ready", len(self._nodes))
                return
            if time.monotonic() >= deadline:
                missing = [n for n in self._nodes.values() if not n.ready]
                self.stop()
                tail: list[str] = []
                for n in missing:
                    lines = self.last_lines(n.spec.name)
                    if len(missing) > 1:
                        tail.append(f"--- {n.spec.name} ---")
                    tail.extend(lines)
                names = [n.spec.name for n in missing]
                raise CellError(
                    ", ".join(names),
                    None,
                    tail,
                    reason=f"not ready (no line 'READY <name>') within {self.ready_timeout_s:g} s",
                    nodes=names,
                )
            time.sleep(_POLL_S)

    def _fail(self, node: _Node, rc: int | None, reason: str) -> CellError:
        """Stop the cell and build the error for ``node``, with its log's tail as it is after the stop."""
        self.stop()
        return CellError(node.spec.name, rc, self.last_lines(node.spec.name), reason=reason.format(rc=rc))

    # -- watching ---------------------------------------------------------------------------

    def _running(self) -> bool:
        return self._started and not self._stopping and self._result is None

    def _dead_required(self, exclude: str | None = None) -> _Node | None:
        """The required node that exited first (as far as the launcher saw), or None."""
        dead = []
        for node in self._nodes.values():
            if node.spec.name == exclude or not node.spec.required or node.expected_exit:
                continue
            if node.returncode() is not None:
                dead.append(node)
        if not dead:
            return None
        return min(dead, key=lambda n: n.exit_seen_at or 0.0)

    def poll(self) -> None:
        """Raise ``CellError`` if a required node has exited while the cell is running."""
        if not self._running():
            return
        node = self._dead_required()
        if node is not None:
            rc = node.returncode()
            raise CellError(node.spec.name, rc, self.last_lines(node.spec.name))

    def wait_for(self, name: str, timeout_s: float | None = None, check: bool = False) -> int:
        """Wait for node ``name`` to exit and return its exit code.

        Its exit is then expected (``poll`` no longer reports it). If another required
        node exits first, raise ``CellError`` naming that one; with ``check`` also raise
        ``CellError`` if ``name`` itself exits with a nonzero code. Raise
        ``TimeoutError`` after ``timeout_s``. The cell keeps running in every case;
        stopping it is left to the caller (``with``/``stop()``).
        """
        target = self._node(name)
        if target.proc is None:
            raise RuntimeError(f"node {name} was not started")
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            if self._running():
                other = self._dead_required(exclude=name)
                if other is not None:
                    raise CellError(other.spec.name, other.returncode(), self.last_lines(other.spec.name))
            rc = target.returncode()
            if rc is not None:
                target.expected_exit = True
                if check and rc != 0:
                    raise CellError(name, rc, self.last_lines(name))
                return rc
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(f"node {name} did not exit within {timeout_s:g} s")
            time.sleep(_POLL_S)

    # -- stop -------------------------------------------------------------------------------

    def stop(self) -> dict[str, int | None]:
        """Stop every node; return name -> exit code (``None``: could not be reaped).

        SIGTERM to the process groups of the ordinary nodes, up to ``grace_s`` for them
        to exit, SIGKILL for the survivors; then the same for the ``stop_last`` nodes.
        Idempotent: later calls return the first call's result. A Ctrl-C while stopping
        turns the remaining grace periods into an immediate SIGKILL.
        """
        if self._result is not None:
            return dict(self._result)
        if not self._started:
            return {}
        if self._stopping:
            # Re-entered (from a signal handler or another thread): make the running stop hurry.
            self._hurry = True
            return self.returncodes()
        self._stopping = True
        prev_sigint = self._swap_sigint()
        try:
            first = [n for n in self._nodes.values() if n.proc is not None and not n.spec.stop_last]
            last = [n for n in self._nodes.values() if n.proc is not None and n.spec.stop_last]
            for group in (first, last):
                self._stop_group(group)
            self._result = {name: n.proc.returncode for name, n in self._nodes.items() if n.proc is not None}
        finally:
            self._restore_sigint(prev_sigint)
            self._restore_sigterm()
            try:
                atexit.unregister(self.stop)
            except Exception:  # noqa: BLE001 - never fail a stop over bookkeeping
                pass
        _log.debug("cell stopped: %s", self._result)
        return dict(self._result)

    def _stop_group(self, group: list[_Node]) -> None:
        running = [n for n in group if n.returncode() is None]
        for node in running:
            self._signal(node, signal.SIGTERM)
        deadline = time.monotonic() + self.grace_s
        while any(n.returncode() is None for n in running) and not self._hurry:
            if time.monotonic() >= deadline:
                break
            time.sleep(_POLL_S)
        survivors = [n for n in running if n.returncode() is None]
        for node in survivors:
            _log.warning("node %s did not stop within %g s of SIGTERM; sending SIGKILL", node.spec.name, self.grace_s)
            self._signal(node, signal.SIGKILL)
        for node in survivors:
            assert node.proc is not None
            try:
                node.proc.wait(timeout=_KILL_WAIT_S)
            except subprocess.TimeoutExpired:
                _log.error("node %s (pid %d) could not be reaped after SIGKILL", node.spec.name, node.proc.pid)
        # Anything the node left behind in its process group (it was the leader and has
        # just been reaped, so the group id cannot have been reused yet).
        for node in group:
            if node.proc is not None and node.proc.returncode is not None:
                self._signal(node, signal.SIGKILL, quiet=True)

    @staticmethod
    def _signal(node: _Node, sig: signal.Signals, quiet: bool = False) -> None:
        assert node.proc is not None
        try:
            os.killpg(node.proc.pid, sig)
        except ProcessLookupError:
            pass
        except PermissionError:
            if not quiet:
                _log.warning("cannot signal node %s (pid %d)", node.spec.name, node.proc.pid)

    # -- signal handling in the launcher process ----------------------------------------------

    @staticmethod
    def _main_thread() -> bool:
        return threading.current_thread() is threading.main_thread()

    def _install_sigterm(self) -> None:
        """While the cell runs, turn SIGTERM to the launcher into KeyboardInterrupt (a clean stop)."""
        if not self._main_thread():
            return
        try:
            current = signal.getsignal(signal.SIGTERM)
            if current is signal.SIG_DFL:
                self._prev_sigterm = current
                signal.signal(signal.SIGTERM, _sigterm_to_interrupt)
                self._sigterm_installed = True
        except (ValueError, OSError):
            pass

    def _restore_sigterm(self) -> None:
        if not self._sigterm_installed or not self._main_thread():
            return
        try:
            if signal.getsignal(signal.SIGTERM) is _sigterm_to_interrupt:
                signal.signal(signal.SIGTERM, self._prev_sigterm)
        except (ValueError, OSError):
            pass
        self._sigterm_installed = False

    def _swap_sigint(self) -> Any:
        """During stop(): a Ctrl-C (or SIGTERM) makes the stop hurry instead of interrupting it."""
        if not self._main_thread():
            return None

        def hurry(signum: int, frame: FrameType | None) -> None:
            self._hurry = True

        try:
            prev = (signal.getsignal(signal.SIGINT), signal.getsignal(signal.SIGTERM))
            signal.signal(signal.SIGINT, hurry)
            signal.signal(signal.SIGTERM, hurry)
            return prev
        except (ValueError, OSError):
            return None

    def _restore_sigint(self, prev: Any) -> None:
        if prev is None or not self._main_thread():
            return
        try:
            signal.signal(signal.SIGINT, prev[0])
            signal.signal(signal.SIGTERM, prev[1])
        except (ValueError, OSError, TypeError):
            pass

    def _node(self, name: str) -> _Node:
        try:
            return self._nodes[name]
        except KeyError:
            raise KeyError(f"no node {name!r} in this cell") from None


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


def _sigterm_to_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


def supervise(cell: Cell, until: Callable[[], bool], poll_s: float = 0.05, timeout_s: float | None = None) -> None:
    """Call ``cell.poll()`` until ``until()`` is true.

    Raises ``CellError`` if a required node exits first, ``TimeoutError`` after ``timeout_s``.
    """
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    while True:
        cell.poll()
        if until():
            return
        if deadline is not None and time.monotonic() >= deadline:
            raise TimeoutError(f"condition not met within {timeout_s:g} s")
        time.sleep(poll_s)
