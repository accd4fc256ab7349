"""Bags of the cell in the tools ROS users have: ``stagecell export BAG OUT --to mcap|parquet|csv``.

A bag of the cell carries its signals in blocks (``stage_interfaces/msg/SampleBlock``: many samples
per message, channels named in the message), which no plotting tool knows how to take apart.
:func:`export_bag` writes every sample on its own:

``mcap`` (a file ``OUT``, e.g. ``run.mcap``)
    One message per sample, on the topic it has in the bag, with its simulated time
    ``round(tick x T_u x 1e9)`` ns as log time and publish time. The messages are JSON
    (``message_encoding="json"``) described by a JSON Schema (``encoding="jsonschema"``): Foxglove
    and PlotJuggler decode those natively, without the ``stage_interfaces`` ``.msg`` definitions,
    and offer every field by name for plotting. A message is
    ``{"tick": int, "time_s": float, <channel>: float, ...}`` with each channel's name split at its
    dots into nested objects, so that the field's path in Foxglove is the topic, a dot and the
    channel's name: ``/master/truth.y.X`` (true output X), ``/master/truth.u.tau_Nm`` (applied input),
    ``/stage/reference.X2.d0``. The tracking errors (reference minus true output, SI units) are derived
    topics ``/<plant>/error`` (as the live view names them, stage_cell.nodes.live_view), one field per
    tracked output of the plant named as the analysis names it (``/stage/error.X2``,
    ``/master/error.master.X``). Values are written as Python writes a
    float (the shortest text that reads back to the same float), so every sample reads back bit for
    bit. JSON has no NaN or infinity: such a value is left out of the sample's fields and named,
    with ``"NaN"``, ``"Infinity"`` or ``"-Infinity"``, under the sample's ``"nonfinite"`` object
    (``{"nonfinite": {"y.X": "NaN"}}``); a plot shows a gap there. The move logs
    (``stage_interfaces/msg/MoveRecord``, ``MoveGoal``) are JSON messages too, at their bag time.

``parquet`` and ``csv`` (a folder ``OUT``)
    One table per stream period: the topics with a sample every ``k`` ticks of T_u joined on the tick into
    ``OUT/period_<k>_ticks.parquet`` (``.csv``), columns ``tick``, ``time_s`` (tick x T_u, float64) and
    ``<topic>.<channel>`` (``/stage/truth.y.X2``). A tick where a topic has no sample (a run cut short, say) is null in
    Parquet, an empty field in CSV; NaN stays NaN. Parquet keeps each column's unit
    (:func:`stage_cell.bag.channel_unit`), topic and channel in the field metadata and the period, the topics and the
    run description in the schema metadata; CSV has them in ``#`` comment lines above the header and writes floats as
    Python's ``repr`` (``nan``, ``inf``, ``-inf`` for the non-finite), which reads back bit for bit.

Every format holds the run's ticks ``0 .. duration_ticks - 1`` of the run metadata (what the analysis reads;
a trajectory's reference and feedforward streams run a chunk ahead of the plants, and their samples past the end
are left out, as the export's notes say), so each stream has as many samples as the run has ticks at its period.

Units come from the channel names (the plant files' convention ``f_N``, ``tau_Nm``, ``i_A``); the
plants name outputs and states without one (``X2``, ``theta``): their unit is empty, and every value
of the cell is SI. Reading a bag needs only rosbags and the definitions stored in it; pandas is not
needed (:func:`stage_cell.bag.open` gives tables to a notebook).
"""

from __future__ import annotations

import heapq
import json
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field, fields, is_dataclass
from pathlib import Path

import numpy as np

from stage_cell import channels as layouts
from stage_cell.bag import (
    MOVE_GOAL,
    MOVE_RECORD,
    RUN_METADATA_KEY,
    BagView,
    Series,
    channel_unit,
    sample_times,
)

