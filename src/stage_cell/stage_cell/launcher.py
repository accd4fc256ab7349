"""Start, watch and stop the processes of a stage cell (the project's own ``ros2 launch``).

Every node runs as ``python -m MODULE --ros-args --params-file run_dir/params/LABEL.yaml
-r __node:=NAME`` in a process group of its own, with stdout and stderr going to
``run_dir/logs/LABEL.log``. A node in a namespace (``NodeSpec.namespace``) also gets
``-r __ns:=/NAMESPACE``, its params file is keyed by its fully qualified name
``/NAMESPACE/NAME``, and its label is ``NAMESPACE.NAME`` (dots for slashes); without a
namespace the label is the name. The launcher names nodes by label everywhere (file
names, ``CellError``, the names taken and returned by ``Cell``), so equally named nodes of
two namespaces do not collide. A node is ready when its log holds the line ``READY NAME``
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

:class:`Cell` is a facade over three parts in :mod:`stage_cell.launch`, one job each:
the process group (:class:`~stage_cell.launch.process_group.ProcessGroup`: spawning,
signalling, reaping, exit codes, log tails), readiness
(:class:`~stage_cell.launch.readiness.Readiness`: the ``READY`` handshake and its
timeout) and the stop policy (:class:`~stage_cell.launch.stop_policy.StopPolicy`: the
order and timing of the stop, and the launcher's own signals).

This module does not import rclpy.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterable, Mapping
from datetime import datetime
from pathlib import Path
from types import TracebackType

from stage_cell.launch.process_group import TAIL_LINES, NodeProcess, ProcessGroup
from stage_cell.launch.readiness import Readiness
from stage_cell.launch.spec import CellError, NodeSpec
from stage_cell.launch.stop_policy import StopPolicy

__all__ = ["Cell", "CellError", "NodeSpec", "make_run_dir", "supervise"]

_POLL_S = 0.02


def make_run_dir(root: Path, scenario: str) -> Path:
    """Create ``root/<YYYYmmdd-HHMMSS>-<scenario>[-N]/`` with ``params/`` and ``logs/``.

    Parameters
    ----------
    root : Path
        Where run folders go (created if missing).
    scenario : str
        The scenario's name, the folder name's end.

    Returns
    -------
    Path
        The new folder; ``-2``, ``-3``, ... is appended if the name is taken.
    """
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


class Cell:
    """The node processes of one run. Use as a context manager: ``with Cell(...) as cell:``.

    Nodes are named by their label (``NodeSpec.label``: the node name, or
    ``<namespace>.<name>``) in every method below and in the dicts they return.

    Parameters
    ----------
    nodes : iterable of NodeSpec
        The nodes, spawned in this order.
    run_dir : Path
        The run folder: ``params/<label>.yaml`` and ``logs/<label>.log`` go there.
    env : mapping, optional
        The base environment of every node (default ``os.environ``); each
        ``NodeSpec.env`` is laid over it and ``PYTHONUNBUFFERED=1`` is set.
    ready_timeout_s : float
        How long :meth:`start` waits for every node's ``READY`` line.
    grace_s : float
        How long nodes have after SIGTERM before SIGKILL (see :meth:`stop`).

    Raises
    ------
    ValueError
        If two nodes have the same label, or a node name or namespace is invalid.
    """

    def __init__(
        self,
        nodes: Iterable[NodeSpec],
        run_dir: Path,
        env: Mapping[str, str] | None = None,
        ready_timeout_s: float = 60,
        grace_s: float = 5,
    ) -> None:
        self._group = ProcessGroup(nodes, Path(run_dir), dict(os.environ if env is None else env))
        self._readiness = Readiness(self._group, ready_timeout_s)
        self._stopper = StopPolicy(self._group, grace_s)
        #: The CPU seconds each process had used when the last node was ready (by process label): the work of
        #: the start-up, which :meth:`start` measures (``stagecell bench`` compares layouts by it).
        self.ready_cpu_s: dict[str, float] = {}

    # -- configuration ------------------------------------------------------------------------

    @property
    def specs(self) -> list[NodeSpec]:
        """The nodes, in the order given."""
        return self._group.specs

    @property
    def run_dir(self) -> Path:
        """The run folder."""
        return self._group.run_dir

    @property
    def env(self) -> dict[str, str]:
        """The base environment of every node."""
        return self._group.env

    @property
    def ready_timeout_s(self) -> float:
        """How long :meth:`start` waits for readiness."""
        return self._readiness.timeout_s

    @ready_timeout_s.setter
    def ready_timeout_s(self, value: float) -> None:
        self._readiness.timeout_s = value

    @property
    def grace_s(self) -> float:
        """The grace period between SIGTERM and SIGKILL."""
        return self._stopper.grace_s

    @grace_s.setter
    def grace_s(self, value: float) -> None:
        self._stopper.grace_s = value

    # -- context manager ----------------------------------------------------------------------

    def __enter__(self) -> Cell:
        self.start()
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()

    # -- paths and inspection -----------------------------------------------------------------

    def log_path(self, name: str) -> Path:
        """The log file of node ``name`` (a label)."""
        return self._group.node(name).log_path

    def params_path(self, name: str) -> Path:
        """The params file of node ``name`` (a label)."""
        return self._group.node(name).params_path

    @property
    def pids(self) -> dict[str, int]:
        """PID (= process group id) of every spawned node."""
        return self._group.pids()

    def returncodes(self) -> dict[str, int | None]:
        """Exit code of every spawned node, ``None`` while it runs."""
        return self._group.returncodes()

    def last_lines(self, name: str, n: int = TAIL_LINES) -> list[str]:
        """The last ``n`` lines of node ``name``'s log (without line ends)."""
        return self._group.last_lines(name, n)

    # -- start --------------------------------------------------------------------------------

    def start(self) -> None:
        """Write the parameter files, spawn every node and wait until all are ready.

        Raises
        ------
        CellError
            After stopping everything: if a node exits before it is ready, if a required
            node exits, or if some node is not ready within ``ready_timeout_s``.
        RuntimeError
            If the cell was started before.
        """
        if self._stopper.armed:
            raise RuntimeError("a Cell can be started only once")
        self._stopper.arm()
        try:
            self._group.spawn_all()
            self._readiness.wait(stop=self.stop)
            self.ready_cpu_s = self._group.cpu_seconds()
        except BaseException:
            self.stop()
            raise

    # -- watching -----------------------------------------------------------------------------

    def _dead_required(self, exclude: str | None = None) -> NodeProcess | None:
        """The required node that exited first (as far as the launcher saw), or None."""
        dead = []
        for node in self._group.nodes.values():
            if node.label == exclude or not node.spec.required or node.expected_exit:
                continue
            if node.returncode() is not None:
                dead.append(node)
        if not dead:
            return None
        return min(dead, key=lambda n: n.exit_seen_at or 0.0)

    def poll(self) -> None:
        """Raise ``CellError`` if a required node has exited while the cell is running."""
        if not self._stopper.running:
            return
        node = self._dead_required()
        if node is not None:
            raise self._group.failure(node)

    def wait_for_line(self, name: str, prefix: str, timeout_s: float) -> str:
        """Wait until node ``name``'s log holds a line starting with ``prefix``; return that line.

        The end-of-run handshake (docs/ros_cell.md): a plant prints ``DONE ...`` after its last
        tick and stays up, the recorder prints ``COMPLETE ...`` once it holds every topic to the
        end. Raises ``CellError`` if a required node exits meanwhile (naming it) and
        ``TimeoutError`` after ``timeout_s``.
        """
        target = self._group.node(name)
        deadline = time.monotonic() + timeout_s
        offset = 0
        pending = b""
        while True:
            try:
                with open(target.log_path, "rb") as log:
                    log.seek(offset)
                    chunk = log.read()
            except FileNotFoundError:
                chunk = b""
            offset += len(chunk)
            pending += chunk
            *lines, pending = pending.split(b"\n")
            for line in lines:
                text = line.decode(errors="replace").rstrip("\r")
                if text.startswith(prefix):
                    return text
            if self._stopper.running:
                dead = self._dead_required()
                if dead is not None:
                    raise self._group.failure(dead)
            if time.monotonic() >= deadline:
                raise TimeoutError(f"node {name} printed no line {prefix!r} within {timeout_s:g} s")
            time.sleep(_POLL_S)

    def wait_for(self, name: str, timeout_s: float | None = None, check: bool = False) -> int:
        """Wait for node ``name`` to exit and return its exit code.

        Its exit is then expected (``poll`` no longer reports it). The cell keeps running
        in every case; stopping it is left to the caller (``with``/``stop()``).

        Parameters
        ----------
        name : str
            The node's label.
        timeout_s : float, optional
            How long to wait (default: for ever).
        check : bool
            Also fail if ``name`` itself exits with a nonzero code.

        Returns
        -------
        int
            The node's exit code.

        Raises
        ------
        CellError
            If another required node exits first (naming that one), or with ``check``.
        TimeoutError
            After ``timeout_s``.
        """
        target = self._group.node(name)
        if target.proc is None:
            raise RuntimeError(f"node {name} was not started")
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            if self._stopper.running:
                other = self._dead_required(exclude=name)
                if other is not None:
                    raise self._group.failure(other)
            rc = target.returncode()
            if rc is not None:
                target.expected_exit = True
                if check and rc != 0:
                    raise CellError(name, rc, self.last_lines(name))
                return rc
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(f"node {name} did not exit within {timeout_s:g} s")
            time.sleep(_POLL_S)

    # -- stop ---------------------------------------------------------------------------------

    def stop(self, together: bool = False) -> dict[str, int | None]:
        """Stop every node; return name -> exit code (``None``: could not be reaped).

        SIGTERM to the process groups of the ordinary nodes, up to ``grace_s`` for them
        to exit, SIGKILL for the survivors; then the same for the ``stop_last`` nodes
        (with ``together``, once the recorder said it holds everything, all in one batch).
        Idempotent: later calls return the first call's result. A Ctrl-C while stopping
        turns the remaining grace periods into an immediate SIGKILL.
        """
        return self._stopper.stop(together)


def supervise(cell: Cell, until: Callable[[], bool], poll_s: float = 0.05, timeout_s: float | None = None) -> None:
    """Call ``cell.poll()`` until ``until()`` is true.

    Parameters
    ----------
    cell : Cell
        A started cell.
    until : callable
        The condition, called after every poll.
    poll_s : float
        The interval between polls.
    timeout_s : float, optional
        How long to wait (default: for ever).

    Raises
    ------
    CellError
        If a required node exits first.
    TimeoutError
        After ``timeout_s``.
    """
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    while True:
        cell.poll()
        if until():
            return
        if deadline is not None and time.monotonic() >= deadline:
            raise TimeoutError(f"condition not met within {timeout_s:g} s")
        time.sleep(poll_s)
