"""How a cell stops, and how the launcher's own SIGINT/SIGTERM take part.

Stopping sends SIGTERM to each node's process group, waits ``grace_s`` and then sends
SIGKILL to whatever is left: first for the ordinary nodes, then for the ``stop_last``
ones (the bag recorder), so these see everything the others produced.

While the cell runs in the main thread, a SIGTERM to the launcher (when no other handler
is installed) is turned into ``KeyboardInterrupt``, so it ends in a clean stop like a
Ctrl-C. During the stop, a second Ctrl-C (or SIGTERM) does not interrupt it but skips the
remaining grace periods: SIGKILL at once.
"""

from __future__ import annotations

import atexit
import logging
import signal
import threading
import time
from types import FrameType
from typing import Any

from stage_cell.launch.process_group import NodeProcess, ProcessGroup

__all__ = ["StopPolicy"]

_log = logging.getLogger("stage_cell.launcher")  # one logger for the whole launcher

_POLL_S = 0.02
_KILL_WAIT_S = 5.0  # how long to wait for the kernel to reap a SIGKILLed process


class StopPolicy:
    """Stops the nodes of a process group, once, in order.

    Parameters
    ----------
    group : ProcessGroup
        The nodes.
    grace_s : float
        How long the nodes of each batch (ordinary, then ``stop_last``) have after
        SIGTERM before they get SIGKILL.
    """

    def __init__(self, group: ProcessGroup, grace_s: float) -> None:
        self.group = group
        self.grace_s = grace_s
        self._armed = False
        self._stopping = False
        self._hurry = False
        self._result: dict[str, int | None] | None = None
        self._prev_sigterm: Any = None
        self._sigterm_installed = False

    @property
    def armed(self) -> bool:
        """Whether :meth:`arm` was called (the cell was started)."""
        return self._armed

    @property
    def running(self) -> bool:
        """Armed, and no stop has begun."""
        return self._armed and not self._stopping and self._result is None

    def arm(self) -> None:
        """Call before spawning: from now on :meth:`stop` runs at exit and SIGTERM means ``KeyboardInterrupt``."""
        self._armed = True
        atexit.register(self.stop)
        self._install_sigterm()

    def stop(self, together: bool = False) -> dict[str, int | None]:
        """Stop every node.

        SIGTERM to the process groups of the ordinary nodes, up to ``grace_s`` for them to
        exit, SIGKILL for the survivors; then the same for the ``stop_last`` nodes. With
        ``together`` (the recorder already holds everything: the end-of-run handshake) all
        nodes are stopped in one batch.
        Idempotent: later calls return the first call's result. Re-entered while stopping
        (from a signal handler or another thread), it makes the running stop hurry and
        returns the exit codes as they are.

        Returns
        -------
        dict
            Label -> exit code of every spawned node (``None``: could not be reaped);
            empty if the policy was never armed.
        """
        if self._result is not None:
            return dict(self._result)
        if not self._armed:
            return {}
        if self._stopping:
            self._hurry = True
            return self.group.returncodes()
        self._stopping = True
        prev_sigint = self._swap_sigint()
        try:
            spawned = self.group.spawned()
            batches = [spawned] if together else [[n for n in spawned if not n.spec.stop_last],
                                                  [n for n in spawned if n.spec.stop_last]]
            for batch in batches:
                self._stop_batch(batch)
            self._result = {n.label: n.proc.returncode for n in spawned if n.proc is not None}
        finally:
            self._restore_sigint(prev_sigint)
            self._restore_sigterm()
            try:
                atexit.unregister(self.stop)
            except Exception:  # noqa: BLE001 - never fail a stop over bookkeeping
                pass
        _log.debug("cell stopped: %s", self._result)
        return dict(self._result)

    def _stop_batch(self, batch: list[NodeProcess]) -> None:
        running = [n for n in batch if n.returncode() is None]
        for node in _one_per_process(running):
            node.signal(signal.SIGTERM)
        deadline = time.monotonic() + self.grace_s
        while any(n.returncode() is None for n in running) and not self._hurry:
            if time.monotonic() >= deadline:
                break
            time.sleep(_POLL_S)
        survivors = [n for n in running if n.returncode() is None]
        survivors = _one_per_process(survivors)
        for node in survivors:
            _log.warning("node %s did not stop within %g s of SIGTERM; sending SIGKILL", node.spec.process_label,
                         self.grace_s)
            node.signal(signal.SIGKILL)
        for node in survivors:
            if not node.reap(_KILL_WAIT_S):
                assert node.proc is not None
                _log.error("node %s (pid %d) could not be reaped after SIGKILL", node.label, node.proc.pid)
        # Anything the node left behind in its process group (it was the leader and has
        # just been reaped, so the group id cannot have been reused yet).
        for node in batch:
            if node.proc is not None and node.proc.returncode is not None:
                node.signal(signal.SIGKILL, quiet=True)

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


def _one_per_process(nodes: list[NodeProcess]) -> list[NodeProcess]:
    """The first node of each process (the nodes of a composed process share it: one signal is enough)."""
    seen: set[int] = set()
    first = []
    for node in nodes:
        if node.proc is not None and node.proc.pid not in seen:
            seen.add(node.proc.pid)
            first.append(node)
    return first


def _sigterm_to_interrupt(signum: int, frame: FrameType | None) -> None:
    raise KeyboardInterrupt(f"signal {signum}")