#: Output formats of :func:`export_bag`.
FORMATS = ("mcap", "parquet", "csv")
#: The port of the derived topics of the tracking errors, ``/<plant>/error`` (:func:`error_topic`).
ERROR_PORT = "error"
#: Where a JSON sample names the channels whose values JSON cannot hold (NaN, infinities).
NONFINITE_KEY = "nonfinite"
#: Message types exported as they are (JSON of the message's fields) to MCAP.
RECORD_TYPES = (MOVE_RECORD, MOVE_GOAL)
_RESERVED = ("tick", "time_s", NONFINITE_KEY)
_JSON_SCHEMA_DIALECT = "https://json-schema.org/draft/2020-12/schema"


class ExportError(ValueError):
    """What cannot be exported: not a bag, an unknown topic, an unknown format. The message names it."""


@dataclass
class Exported:
    """What :func:`export_bag` wrote: files, samples per topic, messages per move-log topic, notes."""

    bag: Path
    to: str
    files: list[Path]
    samples: dict[str, int]
    records: dict[str, int] = field(default_factory=dict)
    notes: list[str] = field(default_factory=list)


# --------------------------------------------------------------------------------------------
# the streams


def error_topic(plant: str) -> str:
    """``/<plant>/error``: the derived topic of a plant's tracking errors (the live view's name)."""
    return layouts.topic(plant, ERROR_PORT)


def error_topics(metadata: dict) -> dict[str, list[str]]:
    """The derived error topics of a run and the tracked outputs (metric names) on each; ``{}`` without tracks."""
    from stage_cell.analysis.loading import run_layout

    try:
        _, tracks = run_layout(metadata)
    except KeyError:
        return {}
    out: dict[str, list[str]] = {}
    for track in tracks:
        out.setdefault(error_topic(track["plant"]), []).append(track["metric"])
    return out


def error_series(bag: Path, metadata: dict, series: dict[str, Series]) -> dict[str, Series]:
    """The tracking errors of a run as streams ``/<plant>/error``, one channel per tracked output of the plant.

    Channel names and values are the analysis' (:meth:`stage_cell.analysis.RunData.error`: reference
    minus true output, SI units, ticks 0 .. duration - 1), times tick x T_u of the run metadata.
    Raises :class:`stage_cell.analysis.BagError` when the bag lacks what the analysis needs.
    """
    from stage_cell.analysis.loading import REQUIRED_METADATA, BagError, run_data

    missing = [key for key in REQUIRED_METADATA if key not in metadata]
    if missing:
        raise BagError(f"{bag}: run metadata lacks {missing}" if metadata
                       else f"{bag}: no run metadata (metadata.yaml custom_data {RUN_METADATA_KEY!r})")
    run = run_data(bag, metadata, series)
    out = {}
    for topic, metrics in error_topics(metadata).items():
        errors = [run.error(metric) for metric in metrics]
        ticks = errors[0][0]
        if any(not np.array_equal(ticks, t) for t, _ in errors):
            raise BagError(f"{bag}: the errors of {metrics} are at different ticks")
        out[topic] = Series(topic, tuple(metrics), np.asarray(ticks, dtype=np.int64),
                            np.column_stack([e for _, e in errors]), run.tick_period_s, 1, [])
    return out


def _select(view: BagView, topics: Sequence[str] | None, to: str) -> tuple[list[str], list[str], list[str]]:
    """``(SampleBlock topics, move-log topics, error topics)`` to export; ExportError for a topic not there."""
    records_ok = to == "mcap"
    derived = [t for t in error_topics(view.metadata) if t not in view.types]
    if topics is None:
        return (list(view.topics), [t for t, m in view.types.items() if m in RECORD_TYPES and records_ok],
                derived)
    wanted = list(dict.fromkeys(topics))
    for topic in wanted:
        if topic in derived:
            continue
        if topic not in view.types:
            raise ExportError(f"{view.path} has no topic {topic!r}; its topics are "
                              f"{sorted(view.types)}, and the derived {derived or 'none (no tracks)'}")
        msgtype = view.types[topic]
        if msgtype in RECORD_TYPES and not records_ok:
            raise ExportError(f"{topic} is a {msgtype} topic: --to {to} exports SampleBlock topics "
                              f"(one table per period); the move log goes to --to mcap")
        if msgtype not in RECORD_TYPES and topic not in view.topics:
            raise ExportError(f"{topic} is a {msgtype} topic: export takes SampleBlock topics, "
                              f"move logs ({', '.join(RECORD_TYPES)}) and the derived /<plant>/error")
    return ([t for t in wanted if t in view.topics], [t for t in wanted if view.types.get(t) in RECORD_TYPES],
            [t for t in wanted if t in derived])


