"""Block kind ``synchronizer``: the slave's reference from the master (000 Ch. 3, Fig. 3.1).

YAML (graph form, under ``blocks.<name>``)::

    kind: synchronizer
    plant: slave                 # the plant whose reference it makes
    master: master               # the plant instance it follows
    T_y_s: 0.001                 # its period: T_u (000 Sec. 3.4 assumes T_u = T_y for both stages)
    method: dead_time_observer   # or measured_position, measured_deviation
    observer_pole_hz: 100.0      # 000 Sec. 3.6: multiple roots at 100 Hz
    disturbance_model: step      # 000 eq. (3.2): a step input disturbance (A_cdm = 0), or none
    master_output: X             # default: the master's tracked output
    master_input: tau_Nm         # default: the master's only input
    output: X                    # the slave's synchronized output (default: its tracked output)
    master_input_dead_time_s: 0.001   # T_dim (default: the master plant file's truth dead time)
    master_output_dead_time_s: 0.0    # T_dom
    slave_input_dead_time_s: 0.0      # T_dis (default: the slave plant file's)

How each constitution of 000 Fig. 3.1 wires it (the text describes the figure only in words;
this is the reading of Sec. 3.3 used here):

- Ver. 1, real position FB: ``measured_position``; the slave's feedback has this block as its
  ``reference`` and no feedforward: ``u_s = C_2s (y_m - y_s)``.
- Ver. 2, independent PTC: no synchronizer; both stages have a PTC on the same trajectory.
- Ver. 3, real position FB + PTC: ``measured_deviation``; the slave keeps its PTC on the common
  trajectory (``u_os``) and its feedback closes on the master's real position:
  ``u_s = u_os + C_2s (y_os + (y_m - y_om) - y_s)``. Sec. 3.3.3 says this pair synchronizes
  perfectly when nominal and follows a disturbed master through the slave's feedback. Closing on
  ``y_m`` itself would not: between frame instants the two PTCs' nominal outputs differ (two
  plants, one target; 2.6e-11 m here), and that difference would drive the slave's feedback.
  ``y_os + y_m - y_om`` is ``y_m`` wherever the nominal outputs agree, so the reading keeps the
  text's claim.
- Ver. 4, proposed: ``dead_time_observer``; the slave's PTC feedforward has this block as its
  ``reference``: every ``n_s`` ticks it gets the master's state predicted to the end of its frame
  (eq. (3.14)-(3.19)) as its target, and its feedback closes on its own nominal output.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from stage_cell import channels
from stage_cell.blocks.synchronizer import METHODS, Prediction, SynchronizerBlock
from stage_cell.config import ConfigError, Section
from stage_cell.core import synchronizer as sync
from stage_cell.kinds.base import (
    PLANT_SOURCE,
    BlockKind,
    BlockSpec,
    Graph,
    NodeOptions,
    ParseContext,
    Port,
    Ports,
    role_of,
)

PORT = "sync_reference"


@dataclass(frozen=True)
class SynchronizerSpec(BlockSpec):
    """A synchronizer block on the slave ``plant`` following ``master``; ``period_ticks`` is T_y (= T_u)."""

    master: str
    method: str
    master_output: str
    master_input: str
    output: str
    observer_pole_hz: float
    disturbance_model: str
    master_input_dead_time_s: float
    master_output_dead_time_s: float
    slave_input_dead_time_s: float
    file: str = ""
    key: str = ""

    @property
    def axes(self) -> tuple[str, ...]:
        """The slave output its stream is the reference of."""
        return (self.output,)

    @property
    def max_order(self) -> int:
        """The derivatives a sample carries: position and velocity (Ver. 4), position (Ver. 1, 3)."""
        return 1 if self.method == "dead_time_observer" else 0

    @property
    def channels(self) -> tuple[str, ...]:
        return channels.reference_channels(self.axes, self.max_order)


def _dead_time(section: Section, key: str, default: Fraction | None) -> float:
    """A dead time in s (>= 0); by default the plant file's (the design knows the identified dead time)."""
    return section.number(key, float(default or 0.0), minimum=0.0)


