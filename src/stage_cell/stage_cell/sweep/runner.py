"""Running a sweep on Dask's distributed scheduler: one task per point, results kept per point on disk.

``run_sweep`` expands the spec (:func:`stage_cell.sweep.points.points`), skips the points whose
record is already in ``DIR/points`` (``--resume``), runs the first new point of each base in the
calling process (so a spec whose documents do not load, or whose figures are not in the result,
fails before the cluster starts) and submits the rest as independent tasks to a
``distributed.LocalCluster`` (one single-threaded worker process per core by default) or to the
scheduler at ``--scheduler``. Each record is written to ``DIR/points/<key>.json`` as it arrives;
the table ``DIR/results.parquet`` is written from all records at the end.

A worker runs a point in a folder of its own (:func:`run_point`): the offline engine in its
process, or ``stagecell run --engine ros`` as a subprocess on the worker's own ``ROS_DOMAIN_ID``
with localhost-only discovery, so cells of parallel workers never hear each other. A point that
is rejected (a ConfigError), unstable (non-finite signals), fails otherwise or times out is a
record with its status and reason, not the end of the sweep.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
import zlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from stage_cell.config import REPO_ROOT, ConfigError
from stage_cell.json_values import jsonable
from stage_cell.sweep.points import Point, figure, materialize, points
from stage_cell.sweep.spec import SweepSpec

STATUSES = ("ok", "rejected", "unstable", "failed", "timeout")
#: ROS domains of the workers: base + 1 + worker index, within 1..101 (Fast DDS's usable range)
ROS_DOMAIN_SPAN = 101


@dataclass(frozen=True)
class PointTask:
    """What travels to a worker: the resolved documents and how to run them."""

    key: str
    kind: str  # "scenarios" or "designs"
    base: str
    document: dict
    figures: dict[str, str]
    engine: str = "offline"
    timeout_s: float = 600.0
    ros_domain_base: int = 0
    layout: str = ""  # ros: the process layout (empty: stagecell run's default)


def task_of(point: Point, spec: SweepSpec, engine: str, timeout_s: float, ros_domain_base: int,
            layout: str = "") -> PointTask:
    kind = "scenarios" if spec.target == "run" else "designs"
    return PointTask(point.key, kind, point.base, point.document, dict(spec.figures), engine, timeout_s,
                     ros_domain_base, layout)


def worker_domain(base: int, worker_name: object) -> int:
    """The ROS domain of the worker named ``worker_name`` (LocalCluster names them 0, 1, ...)."""
    text = str(worker_name)
    index = int(text) if text.isdigit() else zlib.crc32(text.encode())
    return (base + index) % ROS_DOMAIN_SPAN + 1


def _current_worker() -> str:
    try:
        from distributed import get_worker

        return str(get_worker().name)
    except ValueError:  # not on a worker: the calling process
        return "local"


def _run_scenario(path: Path, task: PointTask, folder: Path, worker: str) -> tuple[dict, dict]:
    """``stagecell run --json``'s object for the materialized scenario, and the run's context."""
    if task.engine == "offline":
        from stage_cell.analysis.summary import run_summary
        from stage_cell.scenario import load_scenario

        summary, _ = run_summary(load_scenario(str(path)))
        return summary, {}
    domain = worker_domain(task.ros_domain_base, worker)
    env = {**os.environ, "ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"}
    command = [str(Path(sys.executable).parent / "stagecell"), "run", str(path), "--engine", "ros", "--json", "--quiet",
               "--out", str(folder / "runs"), "--timeout", "20", *(["--layout", task.layout] if task.layout else [])]
    proc = subprocess.run(command, capture_output=True, text=True, env=env, timeout=task.timeout_s,
                          cwd=REPO_ROOT)
    if proc.returncode != 0:
        lines = [line for line in proc.stderr.strip().splitlines() if line.strip()]
        raise RuntimeError(f"stagecell run --engine ros exited {proc.returncode}: "
                           f"{lines[-1] if lines else 'no message'}")
    return json.loads(proc.stdout.strip().splitlines()[-1]), {"ros_domain_id": domain}


def _run_design(path: Path) -> dict:
    from stage_cell.design import run_design

    result = run_design(str(path))
    return jsonable({"spec": result.spec, "kind": result.kind, **result.data})


def _status_of(exc: BaseException) -> str:
    if isinstance(exc, ConfigError):
        return "rejected"
    if isinstance(exc, subprocess.TimeoutExpired):
        return "timeout"
    if "non-finite" in str(exc) or "unstable" in str(exc).lower():
        return "unstable"
    return "failed"


def run_point(task: PointTask) -> dict:
    """One point, on whichever process runs it: a record ``{key, status, reason, figures, ...}``."""
    worker = _current_worker()
    started = time.time()
    record: dict[str, Any] = {"key": task.key, "base": task.base, "worker": worker, "started": started}
    with tempfile.TemporaryDirectory(prefix="stagecell-point-") as tmp:
        folder = Path(tmp)
        try:
            path = materialize(task.document, task.kind, task.base, folder)
            if task.kind == "scenarios":
                result, context = _run_scenario(path, task, folder, worker)
            else:
                result, context = _run_design(path), {}
            record.update(context)
            record["figures"] = {name: figure(result, p) for name, p in task.figures.items()}
            record["status"], record["reason"] = "ok", ""
        except Exception as exc:  # noqa: BLE001 - every failure of a point is its record, not the sweep's end
            record["figures"] = {}
            record["status"] = _status_of(exc)
            text = exc.args[0] if isinstance(exc, KeyError) and exc.args else str(exc)  # KeyError's str quotes
            record["reason"] = f"{type(exc).__name__}: {text}".replace(str(folder), "<point>")
    record["finished"] = time.time()
    record["wall_s"] = record["finished"] - started
    return jsonable(record)


@dataclass
class SweepRun:
    """What a sweep did: every point with its record, what ran now, and how fast."""

    spec: SweepSpec
    points: list[Point]
    records: dict[str, dict]
    ran: list[str] = field(default_factory=list)
    wall_s: float = 0.0
    compute_s: float = 0.0  # the cluster's part: from the first task submitted to the last record
    cluster_points: int = 0
    workers: int = 0
    out: Path | None = None

    @property
    def failures(self) -> list[dict]:
        return [self.records[p.key] for p in self.points if self.records[p.key]["status"] != "ok"]

    @property
    def points_per_second(self) -> float:
        """Points per second on the cluster (its start-up and the first points, run locally, excluded)."""
        return self.cluster_points / self.compute_s if self.compute_s > 0 else 0.0


def load_records(out: Path) -> dict[str, dict]:
    """The records already in ``out/points`` (what ``--resume`` skips)."""
    records = {}
    for path in sorted((out / "points").glob("*.json")):
        try:
            record = json.loads(path.read_text())
        except (OSError, json.JSONDecodeError):
            continue  # a record cut off by a crash: the point runs again
        records[record["key"]] = record
    return records


def _save(out: Path, record: dict) -> None:
    folder = out / "points"
    folder.mkdir(parents=True, exist_ok=True)
    tmp = folder / f".{record['key']}.json.tmp"
    tmp.write_text(json.dumps(record, sort_keys=True))
    tmp.replace(folder / f"{record['key']}.json")


def _first_of_each_base(todo: list[Point]) -> list[Point]:
    seen, first = set(), []
    for point in todo:
        if point.base not in seen:
            seen.add(point.base)
            first.append(point)
    return first


def _check_first(spec: SweepSpec, record: dict, point: Point) -> None:
    """A first point that is rejected, or lacks a figure, is the spec's error: stop before the cluster starts."""
    if record["status"] == "rejected":
        raise ConfigError(spec.file, spec.target, f"point {point.values} of {point.base} does not load: "
                                                  f"{record['reason']}")
    if _lacks_figure(record):
        raise ConfigError(spec.file, "figures", record["reason"].removeprefix("KeyError: "))