def _within_the_run(streams: list[Series], duration_ticks: object) -> tuple[list[Series], list[str]]:
    """Each stream's samples at ticks ``0 .. duration_ticks - 1`` (the run's, as the analysis reads it), and a note
    naming the topics that had more; all of them when the run metadata has no duration."""
    from dataclasses import replace

    if not isinstance(duration_ticks, int) or isinstance(duration_ticks, bool):
        return streams, []
    out, trimmed = [], []
    for series in streams:
        keep = (series.ticks >= 0) & (series.ticks < duration_ticks)
        if keep.all():
            out.append(series)
            continue
        trimmed.append(series.topic)
        out.append(replace(series, ticks=series.ticks[keep], data=series.data[keep]))
    return out, [f"samples after the run's last tick left out: {', '.join(trimmed)}"] if trimmed else []


def export_bag(bag: Path | str, out: Path | str, to: str = "mcap", topics: Sequence[str] | None = None) -> Exported:
    """Export a bag of the cell to MCAP (JSON messages, one per sample), Parquet or CSV tables (module docstring).

    Parameters
    ----------
    bag
        A rosbag2 bag directory of the cell.
    out
        ``to="mcap"``: the MCAP file to write (must not exist). Else the folder of the tables
        (created if needed; the tables must not exist there).
    to
        One of :data:`FORMATS`.
    topics
        The topics to export; ``None``: every SampleBlock topic, the tracking errors
        (``/<plant>/error``, when the bag has the run metadata the analysis needs) and, to MCAP,
        the move logs.

    Returns
    -------
    Exported
        The files written and the number of samples (messages) per topic.

    Raises
    ------
    ExportError
        ``bag`` is not a readable bag, a topic is not in it, ``to`` is not a format.
    OSError
        An output exists already or cannot be written.
    """
    bag, out = Path(bag), Path(out)
    if to not in FORMATS:
        raise ExportError(f"unknown export format {to!r}; the formats are {', '.join(FORMATS)}")
    if not bag.exists():
        raise ExportError(f"{bag}: no such file or directory")
    try:
        view = BagView(bag)
    except ValueError as exc:
        raise ExportError(str(exc)) from None
    except Exception as exc:  # rosbags raises several unrelated types for broken bags
        raise ExportError(f"{bag}: cannot read the bag: {type(exc).__name__}: {exc}") from exc
    sample_topics, record_topics, wanted_errors = _select(view, topics, to)
    try:
        streams = [view.series(topic) for topic in sample_topics]
        records = {topic: list(_records(view, topic)) for topic in record_topics}
    except KeyError as exc:
        raise ExportError(exc.args[0]) from None
    except Exception as exc:  # (as above)
        raise ExportError(f"{bag}: cannot read the bag: {type(exc).__name__}: {exc}") from exc
    # a trajectory's stream runs a chunk ahead of the plants: its last samples are past the run's end
    streams, notes = _within_the_run(streams, view.metadata.get("duration_ticks"))
    if wanted_errors:
        from stage_cell.analysis.loading import BagError

        try:
            everything = {t: view.series(t) for t in view.topics}
            errors = error_series(bag, view.metadata, everything)
            streams.extend(errors[t] for t in wanted_errors)
        except (BagError, KeyError) as exc:
            if topics is not None:  # asked for by name
                raise ExportError(f"{', '.join(wanted_errors)}: cannot derive the tracking errors: {exc}") from None
            notes.append(f"no {', '.join(wanted_errors)}: {exc}")
    elif topics is None:
        notes.append("no /<plant>/error: the bag has no run metadata with tracked outputs")
    if to == "mcap":
        files = [write_mcap(out, streams, records, view.metadata)]
    else:
        files = write_tables(out, streams, to, view.metadata)
    return Exported(bag, to, files, {s.topic: int(s.ticks.size) for s in streams},
                    {topic: len(messages) for topic, messages in records.items()}, notes)


