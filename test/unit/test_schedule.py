"""The schedule: declared ports joined into edges, topics, subscriber counts and the order of a tick (no ROS)."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

from stage_cell import channels
from stage_cell.engine.ros import CellOptions, cell_nodes
from stage_cell.kinds import KINDS
from stage_cell.scenario import load_scenario, scenario_names
from stage_cell.schedule import plant_source

PACKAGE = Path(__file__).resolve().parents[2] / "src" / "stage_cell" / "stage_cell"


@pytest.mark.parametrize("name", scenario_names())
def test_every_input_reads_a_declared_output_on_its_topic(name: str) -> None:
    scenario = load_scenario(name, validate=False)
    schedule = scenario.schedule
    for edge in schedule.edges:
        declared = {port.name for port in schedule.ports[edge.writer].outputs}
        assert edge.port in declared, edge
        if edge.writer.startswith("plant:") and edge.port == channels.PORT_MEASUREMENT:
            assert edge.topic == scenario.measurement_topic(edge.writer[len("plant:"):], edge.period_ticks)
        else:
            assert edge.topic == schedule.topic(edge.writer, edge.port), edge
    # every controller's input block reaches its plant; every plant is in exactly one step of the tick
    assert sorted(schedule.plant_order()) == sorted(scenario.plants)
    for step in schedule.ticks:
        assert list(step.controllers) == [spec.name for spec in scenario.drivers_of(step.plant)]
        readers = {e.writer for e in schedule.inputs_of(plant_source(step.plant))}
        assert readers == set(step.controllers)


@pytest.mark.parametrize("name", scenario_names())
def test_the_nodes_wait_for_the_subscribers_the_schedule_counts(name: str, tmp_path: Path) -> None:
    """What each node waits for before the lockstep starts is the count of its topic's edges (+ the recorder)."""
    scenario = load_scenario(name, validate=False)
    schedule = scenario.schedule
    nodes = {(n.namespace, n.name): n for n in cell_nodes(scenario, tmp_path / "bag", CellOptions(layout="per-node"))}
    recorder = next(n for n in nodes.values() if n.stop_last)
    assert list(schedule.recorded) == recorder.parameters["topics"]
    for (_, _), node in nodes.items():
        params = node.parameters
        if "plant" in params and "block" not in params:
            truth = scenario.plant_topic(params["plant"], channels.PORT_TRUTH)
            # the recorder and every reference generator of the plant (its move action's feedback)
            assert params["truth_subscribers"] == 1 + len(schedule.references(params["plant"]))
            assert params["truth_subscribers"] == schedule.subscribers(truth)
        for key in ("reference_subscribers", "feedforward_subscribers"):
            if key in params:
                topic = scenario.block_topic(params["block"])
                assert params[key] == schedule.subscribers(topic) == len(schedule.readers(topic)) + 1


def test_a_master_runs_before_its_slave_and_its_synchronizer_within_its_step() -> None:
    """000 Ch. 3: the stream of tick k is made from the master's measurement and input of tick k."""
    scenario = load_scenario("master_slave_ver4_disturbed", validate=False)
    schedule = scenario.schedule
    (master_step, slave_step) = schedule.ticks
    sync = scenario.sync_pair
    assert (master_step.plant, slave_step.plant) == (sync.master, sync.slave)
    assert master_step.streams and not slave_step.streams
    (stream,) = master_step.streams
    edges = {e.input: e for e in schedule.inputs_of(stream)}
    assert edges[channels.PORT_MEASUREMENT].writer == plant_source(sync.master)
    assert edges[channels.PORT_MEASUREMENT].feedthrough and edges["master_input"].feedthrough
    assert edges["master_input"].writer in master_step.controllers
    # Ver. 4: the slave PTC reads the stream frame by frame in the tick (a feedthrough chain)
    (chain,) = [c for c in schedule.chains if c.reference == stream]
    assert chain.streamed and set(chain.consumers) <= set(slave_step.controllers)


def test_the_composed_process_steps_its_nodes_in_schedule_order(tmp_path: Path) -> None:
    scenario = load_scenario("master_slave_ver4_disturbed", validate=False)
    nodes = [n for n in cell_nodes(scenario, tmp_path / "bag", CellOptions(layout="single")) if not n.stop_last]
    order = [n.parameters.get("block") or f"plant:{n.parameters['plant']}" for n in nodes]
    schedule = scenario.schedule
    expected = [name for step in schedule.ticks for name in (plant_source(step.plant), *step.controllers)]
    expected += [name for step in schedule.ticks for name in step.streams]
    assert order[:len(expected)] == expected
    assert {schedule.role(name) for name in order[len(expected):]} == {"preview"}


def _lockstep_nodes(scenario: object, layout: str, tmp_path: Path, **options: object) -> dict[str, str]:
    """The schedule's name of every node but the recorder -> its lockstep group ("" : its own body)."""
    nodes = cell_nodes(scenario, tmp_path / "bag", CellOptions(layout=layout, **options))
    return {n.parameters.get("block") or f"plant:{n.parameters['plant']}": n.lockstep for n in nodes if not n.stop_last}


