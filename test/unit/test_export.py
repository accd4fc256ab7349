"""``stagecell export`` and ``stage_cell.bag.open``; bags as rosbag2 on Jazzy writes them (issue 24, items 1, 2, 4).

The bags are real rosbag2 MCAP bags written by ``stage_cell.bag.BagWriter`` from SampleBlock messages
serialized by rclpy (``bagtools``): an offline gantry run, and a bag made here with non-finite values,
-0.0, two periods, a layout whose names cannot nest and a move log. Every export is read back with an
independent reader (``mcap``, pyarrow, the csv module): each sample once, at tick x T_u, with the
bag's value bit for bit (bagtools ``check_*_export``). test/ros/test_export_ros.py does the same
with a bag recorded through ROS.
"""

from __future__ import annotations

import json
import subprocess
import sys
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest
import yaml
from bagtools import (
    check_csv_export,
    check_mcap_export,
    check_parquet_export,
    mcap_samples,
    read_csv,
    same_bits,
    sample_block,
    within_run,
    write_offline_bag,
)

from stage_cell import bag as bagmodule
from stage_cell.bag import (
    MOVE_RECORD,
    PROGRESS,
    SAMPLE_BLOCK,
    TOPIC_REFERENCE,
    TOPIC_TRUTH,
    BagWriter,
    Series,
    channel_unit,
    offered_qos,
    read_series,
)
from stage_cell.cli.analysis import main
from stage_cell.export import ExportError, export_bag, field_paths
from stage_cell.scenario import load_scenario

REPO = Path(__file__).resolve().parents[2]
T_U = 1 / 3000
ERROR_TOPIC = "/stage/error"  # the derived tracking errors of the short form's plant
ODD_VALUES = [float("nan"), -float("nan"), float("inf"), -float("inf"), -0.0, 5e-324, 1.7976931348623157e308,
              0.1, 1 / 3, -2.5e-17]