# --------------------------------------------------------------------------------------------
# MCAP: one JSON message per sample


def field_paths(series: Series) -> list[tuple[str, ...]]:
    """Where each channel goes in a JSON sample: its name split at the dots (``y.X2``: ``("y", "X2")``).

    A layout in which one channel's path is a prefix of another's (``X`` and ``X.d0``) keeps the
    names whole (``("X.d0",)``). Raises :class:`ExportError` if a channel would take the place of
    ``tick``, ``time_s`` or ``nonfinite``.
    """
    paths = [tuple(channel.split(".")) for channel in series.channels]
    keys = set(paths)
    if any(not all(path) for path in paths) or any(
            path[:n] in keys for path in paths for n in range(1, len(path))):
        paths = [(channel,) for channel in series.channels]
    taken = sorted({path[0] for path in paths} & set(_RESERVED))
    if taken:
        raise ExportError(f"{series.topic}: channel {taken[0]!r} has the name of a field export adds")
    return paths


def _nonfinite_text(value: float) -> str:
    return "NaN" if math.isnan(value) else ("Infinity" if value > 0 else "-Infinity")


def sample_object(tick: int, time_s: float, channels: Sequence[str], paths: Sequence[tuple[str, ...]],
                  values: Sequence[float]) -> dict:
    """One sample as its JSON object (module docstring): nested channels, non-finite values under ``nonfinite``."""
    obj: dict = {"tick": tick, "time_s": time_s}
    nonfinite: dict[str, str] = {}
    for channel, path, value in zip(channels, paths, values, strict=True):
        node = obj
        for key in path[:-1]:
            node = node.setdefault(key, {})
        if math.isfinite(value):
            node[path[-1]] = value
        else:
            nonfinite[channel] = _nonfinite_text(value)
    if nonfinite:
        obj[NONFINITE_KEY] = nonfinite
    return obj


def sample_schema(series: Series, paths: Sequence[tuple[str, ...]]) -> dict:
    """The JSON Schema of a topic's samples: ``tick``, ``time_s``, the nested channels (number, unit named)."""
    period_s = series.period_ticks * series.base_period_s
    properties: dict = {
        "tick": {"type": "integer", "description": "tick of T_u (the cell's base period)"},
        "time_s": {"type": "number", "description": "simulated time tick x T_u [s]"},
    }
    for channel, path in zip(series.channels, paths, strict=True):
        node = properties
        for key in path[:-1]:
            node = node.setdefault(key, {"type": "object", "properties": {}})["properties"]
        unit = channel_unit(channel)
        node[path[-1]] = {"type": "number",
                          "description": f"channel {channel}" + (f" [{unit}]" if unit else " (SI)")}
    properties[NONFINITE_KEY] = {
        "type": "object", "additionalProperties": {"type": "string", "enum": ["NaN", "Infinity", "-Infinity"]},
        "description": "channels whose value JSON cannot hold (NaN, infinities); absent when there are none",
    }
    return {
        "$schema": _JSON_SCHEMA_DIALECT, "title": f"{series.topic} sample", "type": "object",
        "description": (f"One sample of {series.topic}: every {series.period_ticks} tick(s) of T_u = "
                        f"{series.base_period_s!r} s (period {period_s!r} s), exported from a SampleBlock stream"),
        "properties": properties, "required": ["tick", "time_s"],
    }


def _sample_messages(series: Series, order: int, channel_id: int) -> Iterator[tuple[int, int, int, int, bytes]]:
    """``(log time ns, order, sequence, channel id, JSON bytes)`` of every sample of a stream, in tick order."""
    paths = field_paths(series)
    time_s, time_ns = sample_times(series)
    for index, (tick, seconds, ns, values) in enumerate(zip(
            series.ticks.tolist(), time_s.tolist(), time_ns.tolist(), series.data.tolist(), strict=True)):
        obj = sample_object(tick, seconds, series.channels, paths, values)
        yield ns, order, index, channel_id, json.dumps(obj, allow_nan=False, separators=(",", ":")).encode()