@pytest.mark.parametrize("name", scenario_names())
def test_a_lockstep_whole_in_one_process_is_stepped_together(name: str, tmp_path: Path) -> None:
    """``single``: every plant, controller and stream is in a group, no preview chain is; the nodes of a group
    are joined by the tick's edges (one group per set of plants coupled by streams); ``per-plant`` groups a plant
    only when its whole lockstep shares its process; ``per-node`` and ``--separate-bodies`` group nothing."""
    scenario = load_scenario(name, validate=False)
    schedule = scenario.schedule
    single = _lockstep_nodes(scenario, "single", tmp_path)
    for node, group in single.items():
        assert bool(group) == (schedule.lockstep_role(node) != "preview"), (node, group)
    coupled = {step.plant: {step.plant} for step in schedule.ticks}
    for step in schedule.ticks:  # a stream of one plant read by another plant's nodes couples them
        for stream in step.streams:
            for edge in schedule.edges:
                if edge.writer == stream:
                    reader = edge.reader.removeprefix("plant:")
                    other = reader if reader in scenario.plants else scenario.blocks[reader].plant
                    joined = coupled[step.plant] | coupled[other]
                    for plant in joined:
                        coupled[plant] = joined
    steps = {step.plant: step for step in schedule.ticks}
    for step in schedule.ticks:
        mates = {n for plant in coupled[step.plant]
                 for n in (plant_source(plant), *steps[plant].controllers, *steps[plant].streams)}
        assert {n for n, g in single.items() if g == single[plant_source(step.plant)]} >= mates
    assert len(set(single.values()) - {""}) == len({frozenset(c) for c in coupled.values()})
    per_plant = _lockstep_nodes(scenario, "per-plant", tmp_path)
    for step in schedule.ticks:
        whole = coupled[step.plant] == {step.plant}
        assert bool(per_plant[plant_source(step.plant)]) == whole, (step.plant, per_plant)
    assert set(_lockstep_nodes(scenario, "per-node", tmp_path).values()) == {""}
    assert set(_lockstep_nodes(scenario, "single", tmp_path, step_together=False).values()) == {""}


def test_an_input_that_reads_an_undeclared_output_is_named(tmp_path: Path) -> None:
    import yaml

    from stage_cell.config import ConfigError

    data = yaml.safe_load((PACKAGE.parents[2] / "config" / "scenarios" / "graph_two_rates.yaml").read_text())
    feedback = next(name for name, block in data["blocks"].items() if block["kind"] == "feedback")
    trajectory = next(name for name, block in data["blocks"].items() if block["kind"] == "trajectory")
    data["blocks"][feedback]["feedforward"] = trajectory
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(ConfigError, match=f"blocks.{feedback}.feedforward") as info:
        load_scenario(str(path))
    assert "publishes no feedforward" in str(info.value) or "is not a feedforward block" in str(info.value)


# ---- no engine, launcher or node names a kind ------------------------------------------------


def _runtime_imports(tree: ast.AST) -> list[str]:
    guarded = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            guarded |= {id(sub) for sub in ast.walk(node)}
    return [node.module for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom) and node.module and id(node) not in guarded]


@pytest.mark.parametrize("path", sorted(
    [*(PACKAGE / "engine").glob("*.py"), *(PACKAGE / "nodes").glob("*.py"), *(PACKAGE / "launch").glob("*.py"),
     PACKAGE / "launcher.py"]), ids=lambda p: p.relative_to(PACKAGE).as_posix())
def test_no_engine_launcher_or_node_names_a_kind(path: Path) -> None:
    """They ask the schedule (roles, edges, topics) and the registry; a kind's name or module never appears."""
    tree = ast.parse(path.read_text())
    kind_modules = {kind.spec_type.__module__ for kind in KINDS.values()}  # stage_cell.kinds.<module>
    assert not kind_modules & set(_runtime_imports(tree)), "imports a kind's module"
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            assert node.func.attr != "of_kind", f"line {node.lineno}: of_kind()"
        if isinstance(node, ast.Compare) and any(isinstance(side, ast.Attribute) and side.attr == "kind"
                                                 for side in (node.left, *node.comparators)):
            names = {c.value for c in ast.walk(node) if isinstance(c, ast.Constant)}
            assert not names & set(KINDS), f"line {node.lineno}: compares a kind"


def test_stagecell_schedule_and_kinds_print_the_schedule_and_the_registry(capsys: pytest.CaptureFixture) -> None:
    import json

    from stage_cell.cli import main

    assert main(["schedule", "master_slave_ver4_disturbed"]) == 0
    out = capsys.readouterr().out
    assert "edge /master/input: master_pid.input -> sync.master_input every 1 T_u (feedthrough); subscribers 2" in out
    assert "step 1 of a tick: measure master; controllers master_pid; advance master; streams sync" in out
    assert main(["schedule", "master_slave_ver4_disturbed", "--json"]) == 0
    document = json.loads(capsys.readouterr().out)
    assert [step["plant"] for step in document["ticks"]] == ["master", "slave"]
    assert main(["schedule", "no_such_scenario"]) == 2
    assert "no_such_scenario" in capsys.readouterr().err
    assert main(["kinds", "--json"]) == 0
    assert [row["kind"] for row in json.loads(capsys.readouterr().out)] == list(KINDS)