@pytest.fixture(scope="module")
def gantry(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """An offline run of gantry_multirate_vsptc as the cell records it."""
    return write_offline_bag(tmp_path_factory.mktemp("gantry") / "bag", load_scenario("gantry_multirate_vsptc"))


@pytest.fixture(scope="module")
def odd(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Non-finite values, -0.0, subnormals; periods 1 and 4; a layout ``X``/``X.d0``; one move record."""
    from rclpy.serialization import serialize_message
    from stage_interfaces.msg import MoveRecord

    rng = np.random.default_rng(24)
    path = tmp_path_factory.mktemp("odd") / "bag"
    writer = BagWriter(path, {"/odd/truth": SAMPLE_BLOCK, "/odd/slow": SAMPLE_BLOCK, "/odd/flat": SAMPLE_BLOCK,
                              "/odd/move_log": MOVE_RECORD})
    layouts = {"/odd/truth": (1, ["y.X", "u.f_N", "x.V"]), "/odd/slow": (4, ["X.d0", "X.d1"]),
               "/odd/flat": (1, ["X", "X.d0"])}
    for topic, (period, names) in layouts.items():
        for block in range(3):
            rows = rng.standard_normal((7, len(names))) * 10.0 ** rng.integers(-9, 3, (7, len(names)))
            flat = rows.reshape(-1)
            flat[block:block + len(ODD_VALUES)] = ODD_VALUES[:flat.size - block]
            tick = block * 7 * period
            ns = round(tick * T_U * 1e9)
            writer.write(topic, ns, sample_block(tick, period, T_U, names, rows, ns))
    record = MoveRecord()
    record.header.stamp.sec, record.header.stamp.nanosec = 0, 2_000_000
    record.move_id, record.source, record.axes, record.targets = "move-1", "topic", ["X"], [0.25]
    record.duration_s, record.polynomial_order, record.start_tick, record.end_tick = 0.004, 5, 6, 18
    writer.write("/odd/move_log", 2_000_000, serialize_message(record))
    writer.close()
    return path


# --------------------------------------------------------------------------------------------
# the exports, read back


def test_mcap_export_has_every_sample_at_its_time_bit_for_bit(gantry: Path, tmp_path: Path) -> None:
    series = within_run(read_series(gantry), gantry)
    done = export_bag(gantry, tmp_path / "run.mcap")
    assert done.files == [tmp_path / "run.mcap"]
    # the reference and feedforward streams run a chunk ahead of the plant: only the run's ticks are exported
    assert done.notes == ["samples after the run's last tick left out: /stage/reference, /stage/feedforward"]
    samples = check_mcap_export(tmp_path / "run.mcap", series)
    duration = bagmodule.read_run_metadata(gantry)["duration_ticks"]
    assert len(samples[TOPIC_TRUTH]) == duration == 5400  # one message per tick of the run
    first = samples[TOPIC_TRUTH][1][2]
    assert set(first) == {"tick", "time_s", "x", "y", "u", "u_cmd"} and set(first["y"]) == {"X1", "X2", "V1", "V2"}
    assert first["y"]["X2"] == series[TOPIC_TRUTH].channel("y.X2")[1]  # /stage/truth.y.X2 in Foxglove
    assert set(samples) == {*series, ERROR_TOPIC}
    assert done.samples == {**{t: s.ticks.size for t, s in series.items()}, ERROR_TOPIC: duration}


def test_mcap_schemas_are_json_schema_naming_every_field(gantry: Path, tmp_path: Path) -> None:
    from mcap.reader import make_reader

    export_bag(gantry, tmp_path / "run.mcap", topics=[TOPIC_TRUTH])
    with (tmp_path / "run.mcap").open("rb") as stream:
        summary = make_reader(stream).get_summary()
    (channel,) = summary.channels.values()
    schema = summary.schemas[channel.schema_id]
    assert channel.topic == TOPIC_TRUTH and channel.message_encoding == "json" and schema.encoding == "jsonschema"
    properties = json.loads(schema.data)["properties"]
    assert properties["tick"]["type"] == "integer" and properties["time_s"]["type"] == "number"
    assert properties["u"]["properties"]["f_N"] == {"type": "number", "description": "channel u.f_N [N]"}
    assert properties["y"]["properties"]["X2"]["type"] == "number"


def test_parquet_export_is_one_table_per_period_bit_for_bit(gantry: Path, tmp_path: Path) -> None:
    import pyarrow.parquet as pq

    series = within_run(read_series(gantry), gantry)
    done = export_bag(gantry, tmp_path / "tables", to="parquet")
    assert done.files == [tmp_path / "tables" / "period_1_ticks.parquet"]
    check_parquet_export(done.files, series)
    table = pq.read_table(done.files[0])
    duration = bagmodule.read_run_metadata(gantry)["duration_ticks"]
    # one row per tick of the run (the reference's chunk past the end is left out), every column full
    assert table.num_rows == series[TOPIC_REFERENCE].ticks.size == duration
    assert read_series(gantry)[TOPIC_REFERENCE].ticks.size > duration
    assert all(table.column(name).null_count == 0 for name in table.column_names)
    assert table.schema.field(f"{TOPIC_TRUTH}.u.f_N").metadata[b"unit"] == b"N"
    assert table.schema.field("time_s").metadata[b"unit"] == b"s"
    assert json.loads(table.schema.metadata[b"stage_cell.run"])["scenario"] == "gantry_multirate_vsptc"


def test_csv_export_reads_back_exactly(gantry: Path, tmp_path: Path) -> None:
    series = within_run(read_series(gantry), gantry)
    done = export_bag(gantry, tmp_path / "tables", to="csv")
    assert done.files == [tmp_path / "tables" / "period_1_ticks.csv"]
    check_csv_export(done.files, series)
    comments, header, _ = read_csv(done.files[0])
    units = comments[1].split(": ", 1)[1].split(",")
    assert len(units) == len(header) and units[header.index(f"{TOPIC_TRUTH}.u.f_N")] == "N"
    assert units[header.index("time_s")] == "s"


def test_errors_are_the_analysis_errors(gantry: Path, tmp_path: Path) -> None:
    """/stage/error: reference minus true output of each tracked output, named as the analysis names it."""
    from stage_cell.analysis import load_run

    run = load_run(gantry)
    series = within_run(read_series(gantry), gantry)
    export_bag(gantry, tmp_path / "errors.mcap", topics=[ERROR_TOPIC])
    samples = mcap_samples(tmp_path / "errors.mcap")
    assert list(samples) == [ERROR_TOPIC] and run.axes == ("X2",)
    end = run.duration_ticks
    expected = series[TOPIC_REFERENCE].channel("X2.d0")[:end] - series[TOPIC_TRUTH].channel("y.X2")[:end]
    assert [obj["tick"] for _, _, obj in samples[ERROR_TOPIC]] == list(range(end))
    assert same_bits(np.array([obj["X2"] for _, _, obj in samples[ERROR_TOPIC]]), expected)
    assert np.abs(expected).max() > 0


def test_nonfinite_values_and_periods(odd: Path, tmp_path: Path) -> None:
    """NaN and infinities: named under 'nonfinite' in JSON, NaN/inf in Parquet (bits kept) and CSV; -0.0 kept."""
    series = within_run(read_series(odd), odd)
    truth = series["/odd/truth"].data
    assert np.isnan(truth).any() and np.isinf(truth).any() and (np.signbit(truth) & (truth == 0)).any()
    samples = check_mcap_export(export_bag(odd, tmp_path / "odd.mcap").files[0], series)
    first = samples["/odd/truth"][0][2]
    assert first["nonfinite"] == {"y.X": "NaN", "u.f_N": "NaN", "x.V": "Infinity"}
    assert "X" not in first["y"] and first["y"] == {}
    assert samples["/odd/flat"][0][2]["nonfinite"] == {"X": "NaN", "X.d0": "NaN"}  # names kept whole
    assert samples["/odd/flat"][4][2]["X.d0"] == series["/odd/flat"].data[4, 1] == -2.5e-17
    assert [obj["tick"] for _, _, obj in samples["/odd/slow"]] == list(range(0, 84, 4))
    parquet = export_bag(odd, tmp_path / "parquet", to="parquet")
    assert [f.name for f in parquet.files] == ["period_1_ticks.parquet", "period_4_ticks.parquet"]
    check_parquet_export(parquet.files, series)  # NaN sign and payload too
    csv_files = export_bag(odd, tmp_path / "csv", to="csv").files
    check_csv_export(csv_files, series)
    assert "inf" in csv_files[0].read_text() and "-inf" in csv_files[0].read_text()


def test_move_log_is_exported_as_json(odd: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", str(odd), str(tmp_path / "a"), "--to", "csv", "--topics", "/odd/move_log"]) == 2
    assert "MoveRecord topic: --to csv exports SampleBlock topics" in capsys.readouterr().err
    done = export_bag(odd, tmp_path / "odd.mcap")
    assert done.records == {"/odd/move_log": 1}
    (log_time, publish_time, move), = mcap_samples(done.files[0])["/odd/move_log"]
    assert log_time == publish_time == 2_000_000
    assert move["move_id"] == "move-1" and move["axes"] == ["X"] and move["targets"] == [0.25]
    assert move["start_tick"] == 6 and move["header"]["stamp"] == {"sec": 0, "nanosec": 2_000_000}
    assert "no /<plant>/error" in done.notes[0]  # no run metadata: no errors, said so


def test_field_paths_and_units() -> None:
    def series(names: list[str]) -> Series:
        return Series("/t", tuple(names), np.zeros(0, np.int64), np.zeros((0, len(names))), T_U, 1)

    assert field_paths(series(["y.X2", "u.f_N", "X2.d0"])) == [("y", "X2"), ("u", "f_N"), ("X2", "d0")]
    assert field_paths(series(["X", "X.d0"])) == [("X",), ("X.d0",)]
    with pytest.raises(ExportError, match="'time_s'"):
        field_paths(series(["time_s"]))
    assert [channel_unit(c) for c in ("u.f_N", "u_o.tau_Nm", "u_fb.i_A", "y.X2", "x.omega_theta", "V_dc_V",
                                      "X_m.d0", "X_m.d1", "X_m.d2", "X2.d1")] == [
        "N", "N m", "A", "", "", "V", "m", "m/s", "m/s^2", ""]


# --------------------------------------------------------------------------------------------
# the notebook API


def test_open_gives_tables_and_frames(gantry: Path) -> None:
    view = bagmodule.open(gantry)
    series = within_run(read_series(gantry), gantry)
    assert view.topics == tuple(series) and view.metadata["scenario"] == "gantry_multirate_vsptc"
    table = view.table(TOPIC_TRUTH)
    truth = series[TOPIC_TRUTH]
    assert table.column_names == ["tick", "time_s", *truth.channels]
    assert np.array_equal(table.column("tick").to_numpy(), truth.ticks)
    assert same_bits(table.column("time_s").to_numpy(), truth.ticks * truth.base_period_s)
    assert same_bits(np.column_stack([table.column(c).to_numpy() for c in truth.channels]), truth.data)
    frame = view.frame(TOPIC_TRUTH)
    assert same_bits(frame["y.X2"].to_numpy(), truth.channel("y.X2"))
    assert frame.attrs["units"]["u.f_N"] == "N" and frame.attrs["topic"] == TOPIC_TRUTH
    with pytest.raises(KeyError, match="no SampleBlock topic '/nope'"):
        view.table("/nope")


def test_frame_without_pandas_says_how_to_get_it(gantry: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas raises ImportError
    with pytest.raises(ImportError, match="pip install pandas"):
        bagmodule.open(gantry).frame(TOPIC_TRUTH)


def test_open_refuses_what_is_not_a_bag(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not a rosbag2 bag"):
        bagmodule.open(tmp_path)


# --------------------------------------------------------------------------------------------
# the command line


def test_cli_exports_and_reports(gantry: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", str(gantry), str(tmp_path / "t"), "--to", "parquet", "--topics", TOPIC_TRUTH,
                 "--json"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["samples"] == {TOPIC_TRUTH: 5400} and summary["files"] == [str(tmp_path / "t" /
                                                                                   "period_1_ticks.parquet")]
    assert main(["export", str(gantry), str(tmp_path / "t"), "--to", "parquet", "--topics", TOPIC_TRUTH]) == 1
    assert "exists already" in capsys.readouterr().err


def test_cli_errors_name_what_is_wrong(gantry: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["export", str(gantry), str(tmp_path / "a.mcap"), "--topics", "/no/such"]) == 2
    err = capsys.readouterr().err
    assert "has no topic '/no/such'" in err and TOPIC_TRUTH in err
    assert main(["export", str(tmp_path), str(tmp_path / "a.mcap")]) == 2
    assert f"{tmp_path}: not a rosbag2 bag" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "missing"), str(tmp_path / "a.mcap")]) == 2
    assert "no such file or directory" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["export", str(gantry), str(tmp_path / "a"), "--to", "xlsx"])
    assert exit_.value.code == 2 and "invalid choice: 'xlsx'" in capsys.readouterr().err
    assert not (tmp_path / "a.mcap").exists() and not (tmp_path / "a").exists()
    with pytest.raises(ExportError, match="unknown export format 'xlsx'"):
        export_bag(gantry, tmp_path / "a", to="xlsx")


# --------------------------------------------------------------------------------------------
# bags as rosbag2 writes them; old bags still read


def test_bag_metadata_is_rosbag2_jazzy_with_the_offered_qos(gantry: Path) -> None:
    from mcap.reader import make_reader
    from rosbags.highlevel import AnyReader

    info = yaml.safe_load((gantry / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["ros_distro"] == "jazzy" and info["version"] == 9
    infinite = {"sec": 9223372036, "nsec": 854775807}
    for entry in info["topics_with_message_count"]:
        (profile,) = entry["topic_metadata"]["offered_qos_profiles"]
        assert profile == {"history": "keep_all", "depth": 1000, "reliability": "reliable", "durability": "volatile",
                           "deadline": infinite, "lifespan": infinite, "liveliness": "automatic",
                           "liveliness_lease_duration": infinite, "avoid_ros_namespace_conventions": False}
    with (next(gantry.glob("*.mcap"))).open("rb") as stream:
        (record,) = [m for m in make_reader(stream).iter_metadata() if m.name == "rosbag2"]
    assert yaml.safe_load(record.metadata["serialized_metadata"])["ros_distro"] == "jazzy"
    with AnyReader([gantry]) as reader:  # the definitions stay in the bag
        for connection in reader.connections:
            assert "float64[] data" in connection.msgdef.data
            assert connection.ext.offered_qos_profiles == offered_qos(SAMPLE_BLOCK)


def test_offered_qos_is_what_the_cell_publishes() -> None:
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

    from stage_cell.nodes.common import progress_qos, reliable_qos

    for msgtype, published in ((SAMPLE_BLOCK, reliable_qos()), (MOVE_RECORD, reliable_qos()),
                               (PROGRESS, progress_qos(100))):
        (qos,) = offered_qos(msgtype)
        assert qos.history.name == HistoryPolicy(published.history).name
        assert qos.depth == published.depth
        assert qos.reliability.name == ReliabilityPolicy(published.reliability).name
        durability = DurabilityPolicy(published.durability).name
        assert qos.durability.name == (durability if durability != "SYSTEM_DEFAULT" else "VOLATILE")
        assert published.deadline.nanoseconds == published.lifespan.nanoseconds == 0  # default: infinite
    assert offered_qos("stage_interfaces/msg/MoveGoal") == []


def test_old_bags_read_as_before(tmp_path: Path) -> None:
    """A bag written the way the cell wrote it before (ros_distro rosbags, no QoS profiles) reads the same:
    read_series, `stagecell analyze`, export."""
    scenario = load_scenario("gantry_multirate_vsptc")
    old = write_offline_bag(tmp_path / "old", scenario, legacy=True)
    new = write_offline_bag(tmp_path / "new", scenario)
    old_info = yaml.safe_load((old / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert old_info["ros_distro"] == "rosbags"
    assert all(e["topic_metadata"]["offered_qos_profiles"] == [] for e in old_info["topics_with_message_count"])
    old_series, new_series = within_run(read_series(old), old), within_run(read_series(new), new)
    assert list(old_series) == list(new_series)
    for topic, series in old_series.items():
        assert np.array_equal(series.ticks, new_series[topic].ticks) and same_bits(series.data,
                                                                                     new_series[topic].data)
    analyzed = [subprocess.run([sys.executable, "-m", "stage_cell.cli", "analyze", str(b), "--json"], cwd=REPO,
                               capture_output=True, text=True, timeout=120) for b in (old, new)]
    assert [a.returncode for a in analyzed] == [0, 0], [a.stderr for a in analyzed]
    assert json.loads(analyzed[0].stdout)["metrics"] == json.loads(analyzed[1].stdout)["metrics"]
    check_mcap_export(export_bag(old, tmp_path / "old.mcap").files[0], old_series)


def test_sample_times_are_tick_times_u() -> None:
    ticks = np.arange(0, 10**6, 997, dtype=np.int64)
    s = Series("/t", (), ticks, np.zeros((ticks.size, 0)), T_U, 1)
    time_s, time_ns = bagmodule.sample_times(s)
    assert time_s.tolist() == [t * T_U for t in ticks.tolist()]
    assert time_ns.tolist() == [round(t * T_U * 1e9) for t in ticks.tolist()]
    assert time_ns.tolist() == [round(t * Fraction(1, 3000) * 10**9) for t in ticks.tolist()]  # the cell's stamps


def test_the_message_definitions_are_found_in_an_ament_prefix_too(tmp_path: Path,
                                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    """A full ROS 2 install or a colcon install space names its prefixes in AMENT_PREFIX_PATH; with no venv share
    (sys.prefix elsewhere) the recorder's typestore still finds the .msg files there."""
    import sys

    prefix = tmp_path / "install" / "stage_interfaces"
    (prefix / "share" / "stage_interfaces").mkdir(parents=True)
    source = bagmodule.interface_definitions_dir()
    import shutil

    shutil.copytree(source, prefix / "share" / "stage_interfaces" / "msg")
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "no_venv"))
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{tmp_path / 'elsewhere'}:{prefix}")
    assert bagmodule.interface_definitions_dir() == prefix / "share" / "stage_interfaces" / "msg"
