"""Two separate processes exchange stage_interfaces messages through DDS.

The receiving side of each message compares every field with what the sender
must have sent (``stage_cell.demo_exchange``), so a broken interface build or a
lost message fails here.
"""

from __future__ import annotations

import subprocess

from stage_cell.demo_exchange import (
    MEASUREMENT_PERIOD_TICKS,
    expected_input,
    expected_measurement,
    field_mismatches,
)


def test_field_check_detects_every_changed_field() -> None:
    good = expected_measurement(8)
    assert field_mismatches(good, expected_measurement(8)) == []
    for name, value in [
        ("tick", 9),
        ("period_ticks", 1),
        ("num_samples", 2),
        ("base_period_s", 1e-3),
        ("channel_names", ("x",)),
        ("data", (0.0, 0.0)),
        ("frame_id", "other"),
        ("stamp_sec", 7),
        ("stamp_nanosec", 1),
    ]:
        changed = good.__class__(**{**good.__dict__, name: value})
        problems = field_mismatches(changed, good)
        assert len(problems) == 1 and problems[0].startswith(name + ":")


def test_input_block_covers_the_next_ticks() -> None:
    block = expected_input(12)
    assert block.num_samples == MEASUREMENT_PERIOD_TICKS
    assert len(block.data) == block.num_samples * len(block.channel_names)
    assert block.data[0] == 0.5 * 12 and block.data[-2] == 0.5 * (12 + MEASUREMENT_PERIOD_TICKS - 1)


def test_two_processes_exchange_messages_over_dds(python: str, ros_env: dict[str, str]) -> None:
    blocks = 4
    args = ["--blocks", str(blocks), "--timeout", "30"]
    listener = subprocess.Popen(
        [python, "-m", "stage_cell.demo_exchange", "listener", *args],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    talker = subprocess.Popen(
        [python, "-m", "stage_cell.demo_exchange", "talker", *args],
        env=ros_env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    talker_out, talker_err = talker.communicate(timeout=60)
    listener_out, listener_err = listener.communicate(timeout=60)
    assert talker.pid != listener.pid
    assert talker.returncode == 0, talker_err
    assert listener.returncode == 0, listener_err
    for k in range(blocks):
        tick = k * MEASUREMENT_PERIOD_TICKS
        assert f"controller received /demo/measurement: tick={tick} " in listener_out
        assert f"plant received /demo/input: tick={tick} " in talker_out
    assert "controller received /demo_controller/move request: move_id='demo-1'" in listener_out
    assert "accepted=True" in talker_out