def _lacks_figure(record: dict) -> bool:
    """The point ran, but a figure's path is not in its result (:func:`~stage_cell.sweep.points.figure`)."""
    return record["status"] == "failed" and record["reason"].startswith("KeyError: ") and " has no " in record["reason"]


def _check_loads(spec: SweepSpec, point: Point) -> None:
    """The point's scenario loads and builds from its documents alone; else ConfigError naming the sweep."""
    from stage_cell.scenario import load_scenario

    with tempfile.TemporaryDirectory(prefix="stagecell-check-") as tmp:
        path = materialize(point.document, "scenarios", point.base, Path(tmp))
        try:
            load_scenario(str(path))
        except ConfigError as exc:
            reason = str(exc).replace(tmp, "<point>")
            raise ConfigError(spec.file, spec.target, f"point {point.values} of {point.base} does not load: "
                                                      f"{reason}") from None


def run_sweep(
    spec: SweepSpec, out: Path, workers: int | None = None, scheduler: str | None = None, engine: str = "offline",
    resume: bool = False, timeout_s: float = 600.0, progress: Callable[[int, int, int, float], None] | None = None,
    ros_domain_base: int | None = None, layout: str = "",
) -> SweepRun:
    """Run every point of ``spec`` not yet done; records under ``out``; see the module docstring."""
    started = time.perf_counter()
    all_points = points(spec)
    records = load_records(out) if resume else {}
    if not resume and (out / "points").exists():
        for old in (out / "points").glob("*.json"):
            old.unlink()
    todo = [p for p in all_points if p.key not in records]
    if ros_domain_base is None:
        ros_domain_base = int(os.environ.get("ROS_DOMAIN_ID", "0") or 0)
    tasks = {p.key: task_of(p, spec, engine, timeout_s, ros_domain_base, layout) for p in todo}
    run = SweepRun(spec, all_points, records, out=out)
    total, done, failed = len(todo), 0, 0
    compute_start = time.perf_counter()

    def note(record: dict) -> None:
        nonlocal done, failed
        records[record["key"]] = record
        run.ran.append(record["key"])
        _save(out, record)
        done += 1
        failed += record["status"] != "ok"
        if progress is not None:
            elapsed = time.perf_counter() - compute_start
            progress(done, total, failed, elapsed / done * (total - done) if done else float("nan"))

    for point in _first_of_each_base(todo):
        if spec.target == "design":  # a design has no cheaper check than itself: run it here
            record = run_point(tasks[point.key])
            _check_first(spec, record, point)
            note(record)
        else:  # a scenario is loaded and built here (no run), so a bad document stops the sweep now
            _check_loads(spec, point)
    rest = [p for p in todo if p.key not in records]
    if rest:
        checked = {r["base"] for r in records.values() if r["status"] == "ok"}
        run.workers, run.compute_s = _on_cluster(spec, rest, tasks, workers, scheduler, note, checked)
        run.cluster_points = len(rest)
    run.wall_s = time.perf_counter() - started
    return run