def _plain(value: object) -> object:
    """A deserialized message (rosbags dataclasses, numpy arrays) as JSON values; non-finite floats as None."""
    if is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in fields(value) if not f.name.startswith("__")}
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, list | tuple):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _records(view: BagView, topic: str) -> Iterator[tuple[int, dict]]:
    """``(bag time ns, message as JSON values)`` of a move-log topic, in the order recorded."""
    from rosbags.highlevel import AnyReader

    with AnyReader([view.path]) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        for connection, timestamp, raw in reader.messages(connections=connections):
            yield int(timestamp), _plain(reader.deserialize(raw, connection.msgtype))


def _schema_of(value: object, title: str | None = None) -> dict:
    """A JSON Schema that describes ``value`` (a message's JSON values)."""
    if isinstance(value, dict):
        schema: dict = {"type": "object", "properties": {k: _schema_of(v) for k, v in value.items()}}
    elif isinstance(value, list):
        schema = {"type": "array", **({"items": _schema_of(value[0])} if value else {})}
    elif isinstance(value, bool):
        schema = {"type": "boolean"}
    elif isinstance(value, int):
        schema = {"type": "integer"}
    elif isinstance(value, float) or value is None:
        schema = {"type": "number"}
    else:
        schema = {"type": "string"}
    if title is not None:
        schema = {"$schema": _JSON_SCHEMA_DIALECT, "title": title, **schema}
    return schema


def write_mcap(out: Path, streams: Iterable[Series], records: dict[str, list[tuple[int, dict]]],
               metadata: dict) -> Path:
    """Write the streams (one JSON message per sample) and move logs to a new MCAP file ``out``, in time order.

    The file's metadata records hold the run description (``stage_cell.run``: ``{"json": ...}``) and
    how the export is made (``stage_cell.export``). Raises ``FileExistsError`` if ``out`` exists;
    a file left half written by an error is removed.
    """
    from mcap.writer import Writer

    out = Path(out)
    streams = list(streams)
    with out.open("xb") as stream:
        try:
            writer = Writer(stream)
            writer.start(profile="", library="stage_cell export (mcap-python)")
            writer.add_metadata(RUN_METADATA_KEY, {"json": json.dumps(metadata, sort_keys=True)})
            writer.add_metadata("stage_cell.export", {
                "messages": "one JSON message per sample; log and publish time = round(tick x T_u x 1e9) ns",
                "fields": "channel names split at their dots: /stage/truth.y.X2 is channel y.X2",
                NONFINITE_KEY: "NaN and infinities are left out of the fields and named under 'nonfinite'",
            })
            queues: list[Iterator] = []
            for order, series in enumerate(streams):
                schema = writer.register_schema(f"stage_cell/sample{series.topic}", "jsonschema",
                                                json.dumps(sample_schema(series, field_paths(series))).encode())
                channel = writer.register_channel(series.topic, "json", schema, {
                    "period_ticks": str(series.period_ticks), "base_period_s": repr(series.base_period_s)})
                queues.append(_sample_messages(series, order, channel))
            for order, (topic, messages) in enumerate(records.items(), start=len(streams)):
                schema = writer.register_schema(f"stage_cell/record{topic}", "jsonschema", json.dumps(
                    _schema_of(messages[0][1] if messages else {}, f"{topic} message")).encode())
                channel = writer.register_channel(topic, "json", schema, {})
                queues.append((ns, order, index, channel, json.dumps(obj, allow_nan=False).encode())
                              for index, (ns, obj) in enumerate(messages))
            for ns, _, sequence, channel, data in heapq.merge(*queues):
                writer.add_message(channel, log_time=ns, data=data, publish_time=ns, sequence=sequence)
            writer.finish()
        except BaseException:
            stream.close()
            out.unlink(missing_ok=True)
            raise
    return out


# --------------------------------------------------------------------------------------------
# Parquet and CSV: one table per stream period