def _parse(section: Section, name: str, plant: str, period_ticks: int, context: ParseContext) -> SynchronizerSpec:
    master_name = section.string("master", choices=tuple(context.plants))
    if master_name == plant:
        raise section.error("master", f"the master must be another plant instance than the slave {plant!r}")
    if period_ticks != 1:
        raise section.error("T_y_s", "000 Sec. 3.4 assumes T_u = T_y for both stages: the synchronizer runs "
                                     f"at T_u = {context.T_u:g} s")
    master = context.plants[master_name].config
    slave = context.plants[plant].config
    method = section.string("method", choices=METHODS)
    observer = method == "dead_time_observer"
    spec = SynchronizerSpec(
        name=name, kind="synchronizer", plant=plant, period_ticks=period_ticks, master=master_name, method=method,
        master_output=section.string("master_output", master.nominal.tracked_outputs[0],
                                     choices=master.nominal.system.output_names),
        master_input=section.string("master_input", master.nominal.system.input_names[0],
                                    choices=master.nominal.system.input_names),
        output=section.string("output", slave.nominal.tracked_outputs[0], choices=slave.nominal.system.output_names),
        observer_pole_hz=section.number("observer_pole_hz", positive=True) if observer else 0.0,
        disturbance_model=section.string("disturbance_model", "step", choices=("step", "none")) if observer
        else "none",
        master_input_dead_time_s=_dead_time(section, "master_input_dead_time_s", master.truth_spec.input_dead_time_s)
        if observer else 0.0,
        master_output_dead_time_s=_dead_time(section, "master_output_dead_time_s", None) if observer else 0.0,
        slave_input_dead_time_s=_dead_time(section, "slave_input_dead_time_s", slave.truth_spec.input_dead_time_s)
        if observer else 0.0,
        file=str(section.file), key=section.path,
    )
    section.done()
    return spec


def master_model(spec: SynchronizerSpec, scenario: Graph) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
    """``(A_cm, b_cm, c_cm, state names)`` of 000 eq. (3.3)-(3.4): the master's nominal model with its disturbance.

    With ``disturbance_model: step`` the disturbance is ``x_dm' = 0``, ``d_m = x_dm`` (eq. (3.2)) and
    enters as ``u_m - d_m`` (eq. (3.1)); ``none`` keeps the plant's states only.
    """
    system = scenario.plants[spec.master].config.nominal.system
    i = system.input_names.index(spec.master_input)
    A, b = np.asarray(system.A, dtype=float), np.asarray(system.B, dtype=float)[:, i]
    c = np.asarray(system.C, dtype=float)[system.output_names.index(spec.master_output)]
    names = tuple(system.state_names)
    if spec.disturbance_model == "step":
        n = A.shape[0]
        A = np.block([[A, -b.reshape(n, 1)], [np.zeros((1, n + 1))]])
        b, c, names = np.append(b, 0.0), np.append(c, 0.0), (*names, "d")
    return A, b, c, names


def frame_ticks(spec: SynchronizerSpec, scenario: Graph) -> int:
    """n_s: the frame of the slave PTC that reads the stream (every consumer must agree)."""
    frames = {b.period_ticks for b in scenario.blocks.values()
              if role_of(b) == "preview" and getattr(b, "reference", "") == spec.name}
    if len(frames) != 1:
        raise ConfigError(spec.file, spec.key, f"the dead-time observer's stream is the target of one slave PTC "
                                               f"frame; the feedforward blocks reading it have frames {sorted(frames)}")
    return frames.pop()


def build(spec: SynchronizerSpec, scenario: Graph) -> SynchronizerBlock:
    """The block of ``spec``, with the columns of the master's feedforward stream it reads (if it reads it)."""
    block = _block(spec, scenario)
    if block.feedforward_ticks or block.reads_nominal_output:
        _, u_column, y_column = master_feedforward(spec, scenario)
        block.master_feedforward_columns = (u_column, y_column)
    return block


