"""Channel layouts and topic names of the cell: the one place that defines them.

Every time series of the cell travels as a ``SampleBlock`` whose ``channel_names``
follow a fixed layout (DESIGN.md "Interfaces"). The nodes build their messages
with these functions, the recorder and :mod:`stage_cell.analysis` read them back
with them, and the tests compare against them, so a layout change is one edit here.

Layouts (``<name>`` is a plant's state, output or input name, ``<axis>`` a tracked output):

=================  ==========================================================  =====================
topic port         channels                                                    producer
=================  ==========================================================  =====================
``reference``      ``<axis>.d0 .. <axis>.dK`` per axis (K: trajectory order)  trajectory block
``feedforward``    ``u_o.<input>`` per plant input, ``nominal.<signal>``       feedforward block
``input``          the driven plant inputs ``<input>`` (no prefix)             feedback block
``feedback_log``   ``u_fb.<input>`` per driven input                           feedback block
``measurement``    the plant outputs ``<output>`` (no prefix)                  plant
``measurement_log````y_meas.<output>``                                         plant
``truth``          ``x.<state>``, ``y.<output>``, ``u.<input>`` (applied),     plant
                   ``u_cmd.<input>`` (commanded)
=================  ==========================================================  =====================

Names (DESIGN.md "The cell as a graph"): each plant instance has a namespace; its
topics are ``/<namespace>/<port>``. A controller block's own topics are
``/<namespace>/<port>`` when it is the only block of its kind on the plant, else
``/<namespace>/<block>/<port>``. The single-loop short form uses the namespace
``stage`` and puts its nodes in the root namespace, so it keeps the names of the
first cell (``/stage/input``, ``/trajectory_generator/move``, ...).
"""

from __future__ import annotations

from collections.abc import Sequence

#: Prefixes of the channel layouts above.
REFERENCE_DERIVATIVE = ".d"
FEEDFORWARD_INPUT = "u_o."
FEEDFORWARD_NOMINAL = "nominal."
FEEDBACK = "u_fb."
MEASURED = "y_meas."
STATE = "x."
OUTPUT = "y."
APPLIED_INPUT = "u."
COMMANDED_INPUT = "u_cmd."

#: Ports (last topic name component) of the cell's streams.
PORT_REFERENCE = "reference"
PORT_FEEDFORWARD = "feedforward"
PORT_INPUT = "input"
PORT_FEEDBACK_LOG = "feedback_log"
PORT_MEASUREMENT = "measurement"
PORT_MEASUREMENT_LOG = "measurement_log"
PORT_TRUTH = "truth"
PORT_CLOCK = "clock"
#: A trajectory block's accepted moves (stage_interfaces/MoveRecord), one message per move.
PORT_MOVE_LOG = "move_log"

#: The namespace of the single-loop short form (its topics are ``/stage/...``).
SHORT_FORM_NAMESPACE = "stage"


def reference_channels(axes: Sequence[str], max_order: int) -> tuple[str, ...]:
    """``<axis>.d0 .. <axis>.d<max_order>`` per axis, axis-major."""
    return tuple(f"{axis}{REFERENCE_DERIVATIVE}{k}" for axis in axes for k in range(max_order + 1))


def feedforward_channels(inputs: Sequence[str], nominal: Sequence[str]) -> tuple[str, ...]:
    """``u_o.<input>`` per plant input, then ``nominal.<signal>`` per nominal signal (``y_o``, ``omega_o``, ...)."""
    return tuple([FEEDFORWARD_INPUT + u for u in inputs] + [FEEDFORWARD_NOMINAL + s for s in nominal])


def feedforward_signals(channel_names: Sequence[str]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The inverse of :func:`feedforward_channels`: ``(inputs, nominal signals)`` of a stream's layout."""
    inputs = tuple(c[len(FEEDFORWARD_INPUT):] for c in channel_names if c.startswith(FEEDFORWARD_INPUT))
    nominal = tuple(c[len(FEEDFORWARD_NOMINAL):] for c in channel_names if c.startswith(FEEDFORWARD_NOMINAL))
    return inputs, nominal


def input_channels(inputs: Sequence[str]) -> tuple[str, ...]:
    """The plant inputs a controller drives, as they are named on its ``input`` topic."""
    return tuple(inputs)


def feedback_channels(inputs: Sequence[str]) -> tuple[str, ...]:
    return tuple(FEEDBACK + u for u in inputs)


def measurement_log_channels(outputs: Sequence[str]) -> tuple[str, ...]:
    return tuple(MEASURED + y for y in outputs)


def truth_channels(states: Sequence[str], outputs: Sequence[str], inputs: Sequence[str]) -> tuple[str, ...]:
    """``x.<state>``, ``y.<output>``, ``u.<input>`` (applied), ``u_cmd.<input>`` (commanded)."""
    return tuple(
        [STATE + s for s in states] + [OUTPUT + y for y in outputs]
        + [APPLIED_INPUT + u for u in inputs] + [COMMANDED_INPUT + u for u in inputs]
    )


def topic(namespace: str, port: str, block: str | None = None) -> str:
    """``/<namespace>/<port>``, or ``/<namespace>/<block>/<port>`` for one of several blocks of a kind."""
    parts = [namespace.strip("/"), *([block] if block else []), port]
    return "/" + "/".join(p for p in parts if p)


def clock_topic(namespace: str, short_form: bool) -> str:
    """Where a plant publishes its progress for its trajectory generator: ``/clock`` in the short form,
    else ``/<namespace>/clock`` (the first plant of a graph also publishes ``/clock``, the sim time)."""
    return "/clock" if short_form else topic(namespace, PORT_CLOCK)


def node_namespace(namespace: str, short_form: bool) -> str:
    """The ROS namespace of a plant's nodes: root for the short form, else ``/<namespace>``."""
    return "" if short_form else namespace.strip("/")


def qualified_name(plant: str, name: str, several_plants: bool) -> str:
    """A signal's name in metrics and reports: ``<output>`` in a one-plant cell, else ``<plant>.<output>``."""
    return f"{plant}.{name}" if several_plants else name
