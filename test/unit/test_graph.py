"""The cell as a graph: the kind registry, the graph form's checks, the generalized lockstep (no ROS)."""

from __future__ import annotations

import ast
import copy
import dataclasses
import importlib
from pathlib import Path

import numpy as np
import pytest
import yaml

from stage_cell import bag, channels
from stage_cell.blocks.feedback import StreamError
from stage_cell.blocks.lockstep import Driver, InputAssembler
from stage_cell.config import ConfigError
from stage_cell.engine.offline import run_offline
from stage_cell.kinds import KINDS, kind_of, register
from stage_cell.kinds.base import BlockSpec
from stage_cell.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
SCENARIOS = REPO / "config" / "scenarios"


def _graph(name: str) -> dict:
    return yaml.safe_load((SCENARIOS / f"{name}.yaml").read_text())


def _load_error(tmp_path: Path, data: dict) -> ConfigError:
    path = tmp_path / "graph.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ConfigError) as info:
        load_scenario(str(path))
    assert str(path) in str(info.value)
    return info.value


# --------------------------------------------------------------------------------------------
# the registry


def test_every_kind_is_a_typed_spec_a_builder_and_a_node() -> None:
    assert KINDS, "the registry is empty"
    for name, kind in KINDS.items():
        assert kind.name == name
        assert dataclasses.is_dataclass(kind.spec_type) and issubclass(kind.spec_type, BlockSpec)
        assert kind.role in ("preview", "controller", "stream")
        assert kind.node_module.startswith("stage_cell.nodes.")
        module = importlib.import_module(kind.node_module)
        assert callable(module.body) and callable(module.main), kind.node_module
        assert module.MODULE == kind.node_module  # what load_block matches the block's kind against
        assert kind.period_key.endswith("_s")
        assert kind.recorded_ports and callable(kind.node_parameters)
    with pytest.raises(ValueError, match="registered twice"):
        register(KINDS["feedback"])
    with pytest.raises(KeyError, match="kinds are"):
        kind_of("attitude")