def _block(spec: SynchronizerSpec, scenario: Graph) -> SynchronizerBlock:
    """The observer and prediction on the master's nominal model (000 Sec. 3.4)."""
    master = scenario.plants[spec.master]
    system = master.config.nominal.system
    measured = system.output_names.index(spec.master_output)
    if scenario.input_assembler(spec.master).step_ticks != 1:
        raise ConfigError(spec.file, spec.key, f"the master {spec.master} is measured every "
                                               f"{scenario.input_assembler(spec.master).step_ticks} T_u; the "
                                               f"synchronizer needs it every tick (000 Sec. 3.4: T_u = T_y)")
    if spec.method != "dead_time_observer":
        return SynchronizerBlock(spec.method, 1, 0, measured)
    T_y = float(scenario.tick_s) * spec.period_ticks
    A_c, b_c, c_c, names = master_model(spec, scenario)
    velocity = master.config.velocity_outputs.get(spec.master_output)
    if velocity is None:
        raise ConfigError(spec.file, spec.key, f"the master's plant file names no velocity output of "
                                               f"{spec.master_output}: the slave PTC's target is position and velocity")
    pad = len(names) - system.n_states
    rows = [np.append(system.C[system.output_index(name)], np.zeros(pad)) for name in (spec.master_output, velocity)]
    n_s = frame_ticks(spec, scenario)
    T_dm = spec.master_input_dead_time_s + spec.master_output_dead_time_s  # eq. (3.6)
    try:
        observer = sync.dead_time_observer(A_c, b_c, c_c, T_y, T_dm, spec.observer_pole_hz)
        N, sigma = sync.prediction_horizon(n_s, T_y, spec.slave_input_dead_time_s, spec.master_input_dead_time_s)
        A_dm, B_dm = sync.prediction_matrices(A_c, b_c, T_y, N, sigma)
    except ValueError as exc:
        raise ConfigError(spec.file, spec.key, str(exc)) from None
    prediction = Prediction(A_dm, B_dm, max(N - 1, 0) + (1 if sigma > 0 else 0))
    x0 = np.append(np.asarray(master.rest_state or np.zeros(system.n_states), dtype=float), np.zeros(pad))
    u0 = master.rest_input[system.input_names.index(spec.master_input)] if master.rest_input else 0.0
    driver = master_driver(spec, scenario)
    return SynchronizerBlock(spec.method, n_s, n_s, measured, rows, observer, prediction, x0, float(u0),
                             driver.feedforward_lead_ticks)


def master_driver(spec: SynchronizerSpec, scenario: Graph) -> BlockSpec:
    """The master's feedback block that drives ``master_input`` (its input is ``u_m``)."""
    for driver in scenario.drivers_of(spec.master):
        if spec.master_input in driver.drives:
            return driver
    raise ConfigError(spec.file, spec.key, f"no feedback block drives {spec.master_input} of {spec.master}")


def master_feedforward(spec: SynchronizerSpec, scenario: Graph) -> tuple[str, int, int]:
    """``(block, u_o column, y_o column)``: the master's feedforward stream the block reads ``u_om``, ``y_om`` from."""
    driver = master_driver(spec, scenario)
    if not driver.feedforward:
        raise ConfigError(spec.file, spec.key, f"{spec.method} reads the master's feedforward, but {driver.name} "
                                               f"has none")
    layout = scenario.feedforward_channels(driver.feedforward)
    u_name = channels.FEEDFORWARD_INPUT + spec.master_input
    y_name = channels.FEEDFORWARD_NOMINAL + spec.master_output
    if y_name not in layout:
        raise ConfigError(spec.file, spec.key, f"the master's feedforward {driver.feedforward} has no {y_name}")
    return driver.feedforward, layout.index(u_name), layout.index(y_name)


def node_parameters(spec: SynchronizerSpec, scenario: Graph, options: NodeOptions) -> dict:
    return {"timeout_s": options.timeout_s,
            "reference_subscribers": scenario.schedule.subscribers(scenario.block_topic(spec.name))}


def ports(spec: SynchronizerSpec, graph: Graph) -> Ports:
    """In: the master's measurement, the input its feedback sets and (when it has one) its feedforward, all
    of the same tick (feedthrough: the stream's sample of tick ``k`` is made in the master's step ``k``).
    Out: the stream of the slave's reference, every ``period_ticks`` (000 Ch. 3, Fig. 3.1)."""
    driver = master_driver(spec, graph)
    step = graph.input_assembler(spec.master).step_ticks
    inputs = [Port(channels.PORT_MEASUREMENT, step, source=PLANT_SOURCE + spec.master,
                   source_port=channels.PORT_MEASUREMENT, feedthrough=True),
              Port("master_input", driver.period_ticks, source=driver.name, source_port=channels.PORT_INPUT,
                   feedthrough=True)]
    if driver.feedforward:  # its node subscribes whatever the method reads (docs/ros_cell.md)
        inputs.append(Port("master_feedforward", 1, source=driver.feedforward, source_port=channels.PORT_FEEDFORWARD))
    return Ports(tuple(inputs), (Port(PORT, spec.period_ticks, spec.channels),))


KIND = BlockKind(
    name="synchronizer", spec_type=SynchronizerSpec, role="stream", period_key="T_y_s", parse=_parse, build=build,
    node_module="stage_cell.nodes.synchronizer", node_name="synchronizer", port=PORT,
    ports=ports, recorded_ports=(PORT,), node_parameters=node_parameters,
)

