"""The live view through ROS: a Foxglove WebSocket client sees the cell's samples, equal to the bag's.

``stagecell launch SCENARIO --interactive --live 0`` starts the live view beside the recorder; a client
(:class:`stage_cell.engine.live_client.LiveViewClient`, the Foxglove WebSocket protocol over ``websockets``)
subscribes to every channel, a move is sent with ``stagecell move``, the cell is stopped with Ctrl-C, and every
sample the client received must equal the bag's at the same tick, bit for bit (JSON floats round-trip), in tick
order, at the stated decimation, stamped with simulated time; the move appears on ``/moves``.
"""

from __future__ import annotations

import json
import re
import signal
import subprocess
import time
from pathlib import Path

import numpy as np

from stage_cell.bag import read_moves, read_series
from stage_cell.engine.live_client import LiveViewClient
from stage_cell.nodes.live_view import decimation_ticks
from stage_cell.scenario import load_scenario

SCENARIO = "gantry_multirate_vsptc"
_URL = re.compile(r"^live view: (?P<url>ws://\S+) ", re.MULTILINE)
_HINT = re.compile(r"^  stagecell move --domain \d+ (?P<axis>\S+)=<target> --duration <s>", re.MULTILINE)
_RUN_DIR = re.compile(r"run folder (?P<dir>\S+)$", re.MULTILINE)


def _wait_for(path: Path, pattern: re.Pattern, timeout_s: float) -> re.Match:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        found = pattern.search(path.read_text(errors="replace")) if path.exists() else None
        if found:
            return found
        time.sleep(0.05)
    raise AssertionError(f"no line {pattern.pattern!r} within {timeout_s} s in {path}:\n{path.read_text()[-3000:]}")


def _live_cell_with_a_move(repo: Path, ros_env: dict[str, str], tmp_path: Path) -> tuple[LiveViewClient, Path, int]:
    """An interactive cell with the live view, a client subscribed, one move, Ctrl-C: the client, bag, move end."""
    out = tmp_path / "stdout.txt"
    with out.open("w") as stdout:
        launch = subprocess.Popen(
            [str(repo / ".venv/bin/stagecell"), "launch", SCENARIO, "--interactive", "--live", "0",
             "--out", str(tmp_path / "runs")], stdout=stdout, stderr=subprocess.STDOUT, text=True, env=ros_env,
            cwd=repo)
    client = None
    try:
        url = _wait_for(out, _URL, 60.0)["url"]
        axis = _wait_for(out, _HINT, 10.0)["axis"]
        client = LiveViewClient(url).start()
        assert client.wait_subscribed(10.0), "the client did not get the advertised channels"
        move = subprocess.run([str(repo / ".venv/bin/stagecell"), "move", f"{axis}=0.002", "--duration", "0.2",
                               "--json"], capture_output=True, text=True, env=ros_env, timeout=60, cwd=repo)
        assert move.returncode == 0, move.stderr
        answer = json.loads(move.stdout.splitlines()[-1])
        assert answer["accepted"], answer
        end_tick = int(answer["end_tick"])
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:  # until the view has shown the whole move and a little after
            outputs = client.of("/stage/outputs")
            if outputs and outputs[-1].values["tick"] > end_tick + 2000 and client.of("/moves"):
                break
            time.sleep(0.1)
        launch.send_signal(signal.SIGINT)
        assert launch.wait(60) == 0, out.read_text()[-3000:]
    finally:
        if client is not None:
            client.stop()
        if launch.poll() is None:
            launch.kill()
    assert client.error is None, client.error
    return client, Path(_RUN_DIR.search(out.read_text())["dir"]) / "bag", end_tick


def _compare_truth(shown: dict, truth: object, row_of: dict[int, int]) -> int:
    """Every shown output and input equals the bag's truth at its tick (bit for bit); returns how many."""
    compared = 0
    for topic, prefix in (("/stage/outputs", "y."), ("/stage/inputs", "u.")):
        for sample in shown[topic]:
            tick = sample.values["tick"]
            if tick not in row_of:  # after the stop tick: not in the bag
                continue
            for name, value in sample.values.items():
                if name not in ("tick", "time_s"):
                    assert value == truth.data[row_of[tick], truth.channels.index(prefix + name)], (topic, tick, name)
                    compared += 1
    return compared


def test_a_websocket_client_gets_the_bags_samples_live_and_the_move(
    repo: Path, ros_env: dict[str, str], tmp_path: Path,
) -> None:
    cell = load_scenario(SCENARIO)
    tick_s = float(cell.T_u)
    step = decimation_ticks(200.0, tick_s)
    client, bag, end_tick = _live_cell_with_a_move(repo, ros_env, tmp_path)
    series = read_series(bag)
    truth = series["/stage/truth"]
    reference = series["/stage/reference"]
    row_of = {int(t): i for i, t in enumerate(truth.ticks)}
    ref_row = {int(t): i for i, t in enumerate(reference.ticks)}
    tracked = list(cell.blocks[cell.schedule.references()[0]].axes)
    shown = {topic: client.of(topic) for topic in ("/stage/outputs", "/stage/inputs", "/stage/reference",
                                                    "/stage/error")}
    for topic, samples in shown.items():
        ticks = [s.values["tick"] for s in samples]
        assert ticks, f"{topic}: nothing received"
        assert ticks == sorted(set(ticks)), f"{topic}: not in tick order"
        assert all(t % step == 0 for t in ticks), f"{topic}: not every {step} ticks"
        assert all(s.log_time_ns == round(s.values["tick"] * tick_s * 1e9) for s in samples), topic
        assert all(s.values["time_s"] == s.values["tick"] * tick_s for s in samples), topic
    compared = _compare_truth(shown, truth, row_of)
    moved = False
    for kind in ("/stage/reference", "/stage/error"):
        for sample in shown[kind]:
            tick = sample.values["tick"]
            if tick not in ref_row or tick not in row_of:
                continue
            for name in tracked:
                want = reference.data[ref_row[tick], reference.channels.index(f"{name}.d0")]
                if kind == "/stage/error":
                    want = want - truth.data[row_of[tick], truth.channels.index(f"y.{name}")]
                    moved |= bool(abs(want) > 0)
                assert sample.values[name] == want, (kind, tick, name)
                compared += 1
    assert moved, "the error never left zero: the move was not in the view"
    assert compared > 1000, compared
    # the move as it happened: the bag's move log
    (record,) = read_moves(bag)
    (shown_move,) = client.of("/moves")
    assert shown_move.values["start_tick"] == record.start_tick and shown_move.values["end_tick"] == end_tick
    assert shown_move.log_time_ns == round(record.start_tick * tick_s * 1e9)
    np.testing.assert_array_equal(shown_move.values["targets"], [0.002])
