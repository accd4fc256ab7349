"""What the launcher starts (:class:`NodeSpec`) and how a cell fails (:class:`CellError`)."""

from __future__ import annotations

import re
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

__all__ = ["CellError", "NodeSpec", "check_specs"]

_TOKEN = r"[A-Za-z][A-Za-z0-9_]*"
_NAME_RE = re.compile(_TOKEN)
_NAMESPACE_RE = re.compile(rf"/?(?:{_TOKEN}(?:/{_TOKEN})*)?")


class CellError(RuntimeError):
    """A node of the cell failed: it exited while the cell was running, or never became ready.

    Parameters
    ----------
    node : str
        The node's label (see :attr:`NodeSpec.label`); for several nodes, their labels
        joined with ``", "``.
    returncode : int or None
        The node's exit code (negative: killed by that signal; ``None`` if it had not exited).
    log_tail : list of str
        The last lines of its log.
    reason : str, optional
        What went wrong; default ``"exited with code <returncode>"``.
    nodes : iterable of str, optional
        The labels of all nodes concerned; default ``(node,)``.

    Attributes
    ----------
    node, nodes, returncode, log_tail, reason
        As given (``nodes`` as a tuple, ``log_tail`` as a list).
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
        label = "nodes" if ", " in node else "node"
        tail = "\n".join(self.log_tail) if self.log_tail else "(log is empty)"
        super().__init__(f"{label} {node} {reason}; last log lines:\n{tail}")


@dataclass
class NodeSpec:
    """One node process of the cell.

    Parameters
    ----------
    name : str
        The ROS node name (``-r __node:=<name>``), without namespace.
    module : str
        The Python module run as ``python -m <module>``.
    parameters : dict
        The node's ``ros__parameters``; written to ``run_dir/params/<label>.yaml`` as
        ``{<key>: {"ros__parameters": parameters}}``, where the key is ``name`` for a node
        in the root namespace and the fully qualified name ``/<namespace>/<name>``
        otherwise (rclpy matches params files by fully qualified name).
    stop_last : bool
        Stop this node only after all the others have exited (the bag recorder).
    required : bool
        If the node exits, with any code, while the cell is running, the cell fails.
    env : dict, optional
        Laid over the cell's environment for this node only.
    cpus : tuple of int, optional
        The CPUs the process (and every thread it starts) may run on.
    namespace : str
        A ROS namespace such as ``"step"``, ``"/step"`` or ``"/master/x"``; ``""`` (or
        ``"/"``) for the root namespace. A namespaced node is started with
        ``-r __ns:=/<namespace>`` and known to the launcher by its :attr:`label`.
    process : str
        ``""``: the node runs in a process of its own (``python -m <module>``). Else the label of
        the composed process that hosts it with the other nodes of the same ``process``
        (``python -m stage_cell.nodes.host``, in the order of the specs: the schedule's order);
        the node keeps its name, namespace, parameters and topics (ROS 2 composition). Nodes of
        one process share its ``cpus`` (those of its first node).
    intra_process : bool
        In a composed process: hand samples to the readers of the same process directly while
        nobody else listens (:mod:`stage_cell.nodes.intra_process`); else every sample goes
        through DDS (one process's value: its first node's).
    lockstep : str
        In a composed process: the group of lockstep nodes (a plant, its controllers, its streams) that the
        host steps together in memory as one body (:mod:`stage_cell.nodes.lockstep_group`); ``""``: the
        node runs its own body.
    """

    name: str
    module: str
    parameters: dict[str, Any] = field(default_factory=dict)
    stop_last: bool = False
    required: bool = True
    env: dict[str, str] | None = None
    cpus: tuple[int, ...] | None = None
    namespace: str = ""
    process: str = ""
    intra_process: bool = True
    lockstep: str = ""

    @property
    def process_label(self) -> str:
        """The label of the process that runs the node: its :attr:`process`, or its own label."""
        return self.process or self.label

    @property
    def ros_namespace(self) -> str:
        """The absolute namespace ``/<namespace>`` (leading slash added), ``""`` for the root namespace."""
        ns = self.namespace.removeprefix("/")
        return f"/{ns}" if ns else ""

    @property
    def label(self) -> str:
        """The launcher's name for the node: ``name``, or ``<namespace>.<name>`` with dots for slashes.

        It names the node's files (``params/<label>.yaml``, ``logs/<label>.log``) and the
        node in :class:`CellError` and in every ``Cell`` method taking or returning names,
        so that equally named nodes of two namespaces do not collide.
        """
        ns = self.ros_namespace
        return f"{ns[1:].replace('/', '.')}.{self.name}" if ns else self.name

    @property
    def fully_qualified_name(self) -> str:
        """The node's ROS name with its namespace: ``/<namespace>/<name>`` (``/<name>`` in the root)."""
        return f"{self.ros_namespace}/{self.name}"


def check_specs(specs: Iterable[NodeSpec]) -> None:
    """Check that the nodes of one cell have valid, distinct names and namespaces.

    Parameters
    ----------
    specs : iterable of NodeSpec
        The nodes of the cell.

    Raises
    ------
    ValueError
        If two nodes have the same label, or a name or namespace is not a valid ROS one.
    """
    specs = list(specs)
    labels = [s.label for s in specs]
    dupes = sorted({n for n in labels if labels.count(n) > 1})
    if dupes:
        raise ValueError(f"duplicate node names: {', '.join(dupes)}")
    composed = {s.process for s in specs if s.process}
    clash = sorted(composed & set(labels))
    if clash:
        raise ValueError(f"process names that are also node labels: {', '.join(clash)}")
    for spec in specs:
        if spec.process and spec.stop_last:
            raise ValueError(f"node {spec.label} is stopped last (the recorder): it needs a process of its own")
        if spec.lockstep and not spec.process:
            raise ValueError(f"node {spec.label} is in lockstep group {spec.lockstep!r} but in no composed process")
        if spec.process and not _NAME_RE.fullmatch(spec.process):
            raise ValueError(f"invalid process name {spec.process!r} of node {spec.label}")
        if not _NAME_RE.fullmatch(spec.name):
            raise ValueError(f"invalid ROS node name {spec.name!r}")
        if not _NAMESPACE_RE.fullmatch(spec.namespace):
            raise ValueError(f"invalid ROS namespace {spec.namespace!r} of node {spec.name}")
