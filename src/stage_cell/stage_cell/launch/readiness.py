"""The readiness handshake: a node is ready when its log holds the line ``READY <name>``.

``<name>`` is the node's bare ROS name (what ``node.get_name()`` returns, without the
namespace; see ``docs/ros_cell.md``). Errors name nodes by their label.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable

from stage_cell.launch.process_group import NodeProcess, ProcessGroup
from stage_cell.launch.spec import CellError

__all__ = ["Readiness"]

_log = logging.getLogger("stage_cell.launcher")  # one logger for the whole launcher

_POLL_S = 0.02


class _ReadyScan:
    """Incremental scan of one node's log for its ``READY <name>`` line."""

    def __init__(self, node: NodeProcess) -> None:
        self.node = node
        self.want = f"READY {node.spec.name}".encode()
        self.ready = False
        self._offset = 0
        self._partial = b""

    def scan(self) -> bool:
        """Read what the node wrote since the last scan; True once its READY line was seen."""
        if self.ready:
            return True
        try:
            with open(self.node.log_path, "rb") as fh:
                fh.seek(self._offset)
                data = fh.read()
        except FileNotFoundError:
            return False
        if not data:
            return False
        self._offset += len(data)
        lines = (self._partial + data).split(b"\n")
        self._partial = lines.pop()  # not yet ended by a newline
        if any(line.strip() == self.want for line in lines):
            self.ready = True
        return self.ready

    def final_scan(self) -> bool:
        """After the node exited: also count an unterminated last line."""
        if self.scan():
            return True
        if self._partial.strip() == self.want:
            self.ready = True
        return self.ready


class Readiness:
    """Waits until every node of a process group is ready, or fails naming the ones that are not.

    Parameters
    ----------
    group : ProcessGroup
        The spawned nodes.
    timeout_s : float
        How long all of them together may take.
    """

    def __init__(self, group: ProcessGroup, timeout_s: float) -> None:
        self.group = group
        self.timeout_s = timeout_s

    def wait(self, stop: Callable[[], object]) -> None:
        """Wait until every node has printed its READY line.

        Parameters
        ----------
        stop : callable
            Stops the cell; called before a failure is raised, so that the error's log
            tails hold what the nodes wrote while they stopped.

        Raises
        ------
        CellError
            At once if a node exits before it is ready, or if a ``required`` node exits
            (ready or not); after ``timeout_s`` naming every node that is not ready.
        """
        scans = [_ReadyScan(node) for node in self.group.nodes.values()]
        deadline = time.monotonic() + self.timeout_s
        while True:
            for scan in scans:
                rc = scan.node.returncode()
                if rc is None:
                    scan.scan()
                    continue
                if not scan.final_scan():
                    raise self._fail(scan.node, rc, f"exited with code {rc} before it was ready", stop)
                if scan.node.spec.required:
                    raise self._fail(scan.node, rc, f"exited with code {rc} while the cell was starting", stop)
            if all(scan.ready for scan in scans):
                _log.debug("all %d nodes ready", len(scans))
                return
            if time.monotonic() >= deadline:
                missing = [scan.node.label for scan in scans if not scan.ready]
                stop()
                tail: list[str] = []
                for label in missing:
                    if len(missing) > 1:
                        tail.append(f"--- {label} ---")
                    tail.extend(self.group.last_lines(label))
                raise CellError(
                    ", ".join(missing),
                    None,
                    tail,
                    reason=f"not ready (no line 'READY <name>') within {self.timeout_s:g} s",
                    nodes=missing,
                )
            time.sleep(_POLL_S)

    def _fail(self, node: NodeProcess, rc: int, reason: str, stop: Callable[[], object]) -> CellError:
        """Stop the cell and build the error for ``node``, with its log's tail as it is after the stop."""
        stop()
        return self.group.failure(node, reason)