def _on_cluster(spec: SweepSpec, rest: list[Point], tasks: dict[str, PointTask], workers: int | None,
                scheduler: str | None, note: Callable[[dict], None], checked: set[str]) -> tuple[int, float]:
    """``rest`` as Dask tasks; each record to ``note`` as it arrives. Returns (workers, seconds from submit to last)."""
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler:
        client = Client(scheduler)
    else:
        cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1, processes=True,
                               dashboard_address=None, silence_logs=40)
        client = Client(cluster)
    try:
        count = len(client.scheduler_info()["workers"])
        started = time.perf_counter()
        futures = [client.submit(run_point, tasks[p.key], key=f"point-{p.key}", pure=False) for p in rest]
        by_key = {p.key: p for p in rest}
        for future in as_completed(futures):
            record = future.result()
            if record["base"] not in checked and (record["status"] == "ok" or _lacks_figure(record)):
                checked.add(record["base"])
                try:  # the first result of a base shows whether the figures are in it
                    _check_first(spec, record, by_key[record["key"]])
                except ConfigError:
                    client.cancel(futures)
                    raise
            note(record)
        return count, time.perf_counter() - started
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def ordered_records(run: SweepRun) -> Sequence[tuple[Point, dict]]:
    return [(p, run.records[p.key]) for p in run.points]
