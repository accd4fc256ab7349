"""The node host: one process, one thread, any number of the cell's nodes, stepped in schedule order.

ROS 2 composition puts several nodes in one process, each still its own node (own name,
namespace, parameters, topics, seen by every ROS tool as before); ``rclcpp_components``
containers do it for C++. This is the same for the cell's rclpy nodes, with one more
property the lockstep needs: the nodes of one process run in **one thread**, each as a body
(a generator, :data:`stage_cell.nodes.common.Body`) that runs until it cannot go on and then
yields a :class:`~stage_cell.nodes.common.Wait`. The host resumes its bodies in the order it
was given them (the launcher gives them in schedule order: plant, then the controllers of its
lockstep, then the preview chain), round after round:

- Delivery between two nodes of one rclpy context is synchronous (one DDS participant per
  context: a ``publish`` hands the sample to the readers of the same participant before it
  returns; measured by ``stagecell bench --engine ros``, which counts the takes that found
  nothing). So after the plant publishes the measurement of tick k and yields, its controller,
  resumed next in the same round, takes it at once, and so on along the critical path: a hop
  costs a ``publish`` and a ``take``, not a wake-up of another process.
- Where delivery is not synchronous (a reader in another process, or a DDS that queues), a
  round in which no body took anything ends in one wait on the WaitSet of every subscription
  of every receiver that yielded, with the SIGINT/SIGTERM guard, until data comes or the
  earliest deadline of a waiting body. The fallback is always there; it costs nothing while
  the rounds make progress.
- Bodies whose work is callbacks (the trajectory generator: services, an action, ``/clock``,
  the truth) yield :data:`~stage_cell.nodes.common.SPIN_CALLBACKS` once; their nodes go into
  one executor of the process. Where lockstep bodies share the process, a thread of its own
  spins that executor (an empty ``spin_once`` of the generator's node costs about 170 us of
  Python: spinning it between rounds took more time than the lockstep itself on a cell with
  64-tick chunks); its callbacks only ever touch their own node's state and publish, and the
  samples do not depend on when they run (every stream is by tick). Alone in a process, the
  callback nodes are spun by the host's own thread, whose wait is then the executor's.

Where a lockstep is whole in the process (a plant, its controllers, its streams: the manifest's
``lockstep`` group of each, written by :func:`stage_cell.engine.ros.compose`), its nodes run as one
body, :func:`stage_cell.nodes.lockstep_group.body`, which steps them in memory with the offline
engine's classes; the host resumes that body where the group's first node stands, and the preview
chain's nodes keep bodies of their own.

Each hosted node writes its lines (``READY``, ``DONE``, ``ERROR``) to its own log: the host
points ``sys.stdout`` and ``sys.stderr`` at the node's log while the node's body runs (one
thread, so this is exact). What a node logs through ``node.get_logger()`` goes to rcutils as
always (the console of the process, which is the process's log, and ``/rosout``) and, when
rcutils let it through, to the node's own log as well (:class:`_TeeLogger`).

A body that raises ends the process with exit code 1 after the host has written
``ERROR <node>: ...`` to that node's log and ``FAILED <label>`` to the process's log (the
launcher names the node from it); the other bodies are closed (their exit stacks run). A
SIGINT/SIGTERM is thrown into every body as ``KeyboardInterrupt`` (a plant prints its
``DONE ... stopped=1`` line), and the process exits 0.

``python -m stage_cell.nodes.host MANIFEST.yaml`` runs the nodes a manifest lists (the
launcher writes it, :mod:`stage_cell.launch.process_group`); :func:`run_node` runs one node in a
process of its own (``per-node``, and each node module's ``main``) through the same host.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import threading
import time
import traceback
from collections.abc import Callable, Generator
from contextlib import ExitStack
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import yaml

from stage_cell.nodes import lockstep_group
from stage_cell.nodes.common import SPIN_CALLBACKS, Body, LeanReceiver, NodeFailure, Wait, exit_code, fail
from stage_cell.nodes.intra_process import BusPublisher, LocalBus
from stage_cell.nodes.lockstep_group import Member, MemberFailure

if TYPE_CHECKING:
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

#: While a callback thread runs, the host's waits last at most this long (wall seconds): what a callback hands
#: over inside the process (the bus) does not wake a DDS WaitSet.
CALLBACK_PERIOD_S = 0.005
#: A body yields ``Wait(None, None)``: resume it after this long anyway (a bug would otherwise hang silently).
_IDLE_S = 1.0


@dataclass
class HostedNode:
    """One node of the process: its label (the launcher's name), node, body and where it writes."""

    label: str
    node: Node
    body: Generator[Any, None, int]
    stack: ExitStack
    out: TextIO | None = None  # None: the process's own stdout/stderr
    wait: Wait | None = None
    busy_s: float = 0.0  # wall time inside its body after its first resume (its set-up): its work, publish, take
    resumes: int = 0
    done: bool = False
    parked: bool = False  # its callbacks run in the host's executor
    code: int = 0
    failed: str = ""  # a group's node that failed (:class:`~stage_cell.nodes.lockstep_group.MemberFailure`)


@dataclass
class NodeHost:
    """Runs the bodies of the nodes of one process in one thread (see the module docstring)."""

    context: Context
    nodes: list[HostedNode] = field(default_factory=list)
    rounds: int = 0
    waits: int = 0  # rounds that ended in a wait (no body took anything)
    wait_s: float = 0.0  # wall time in those waits
    callback_cpu_s: float = 0.0  # CPU time of the thread that spins the callback nodes (when there is one)

    def __post_init__(self) -> None:
        from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
        from rclpy.signals import SignalHandlerGuardCondition

        self._rclpy = _rclpy
        self._guard = SignalHandlerGuardCondition(context=self.context)
        self._executor: SingleThreadedExecutor | None = None
        self._receivers: dict[int, LeanReceiver] = {}
        self._wait_set: Any = None
        self._spinner: threading.Thread | None = None
        self._spinning = False
        self._callback_error: Exception | None = None

    def add(self, label: str, node: Node, body: Generator[Any, None, int], stack: ExitStack,
            out: TextIO | None = None) -> None:
        """Host ``node``; ``body`` is resumed after the bodies added before it, every round."""
        self.nodes.append(HostedNode(label, node, body, stack, out))

    # -- running ------------------------------------------------------------------------------------

    def run(self) -> int:
        """Run every body until all have returned, one fails (1) or a SIGINT/SIGTERM stops the process (0)."""
        try:
            while any(not n.done for n in self.nodes):
                progress = self._round()
                failed = next((n for n in self.nodes if n.done and n.code), None)
                if failed is not None:
                    self._close_all()
                    print(f"FAILED {failed.failed or failed.label}", file=sys.__stderr__, flush=True)
                    return failed.code
                if self._callback_error is not None:
                    error, self._callback_error = self._callback_error, None
                    self._callback_failed(error)
                    continue
                if not progress:
                    self._wait()
            return max((n.code for n in self.nodes), default=0)
        except KeyboardInterrupt:
            self._interrupt_all()
            return 0

    def _round(self) -> bool:
        """Resume every runnable body once, in order; True if any of them took a message."""
        self.rounds += 1
        before = self._taken()
        for hosted in self.nodes:
            if not (hosted.done or hosted.parked):
                self._resume(hosted)
                if hosted.done and hosted.code:
                    return True
        return self._taken() != before

    def _taken(self) -> int:
        return sum(r.taken for r in self._receivers.values())

    def _resume(self, hosted: HostedNode, throw: BaseException | None = None) -> None:
        saved = sys.stdout, sys.stderr
        if hosted.out is not None:
            sys.stdout = sys.stderr = hosted.out
        started = time.perf_counter()
        try:
            yielded = hosted.body.throw(throw) if throw is not None else next(hosted.body)
        except StopIteration as stop:
            hosted.done, hosted.code = True, int(stop.value or 0)
            return
        except MemberFailure as exc:  # a group named the node that failed and wrote its ERROR line
            hosted.done, hosted.code, hosted.failed = True, 1, exc.label
            return
        except BaseException as exc:
            hosted.done = True
            hosted.code = 0 if throw is not None and isinstance(exc, type(throw)) else exit_code(self.context, exc)
            if hosted.code:
                message = str(exc) if isinstance(exc, NodeFailure) else f"{type(exc).__name__}: {exc}"
                print(f"ERROR {hosted.node.get_name()}: {message}", file=sys.stderr, flush=True)
            elif isinstance(exc, KeyboardInterrupt) and throw is None:
                raise  # a body saw the stop first (the signal shut the context down): stop them all
            return
        finally:
            if hosted.resumes:
                hosted.busy_s += time.perf_counter() - started
            hosted.resumes += 1
            if hosted.out is not None:
                hosted.out.flush()
            sys.stdout, sys.stderr = saved
        if yielded == SPIN_CALLBACKS:
            self._park(hosted)
        elif isinstance(yielded, Wait):
            hosted.wait = yielded
            if yielded.receiver is not None and id(yielded.receiver) not in self._receivers:
                self._receivers[id(yielded.receiver)] = yielded.receiver
                self._wait_set = None
        else:
            raise TypeError(f"node {hosted.label} yielded {yielded!r}, not a Wait")

    def _park(self, hosted: HostedNode) -> None:
        from rclpy.executors import SingleThreadedExecutor

        if self._executor is None:
            self._executor = SingleThreadedExecutor(context=self.context)
        self._executor.add_node(hosted.node)
        hosted.parked = True
        if self._spinner is None and any(not (n.done or n.parked) for n in self.nodes):
            self._start_spinner()

    def _start_spinner(self) -> None:
        """The callback nodes' executor in a thread of its own (lockstep bodies share the process)."""
        self._spinning = True
        self._spinner = threading.Thread(target=self._spin, name="callbacks", daemon=True)
        self._spinner.start()

    def _spin(self) -> None:
        assert self._executor is not None
        while self._spinning and self.context.ok():
            self.callback_cpu_s = time.thread_time()  # this thread's CPU time so far: the callbacks' share
            try:
                self._executor.spin_once(timeout_sec=0.1)  # bounded: rclpy can lose a signal's wake-up
            except Exception as exc:  # noqa: BLE001 - a callback raised: the host's thread fails its node
                if self.context.ok():
                    self._callback_error = exc
                return

    def _callback_failed(self, exc: Exception) -> None:
        """A callback raised out of the executor: the node whose callback it was fails with the error (the callback
        node whose object, or whose owner's ``node``, is ``self`` in a frame of the traceback; else the first)."""
        parked = [n for n in self.nodes if n.parked and not n.done]
        owners = [f.f_locals.get("self") for f, _ in traceback.walk_tb(exc.__traceback__)]
        frames = {id(o) for o in owners} | {id(getattr(o, "node", None)) for o in owners}
        owner = next((n for n in parked if id(n.node) in frames), parked[0] if parked else self.nodes[0])
        message = f"{type(exc).__name__}: {exc} (in a callback)"
        print(f"ERROR {owner.node.get_name()}: {message}", file=owner.out or sys.stderr, flush=True)
        owner.done, owner.code = True, 1

    def _wait(self) -> None:
        """No body took anything: wait for data on any receiver, the stop guard or the earliest deadline."""
        self.waits += 1
        now = time.monotonic()
        try:
            self._wait_from(now)
        finally:
            self.wait_s += time.monotonic() - now

    def summary(self) -> str:
        """The ``HOST ... done:`` figures: rounds, waits, the time waiting and the time in each body."""
        busy = ",".join(f"{n.label}:{n.busy_s:.3f}" for n in self.nodes)
        return (f"rounds={self.rounds} waits={self.waits} wait_s={self.wait_s:.3f} busy_s={busy} "
                f"callback_thread_cpu_s={self.callback_cpu_s:.3f}")

    def _wait_from(self, now: float) -> None:
        deadlines = [n.wait.deadline for n in self.nodes
                     if not (n.done or n.parked) and n.wait is not None and n.wait.deadline is not None]
        timeout = max(min(deadlines) - now if deadlines else _IDLE_S, 0.0)
        if self._executor is not None and self._spinner is None and all(n.done or n.parked for n in self.nodes):
            # only callback nodes are left (a trajectory generator in a process of its own): the executor's
            # wait is the wait (bounded: rclpy can lose the wake-up of a signal, see spin_until_stopped)
            try:
                self._executor.spin_once(timeout_sec=min(timeout, 0.25))
            except KeyboardInterrupt:
                raise
            except Exception as exc:  # noqa: BLE001 - a callback raised
                if not self.context.ok():
                    raise KeyboardInterrupt from None
                self._callback_failed(exc)
            if not self.context.ok():
                raise KeyboardInterrupt
            return
        if self._spinner is not None:
            timeout = min(timeout, CALLBACK_PERIOD_S)
        subscriptions = [s for r in self._receivers.values() for s in r.subscriptions]
        if self._wait_set is None:
            self._wait_set = self._rclpy.WaitSet(len(subscriptions), 1, 0, 0, 0, 0, self.context.handle)
        ws = self._wait_set
        ws.clear_entities()
        for subscription in subscriptions:
            ws.add_subscription(subscription.handle)
        ws.add_guard_condition(self._guard.handle)
        ws.wait(int(timeout * 1e9))
        guards = ws.get_ready_entities("guard_condition")
        if (guards and self._guard.handle.pointer in guards) or not self.context.ok():
            raise KeyboardInterrupt

    # -- stopping -----------------------------------------------------------------------------------

    def _interrupt_all(self) -> None:
        """A stop: every body sees ``KeyboardInterrupt`` where it waits (its except and finally blocks run)."""
        for hosted in self.nodes:
            if not hosted.done:
                self._resume(hosted, KeyboardInterrupt())
                if not hosted.done:  # it went on waiting: it has had its chance
                    hosted.body.close()
                    hosted.done = True
        self._close_all()

    def _close_all(self) -> None:
        for hosted in self.nodes:
            if not hosted.done:
                saved = sys.stdout, sys.stderr
                if hosted.out is not None:
                    sys.stdout = sys.stderr = hosted.out
                try:
                    hosted.body.close()
                except BaseException:  # noqa: BLE001 - closing is best effort
                    pass
                finally:
                    sys.stdout, sys.stderr = saved
                hosted.done = True

    def shutdown(self) -> None:
        """Close every body and its exit stack, destroy the executor and the guard (idempotent)."""
        self._close_all()
        for hosted in self.nodes:
            saved = sys.stdout, sys.stderr
            if hosted.out is not None:
                sys.stdout = sys.stderr = hosted.out
            try:
                hosted.stack.close()
            finally:
                sys.stdout, sys.stderr = saved
        if self._spinner is not None:
            self._spinning = False
            self._spinner.join(timeout=2.0)
            self._spinner = None
        if self._executor is not None:
            self._executor.shutdown(timeout_sec=1.0)
            self._executor = None
        try:
            self._guard.destroy()
        except Exception:  # noqa: BLE001 - best effort at shutdown
            pass


# -- a composed process -----------------------------------------------------------------------------


class _TeeLogger:
    """A node's rcutils logger that also writes what it logged to the node's own log file."""

    def __init__(self, logger: Any, out: TextIO) -> None:
        self._logger = logger
        self._out = out

    def __getattr__(self, name: str) -> Any:
        return getattr(self._logger, name)

    def _tee(self, logged: bool, level: str, message: str) -> bool:
        if logged:
            self._out.write(f"[{level}] [{time.time():.9f}] [{self._logger.name}]: {message}\n")
            self._out.flush()
        return logged

    # one call of the rcutils logger per severity: rclpy keys its filters by the calling line, and a
    # line that logs at two severities is an error there
    def debug(self, message: str, **kwargs: Any) -> bool:
        return self._tee(self._logger.debug(message, **kwargs), "DEBUG", message)

    def info(self, message: str, **kwargs: Any) -> bool:
        return self._tee(self._logger.info(message, **kwargs), "INFO", message)

    def warning(self, message: str, **kwargs: Any) -> bool:
        return self._tee(self._logger.warning(message, **kwargs), "WARN", message)

    def warn(self, message: str, **kwargs: Any) -> bool:
        return self._tee(self._logger.warning(message, **kwargs), "WARN", message)

    def error(self, message: str, **kwargs: Any) -> bool:
        return self._tee(self._logger.error(message, **kwargs), "ERROR", message)

    def fatal(self, message: str, **kwargs: Any) -> bool:
        return self._tee(self._logger.fatal(message, **kwargs), "FATAL", message)


def hosted_node(name: str, namespace: str, cli_args: list[str], out: TextIO, bus: LocalBus | None,
                scenarios: dict | None = None) -> Node:
    """An rclpy node of a composed process: its own name, namespace and arguments; its logger tees to ``out``;
    with a ``bus``, its SampleBlock publishers and lockstep readers deliver inside the process
    (:mod:`stage_cell.nodes.intra_process`); ``scenarios`` is the process's scenarios by file, loaded once and
    shared by its nodes (:func:`stage_cell.nodes.common.cell_scenario`)."""
    from rclpy.node import Node
    from stage_interfaces.msg import SampleBlock

    class _HostedRosNode(Node):
        def get_logger(self) -> Any:
            return self._tee

        def create_publisher(self, msg_type: Any, topic: str, *args: Any, **kwargs: Any) -> Any:
            publisher = super().create_publisher(msg_type, topic, *args, **kwargs)
            return BusPublisher(publisher, bus) if bus is not None and msg_type is SampleBlock else publisher

    node = _HostedRosNode(name, namespace=namespace or None, cli_args=cli_args, use_global_arguments=False)
    node._tee = _TeeLogger(Node.get_logger(node), out)
    node.intra_process = bus
    node.scenarios = scenarios if scenarios is not None else {}
    return node



def read_manifest(path: Path) -> dict:
    """The manifest of a composed process: ``process`` (its label) and ``nodes``, each with ``label``,
    ``module``, ``name``, ``namespace``, ``params_file`` and ``log_file``."""
    document = yaml.safe_load(Path(path).read_text())
    if not isinstance(document, dict) or not isinstance(document.get("nodes"), list):
        raise ValueError(f"{path}: a host manifest has 'process' and a list 'nodes'")
    return document


def node_arguments(entry: dict) -> list[str]:
    """The ``--ros-args`` of one hosted node: its params file (keyed by its fully qualified name)."""
    return ["--ros-args", "--params-file", str(entry["params_file"])]


def run_node(name: str, body: Callable[[Node, ExitStack], Body | int], argv: list[str] | None = None) -> int:
    """The life of a node in a process of its own: ``rclpy.init``, the node, its body, teardown.

    A generator ``body`` (a lockstep node) is run by a :class:`~stage_cell.nodes.host.NodeHost` holding
    this one node, exactly as a composed process runs several; a plain function (the recorder) is
    called. Exit codes mean what :func:`stage_cell.nodes.host.exit_code` says: a SIGINT/SIGTERM is a
    stop (0), a :class:`NodeFailure` or any other error is printed as ``ERROR <name>: ...`` (1).
    """
    import rclpy

    rclpy.init(args=argv if argv is not None else sys.argv)
    node = rclpy.create_node(name)
    host = NodeHost(node.context)
    try:
        with ExitStack() as stack:
            result = body(node, stack)
            if not isinstance(result, Generator):
                return result
            host.add(node.get_name(), node, result, stack)
            return host.run()
    except BaseException as exc:  # noqa: BLE001 - one place decides what an exit means
        code = exit_code(node.context, exc)
        if code:
            fail(name, str(exc) if isinstance(exc, NodeFailure) else f"{type(exc).__name__}: {exc}")
        return code
    finally:
        host.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="stagecell-host",
        description="Run the nodes a manifest lists, of any kinds, in one process and one thread (ROS 2 "
                    "composition), stepped in the manifest's order: the schedule's order of a tick. The launcher "
                    "writes the manifest (stagecell run/launch --layout per-plant|single: RUN/hosts/<process>.yaml). "
                    "Same as python -m stage_cell.nodes.host.")
    parser.add_argument("manifest", type=Path, help="YAML: process, nodes[label, module, name, namespace, "
                                                    "params_file, log_file]")
    args, _ros_args = parser.parse_known_args(argv if argv is not None else sys.argv[1:])
    try:
        manifest = read_manifest(args.manifest)
    except (OSError, ValueError, yaml.YAMLError) as exc:
        print(f"error: host manifest: {exc}", file=sys.stderr)
        return 2
    import rclpy

    bus = LocalBus() if manifest.get("intra_process", True) else None
    scenarios: dict = {}  # by file: parsed once for all nodes of the process (each still builds its own block)

    rclpy.init(args=[])
    context = rclpy.get_default_context()
    host = NodeHost(context)
    logs: list[TextIO] = []
    created: list[Node] = []
    try:
        groups: dict[str, list[Member]] = {}
        for entry in manifest["nodes"]:
            log = open(entry["log_file"], "a", buffering=1)
            logs.append(log)
            node = hosted_node(entry["name"], entry.get("namespace", ""), node_arguments(entry), log, bus, scenarios)
            created.append(node)
            group = entry.get("lockstep", "")
            if group:  # the lockstep nodes of the group run as one body, resumed where its first node stands
                if group not in groups:
                    groups[group] = []
                    stack = ExitStack()
                    host.add(group, node, lockstep_group.body(groups[group], stack), stack, out=log)
                groups[group].append(Member(entry["label"], node, log, entry["module"]))
                continue
            body = importlib.import_module(entry["module"]).body
            stack = ExitStack()
            host.add(entry["label"], node, body(node, stack), stack, out=log)
        print(f"HOST {manifest.get('process', '')} nodes={','.join(e['label'] for e in manifest['nodes'])}",
              flush=True)
        code = host.run()
        print(f"HOST {manifest.get('process', '')} done: {host.summary()} "
              f"intra_process_samples={bus.local_samples if bus is not None else 0}", flush=True)
        return code
    except KeyboardInterrupt:
        return 0
    finally:
        host.shutdown()
        for node in created:
            node.destroy_node()
        for log in logs:
            log.close()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