def period_table(streams: Sequence[Series], metadata: dict | None = None) -> object:
    """Streams of one period joined on the tick as a pyarrow Table (module docstring); nulls where one has none."""
    import pyarrow as pa

    first = streams[0]
    ticks = np.unique(np.concatenate([s.ticks for s in streams]))
    time_s, _ = sample_times(Series("", (), ticks, np.zeros((ticks.size, 0)), first.base_period_s,
                                    first.period_ticks))
    fields_ = [pa.field("tick", pa.int64(), False, {"unit": "", "description": "tick of T_u"}),
               pa.field("time_s", pa.float64(), False, {"unit": "s", "description": "simulated time, tick x T_u"})]
    columns = [pa.array(ticks, pa.int64()), pa.array(time_s, pa.float64())]
    for series in streams:
        position = np.searchsorted(ticks, series.ticks)
        present = np.zeros(ticks.size, dtype=bool)
        present[position] = True
        for index, channel in enumerate(series.channels):
            values = np.zeros(ticks.size)
            values[position] = series.data[:, index]
            complete = bool(present.all())
            fields_.append(pa.field(f"{series.topic}.{channel}", pa.float64(), not complete,
                                    {"unit": channel_unit(channel), "topic": series.topic, "channel": channel}))
            columns.append(pa.array(values, pa.float64(), mask=None if complete else ~present))
    table_metadata = {
        "period_ticks": str(first.period_ticks), "base_period_s": repr(first.base_period_s),
        "period_s": repr(first.period_ticks * first.base_period_s),
        "topics": json.dumps([s.topic for s in streams]),
        "problems": json.dumps([p for s in streams for p in s.problems]),
        RUN_METADATA_KEY: json.dumps(metadata or {}, sort_keys=True),
    }
    return pa.Table.from_arrays(columns, schema=pa.schema(fields_, metadata=table_metadata))


def _groups(streams: Iterable[Series]) -> dict[str, list[Series]]:
    """The streams by period, each under its file stem ``period_<k>_ticks``."""
    by_period: dict[tuple[int, float], list[Series]] = {}
    for series in streams:
        by_period.setdefault((series.period_ticks, series.base_period_s), []).append(series)
    stems: dict[str, list[Series]] = {}
    for (period, _), members in sorted(by_period.items()):
        stem = f"period_{period}_ticks"
        stems[stem if stem not in stems else f"{stem}_{len(stems)}"] = members
    return stems


def write_csv(path: Path, table: object) -> None:
    """A table of :func:`period_table` as CSV: ``#`` comment lines (period, topics, units), header, rows.

    Floats as ``repr`` (read back bit for bit; ``nan``, ``inf``, ``-inf``), an empty field where a topic has
    no sample. Raises ``FileExistsError`` if ``path`` exists.
    """
    import csv

    meta = {k.decode(): v.decode() for k, v in table.schema.metadata.items()}
    names = table.column_names
    units = [(f.metadata or {}).get(b"unit", b"").decode() for f in table.schema]
    columns = [table.column(name).to_pylist() for name in names]
    with path.open("x", newline="") as stream:
        stream.write(f"# stage_cell export: every {meta['period_ticks']} tick(s) of T_u = {meta['base_period_s']} s "
                     f"(period {meta['period_s']} s); topics {', '.join(json.loads(meta['topics']))}\n")
        stream.write("# units, one per column (empty: the name carries none; all values are SI): "
                     + ",".join(units) + "\n")
        stream.write("# floats as Python's repr (nan, inf, -inf); an empty field: no sample of that topic there\n")
        writer = csv.writer(stream, lineterminator="\n")
        writer.writerow(names)
        for row in zip(*columns, strict=True):
            writer.writerow(["" if v is None else (repr(v) if isinstance(v, float) else str(v)) for v in row])


def write_tables(out: Path, streams: Iterable[Series], to: str, metadata: dict | None = None) -> list[Path]:
    """One table per stream period into folder ``out`` (created if needed), Parquet or CSV; returns the files."""
    out = Path(out)
    groups = _groups(streams)
    paths = {stem: out / f"{stem}.{to}" for stem in groups}
    for path in paths.values():
        if path.exists():
            raise FileExistsError(f"{path} exists already; not overwriting")
    out.mkdir(parents=True, exist_ok=True)
    for stem, members in groups.items():
        table = period_table(members, metadata)
        if to == "parquet":
            import pyarrow.parquet as pq

            pq.write_table(table, paths[stem])
        else:
            write_csv(paths[stem], table)
    return list(paths.values())