def _console_scripts() -> dict[str, str]:
    """``name -> module:function`` of ``src/stage_cell/setup.py``'s console scripts (read, not run)."""
    tree = ast.parse((REPO / "src" / "stage_cell" / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.keyword) and node.arg == "entry_points":
            entries = ast.literal_eval(node.value)["console_scripts"]
            return dict(tuple(part.strip() for part in entry.split("=")) for entry in entries)
    raise AssertionError("setup.py has no entry_points")


def test_the_node_entry_points_come_from_the_registry() -> None:
    """setup.py lists the node host and one alias per node module, none per kind.

    The node modules are the ones the registry names, the plant simulator, the recorder and the live view:
    a new kind that reuses a node module changes nothing here, and one that brings a new node
    module fails this test until setup.py has its alias.
    """
    scripts = _console_scripts()
    assert scripts["stagecell-host"] == "stage_cell.nodes.host:main"
    node_modules = {kind.node_module for kind in KINDS.values()} | {
        "stage_cell.nodes.plant_simulator", "stage_cell.nodes.bag_recorder", "stage_cell.nodes.live_view"}
    aliases = {target.split(":")[0] for name, target in scripts.items()
               if target.startswith("stage_cell.nodes.") and name != "stagecell-host"}
    assert aliases == node_modules
    for name, target in scripts.items():
        if target.startswith("stage_cell.nodes.") and name != "stagecell-host":
            assert target == f"{target.split(':')[0]}:main" and name == target.split(":")[0].rsplit(".", 1)[1]


def test_the_docs_list_every_registered_kind() -> None:
    """The kinds table of the registry's docstring and of docs/ros_cell.md name every kind there is."""
    import stage_cell.kinds

    table = stage_cell.kinds.__doc__.replace("\n", " ")
    docs = (REPO / "docs" / "ros_cell.md").read_text()
    for name in KINDS:
        first, _, rest = name.partition("_")
        assert (name in table or (f"{first}_" in table and rest in table)), name
        assert f"`{name}`" in docs, name


def test_the_launcher_asks_the_kinds_and_names_none() -> None:
    """The node list comes from the registry: each block's node, parameters and recorded topics are its kind's
    (``BlockKind.node_parameters``, ``recorded_ports``); ``cell_nodes`` has no branch per kind."""
    from stage_cell.engine.ros import CellOptions, cell_nodes, recorded_topics

    scenario = load_scenario("graph_two_rates")
    nodes = {n.label: n for n in cell_nodes(scenario, Path("/nonexistent/bag"), CellOptions(pin_cpus=False))}
    assert nodes["xthy.feedback_theta_y"].module == KINDS["feedback"].node_module
    assert nodes["xthy.feedback_theta_y"].parameters["block"] == "feedback_theta_y"
    assert nodes["xthy.feedback_theta_y"].parameters["feedforward_channels"] == list(
        scenario.feedforward_channels("feedforward"))
    assert nodes["xthy.trajectory_generator"].parameters["programmed"] is True
    assert nodes["xthy.ptc_feedforward"].parameters["feedforward_subscribers"] == 3  # two feedbacks, the recorder
    assert recorded_topics(scenario) == [
        "/xthy/truth", "/xthy/measurement_log", "/xthy/reference", "/xthy/feedforward",
        "/xthy/feedback_x/feedback_log", "/xthy/feedback_theta_y/feedback_log",
    ]


def test_every_block_of_every_scenario_has_a_typed_spec() -> None:
    for path in sorted(SCENARIOS.glob("*.yaml")):
        scenario = load_scenario(path.stem)
        for spec in scenario.blocks.values():
            assert isinstance(spec, KINDS[spec.kind].spec_type), (path.stem, spec.name)
            assert dataclasses.is_dataclass(spec)


# --------------------------------------------------------------------------------------------
# the short form is a graph


def test_the_short_form_builds_the_first_cells_graph_and_names() -> None:
    scenario = load_scenario("gantry_multirate_vsptc")
    assert scenario.short_form and list(scenario.plants) == ["stage"]
    assert list(scenario.blocks) == ["trajectory", "feedforward", "feedback"]
    assert scenario.block_topic("trajectory") == bag.TOPIC_REFERENCE == "/stage/reference"
    assert scenario.block_topic("feedforward") == bag.TOPIC_FEEDFORWARD == "/stage/feedforward"
    assert scenario.block_topic("feedback") == bag.TOPIC_INPUT == "/stage/input"
    assert scenario.block_topic("feedback", channels.PORT_FEEDBACK_LOG) == bag.TOPIC_FEEDBACK_LOG
    assert scenario.plant_topic("stage", channels.PORT_TRUTH) == bag.TOPIC_TRUTH
    assert scenario.plant_topic("stage", channels.PORT_MEASUREMENT) == bag.TOPIC_MEASUREMENT
    assert scenario.plant_topic("stage", channels.PORT_MEASUREMENT_LOG) == bag.TOPIC_MEASUREMENT_LOG
    assert scenario.node_namespace("stage") == ""
    assert [scenario.node_name(b) for b in scenario.blocks] == ["trajectory_generator", "ptc_feedforward", "feedback"]
    assert scenario.clock_topics("stage") == ("/clock",)


def test_a_graph_names_topics_and_nodes_per_instance() -> None:
    two_plants = load_scenario("graph_two_plants")
    assert two_plants.several_plants
    assert two_plants.block_topic("gantry_feedback") == "/gantry/input"
    assert two_plants.plant_topic("step", channels.PORT_MEASUREMENT) == "/step/measurement"
    assert two_plants.clock_topics("step") == ("/step/clock", "/clock")  # the first plant owns the sim time
    assert two_plants.clock_topics("gantry") == ("/gantry/clock",)
    assert [name for _, _, name in two_plants.tracked()] == ["step.P_x", "gantry.X2"]


def test_a_controller_slower_than_its_plant_reads_a_measurement_topic_of_its_period() -> None:
    """The plant steps by the gcd of its controllers' periods; a slower one reads only its own ticks."""
    aflv = load_scenario("aflv_vsptc")  # scan axis at T_u, attitude controller at 16 T_u
    assert aflv.measurement_topic("stage", 1) == "/stage/measurement"
    assert aflv.measurement_topic("stage", 16) == "/stage/measurement_every_16"
    assert aflv.block_topic("scan_feedback") == "/stage/scan_feedback/input"  # two kinds publish inputs
    assert aflv.block_topic("attitude") == "/stage/attitude/input"
    ty4 = load_scenario("graph_step_ty4")  # one controller at 4 T_u: the plant steps by 4
    assert ty4.measurement_topic("step", 4) == ty4.plant_topic("step", channels.PORT_MEASUREMENT)
    two_rates = load_scenario("graph_two_rates")
    # two feedback blocks on one plant: each has topics and a node of its own
    assert two_rates.block_topic("feedback_x") == "/xthy/feedback_x/input"
    log = two_rates.block_topic("feedback_theta_y", channels.PORT_FEEDBACK_LOG)
    assert log == "/xthy/feedback_theta_y/feedback_log"
    assert two_rates.node_name("feedback_x") == "feedback_x"
    assert two_rates.node_name("trajectory") == "trajectory_generator"
    assert [name for _, _, name in two_rates.tracked()] == ["x_m", "theta_y"]


# --------------------------------------------------------------------------------------------
# the graph form's checks


def _set_block(data: dict, block: str, key: str, value: object) -> dict:
    data = copy.deepcopy(data)
    data["blocks"][block][key] = value
    return data


BAD_GRAPHS = {
    "unknown_kind": (lambda d: _set_block(d, "feedback_x", "kind", "attitude"), "blocks.feedback_x.kind",
                     "not one of"),
    "unknown_block_key": (lambda d: _set_block(d, "feedback_x", "gain", 1.0), "blocks.feedback_x.gain",
                          "unknown key"),
    "period_not_a_multiple": (lambda d: _set_block(d, "feedback_theta_y", "T_y_s", 0.0003),
                              "blocks.feedback_theta_y.T_y_s", "not an integer multiple"),
    "unknown_plant": (lambda d: _set_block(d, "feedback_x", "plant", "gantry"), "blocks.feedback_x.plant",
                      "not one of"),
    "unknown_input": (lambda d: _set_block(d, "feedback_x", "drives", ["f_z"]), "blocks.feedback_x.drives",
                      "not an input"),
    "doubly_driven": (lambda d: _set_block(d, "feedback_theta_y", "drives", ["f_x_N"]), "blocks",
                      "driven by both feedback_x and feedback_theta_y"),
    "undriven": (lambda d: {**d, "blocks": {k: v for k, v in d["blocks"].items() if k != "feedback_theta_y"}},
                 "blocks", "driven by no controller"),
    "siso_law_on_two_inputs": (lambda d: _set_block(d, "feedback_x", "drives", ["f_x_N", "tau_y_Nm"]),
                               "blocks.feedback_x.controller", "SISO"),
    "missing_stream": (lambda d: _set_block(d, "feedback_x", "feedforward", "trajectory"),
                       "blocks.feedback_x.feedforward", "not a feedforward block"),
    "frame_mismatch": (lambda d: _set_block(d, "feedforward", "T_r_s", 0.0008), "blocks.feedforward.T_r_s",
                       "differs from the frame"),
    "unknown_top_level_key": (lambda d: {**d, "controllers": {}}, "controllers", "unknown key"),
    "bad_namespace": (lambda d: {**d, "plants": {"xthy": {"plant": "xthy_stage", "namespace": "a b"}}},
                      "plants.xthy.namespace", "not a ROS namespace"),
    "unknown_initial_state": (lambda d: {**d, "plants": {"xthy": {"plant": "xthy_stage", "initial_state":
                                                                  {"z": 1.0}}}},
                              "plants.xthy.initial_state.z", "not a state"),
}


@pytest.mark.parametrize("case", list(BAD_GRAPHS))
def test_bad_graph_gives_config_error_naming_file_and_key(tmp_path: Path, case: str) -> None:
    modify, key, reason = BAD_GRAPHS[case]
    error = _load_error(tmp_path, modify(_graph("graph_two_rates")))
    assert error.key == key, str(error)
    assert reason in error.reason, str(error)


def test_the_unmodified_graph_loads_from_a_path(tmp_path: Path) -> None:
    """Control for the cases above."""
    path = tmp_path / "graph.yaml"
    path.write_text(yaml.safe_dump(_graph("graph_two_rates"), sort_keys=False))
    assert list(load_scenario(str(path)).blocks) == ["trajectory", "feedforward", "feedback_x", "feedback_theta_y"]


# --------------------------------------------------------------------------------------------
# the generalized lockstep


def test_input_assembler_steps_by_the_gcd_and_holds_each_block() -> None:
    assembler = InputAssembler(("a", "b"), [Driver("fast", 1, (0,)), Driver("slow", 4, (1,))])
    assert assembler.step_ticks == 1 and not assembler.passthrough
    assert assembler.due(0) == [0, 1] and assembler.due(1) == [0] and assembler.due(4) == [0, 1]
    assembler.set_block(1, 0, [[10.0], [11.0], [12.0], [13.0]])
    rows = []
    for k in range(4):
        assembler.set_block(0, k, [[float(k)]])
        rows += assembler.rows(k)
    assert rows == [(0.0, 10.0), (1.0, 11.0), (2.0, 12.0), (3.0, 13.0)]
    with pytest.raises(ValueError, match="slow holds no input for ticks 4"):
        assembler.set_block(0, 4, [[4.0]])
        assembler.rows(4)
    assert InputAssembler(("a",), [Driver("one", 6, (0,)), ]).step_ticks == 6
    assert InputAssembler(("a", "b"), [Driver("p", 6, (0,)), Driver("q", 4, (1,))]).step_ticks == 2


def test_feedback_block_rejects_a_gap_and_a_step_without_feedforward() -> None:
    scenario = load_scenario("graph_step_ty4")
    block = scenario.build("feedback")
    width = block.width
    block.add_feedforward(0, np.zeros((8, width)))
    with pytest.raises(StreamError, match="chunk at tick 16, expected tick 8"):
        block.add_feedforward(16, np.zeros((8, width)))
    block.step(0, [0.0] * 3)
    block.step(4, [0.0] * 3)
    with pytest.raises(StreamError, match="feedforward up to tick 11"):
        block.step(8, [0.0] * 3)
    with pytest.raises(StreamError, match="expected tick 8"):
        block.step(12, [0.0] * 3)


def test_a_slow_controller_holds_its_feedback_over_its_block() -> None:
    """graph_two_rates: theta_y's feedback changes only every 4 ticks, x's at every tick."""
    run = run_offline(load_scenario("graph_two_rates"))
    feedback = run.signals["feedback"]
    names = run.names["feedback"]
    theta, x = feedback[:, names.index("tau_y_Nm")], feedback[:, names.index("f_x_N")]
    blocks = theta.reshape(-1, 4)
    assert np.all(blocks == blocks[:, :1])  # held over each T_y = 4 T_u
    assert np.count_nonzero(np.diff(blocks[:, 0])) > 50  # and it does act
    assert np.count_nonzero(np.diff(x)[1::4]) > 50  # x changes between theta's ticks
    topics = run.topics
    assert topics["/xthy/feedback_theta_y/feedback_log"].period_ticks == 4
    assert topics["/xthy/feedback_x/feedback_log"].period_ticks == 1
    assert topics["/xthy/measurement_log"].period_ticks == 1


def test_input_blocks_of_four_ticks_hold_the_feedback() -> None:
    """graph_step_ty4: u - u_o is constant over each 4-tick input block (feedback at T_y = 4 T_u)."""
    run = run_offline(load_scenario("graph_step_ty4"))
    fb = (run.signals["inputs"] - run.signals["ff_inputs"])[:, 0].reshape(-1, 4)
    np.testing.assert_allclose(fb, np.broadcast_to(fb[:, :1], fb.shape), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(fb[:, 0], run.signals["feedback"][:, 0], rtol=1e-12, atol=1e-15)
    assert np.count_nonzero(np.diff(fb[:, 0])) > 100
    assert run.signals["measured"].shape[0] * 4 == run.signals["tick"].size


def test_a_loop_is_the_same_alone_and_in_a_graph_with_another_plant() -> None:
    """The step stage of graph_two_plants is step_stage_multirate_vsptc_fb, tick for tick (the graph only adds)."""
    alone = run_offline(load_scenario("step_stage_multirate_vsptc_fb"))
    cell = run_offline(load_scenario("graph_two_plants"))
    step = cell.plants["step"]
    n = alone.signals["tick"].size
    for key in ("states", "inputs", "measured", "feedback", "ff_inputs"):
        np.testing.assert_array_equal(step.signals[key][:n], alone.signals[key], err_msg=key)
    assert set(cell.metrics()) == {"step.P_x", "gantry.X2"}
