"""A sweep's results: the table (Parquet), the plots and the HTML report.

The table has one row per point: ``index``, ``key``, ``base``, the axis values (a labelled axis's
label; a list or mapping as compact JSON in the Parquet file), the figures, ``status``, ``reason``,
``wall_s``. Plots: a heat map per figure for two numeric grid axes (points that are not ``ok`` or
where the stability figure with the figure's prefix, e.g. ``siso_stable`` for
``siso_gain_margin_db``, is false are marked); for two grid axes of which one is categorical
(labels, or values that are not numbers) a line per category against the numeric axis, its legend
in the order of the categories' worst values and, for the spec's ``ranking`` figure, the ranking
and where it differs from the source's in the title (000 Sec. 6.4.4, Fig. 6.7); a line per base for
one grid axis; histograms per base and a scatter against each drawn axis for Monte Carlo axes.
"""

from __future__ import annotations

import html
import json
import math
import textwrap
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from stage_cell import plotting
from stage_cell.sweep.runner import SweepRun, ordered_records
from stage_cell.sweep.spec import Axis


def _number(value: Any) -> float | None:
    if isinstance(value, bool) or value is None:
        return None
    if isinstance(value, int | float):
        return float(value)
    if value in ("inf", "-inf", "nan"):
        return float(value)
    return None


def columns(run: SweepRun) -> dict[str, list[Any]]:
    """The table's columns, in point order (figures of a point that is not ``ok`` are None)."""
    spec = run.spec
    table: dict[str, list[Any]] = {"index": [], "key": [], "base": []}
    for axis in spec.axes:
        table[axis.name] = []
    for name in spec.figures:
        table[name] = []
    table.update({"status": [], "reason": [], "wall_s": []})
    for point, record in ordered_records(run):
        table["index"].append(point.index)
        table["key"].append(point.key)
        table["base"].append(point.base)
        for axis in spec.axes:
            value = point.values[axis.name]
            table[axis.name].append(axis.category(value) if axis.labels else value)
        for name in spec.figures:
            table[name].append(record.get("figures", {}).get(name))
        table["status"].append(record["status"])
        table["reason"].append(record.get("reason", ""))
        table["wall_s"].append(float(record.get("wall_s", 0.0)))
    return table


def _typed(values: list[Any]) -> tuple[str, list[Any]]:
    """One Arrow type per column: bool, float64 (``"inf"`` as inf) or string."""
    present = [v for v in values if v is not None]
    if present and all(isinstance(v, bool) for v in present):
        return "bool", values
    numbers = [_number(v) for v in values]
    if all(n is not None or v is None for n, v in zip(numbers, values, strict=True)):
        return "float64", numbers
    return "string", [None if v is None else v if isinstance(v, str) else
                      json.dumps(v, separators=(",", ":")) if isinstance(v, list | dict) else str(v) for v in values]


def write_table(run: SweepRun, path: Path) -> Path:
    """The results as Parquet (pyarrow): one row per point."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays, names = [], []
    for name, values in columns(run).items():
        if name in ("index",):
            arrays.append(pa.array(values, type=pa.int64()))
        elif name in ("key", "base", "status", "reason"):
            arrays.append(pa.array(values, type=pa.string()))
        else:
            kind, typed = _typed(values)
            arrays.append(pa.array(typed, type={"bool": pa.bool_(), "float64": pa.float64(),
                                                "string": pa.string()}[kind]))
        names.append(name)
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.table(arrays, names=names), path)
    return path


def _label(run: SweepRun, base: str) -> str:
    return run.spec.labels.get(base, base)


def _stability_of(run: SweepRun, name: str) -> tuple[str, ...]:
    """The stability figures that qualify ``name``: those with its prefix (``siso_`` for ``siso_gain_margin_db``)."""
    prefix = name.split("_", 1)[0]
    own = tuple(s for s in run.spec.stability if s.split("_", 1)[0] == prefix)
    return own or run.spec.stability


def _unstable(run: SweepRun, table: dict[str, list[Any]], i: int, name: str) -> bool:
    return table["status"][i] != "ok" or any(table[s][i] is False for s in _stability_of(run, name))


def plot(run: SweepRun, directory: Path) -> list[Path]:
    """The sweep's plots in ``directory`` (see the module docstring)."""
    spec = run.spec
    table = columns(run)
    numeric = [name for name in spec.figures
               if any(_number(v) is not None for v in table[name]) and name not in spec.stability]
    grid, draws = spec.grid, spec.draws
    paths: list[Path] = []
    categorical = [a for a in grid if a.is_categorical]
    if len(grid) == 2 and not draws and not categorical:
        for base in spec.bases:
            for name in [*spec.stability, *numeric]:
                paths.append(_heat_map(run, table, base, name, directory))
    elif len(grid) == 2 and not draws and len(categorical) == 1:  # a heat map needs two numeric axes
        (by,) = categorical
        (along,) = [a for a in grid if a is not by]
        for base in spec.bases:
            for name in numeric:
                paths.append(_category_lines(run, table, base, name, by, along, directory))
    elif len(grid) == 1 and not draws:
        for name in numeric:
            paths.append(_lines(run, table, name, directory))
    if draws:
        for name in numeric:
            paths.append(_histogram(run, table, name, directory))
            paths.append(_scatter(run, table, name, directory))
    return paths


def _heat_map(run: SweepRun, table: dict[str, list[Any]], base: str, name: str, directory: Path) -> Path:
    x_axis, y_axis = run.spec.grid
    xs, ys = list(x_axis.values), list(y_axis.values)
    values = np.full((len(ys), len(xs)), np.nan)
    marked = np.zeros((len(ys), len(xs)), dtype=bool)
    for i, b in enumerate(table["base"]):
        if b != base:
            continue
        col, row = xs.index(table[x_axis.name][i]), ys.index(table[y_axis.name][i])
        value = table[name][i]
        number = float(value) if isinstance(value, bool) else _number(value)
        values[row, col] = np.nan if number is None else number
        marked[row, col] = _unstable(run, table, i, name)
    figure, (panel,) = plotting.figure(1, 5.0, width=8.0)
    finite = np.where(np.isfinite(values), values, np.nan)
    mesh = panel.pcolormesh(_edges(xs), _edges(ys), finite, shading="flat", cmap="viridis")
    figure.colorbar(mesh, ax=panel, label=name)
    rows, cols = np.nonzero(marked)
    if rows.size:
        panel.scatter([xs[c] for c in cols], [ys[r] for r in rows], marker="x", color="red", s=30,
                      label="unstable or failed")
        panel.legend(loc="upper right", fontsize="small")
    for mark in run.spec.marks:
        x, y = mark.values[x_axis.name], mark.values[y_axis.name]
        panel.scatter([x], [y], marker="o", s=260, facecolors="none", edgecolors="white", linewidths=3.0)
        panel.scatter([x], [y], marker="o", s=260, facecolors="none", edgecolors="black", linewidths=1.2)
        panel.annotate(mark.label, (x, y), xytext=(10, 10), textcoords="offset points", fontsize="small",
                       bbox={"boxstyle": "round,pad=0.2", "facecolor": "white", "alpha": 0.85, "linewidth": 0})
    panel.set_xlabel(x_axis.name)
    panel.set_ylabel(y_axis.name)
    figure.suptitle(f"{_label(run, base)}: {name}")
    return plotting.save(figure, directory / f"map_{base}_{name}.png")


def _edges(values: Sequence[float]) -> np.ndarray:
    v = np.asarray(values, dtype=float)
    if v.size == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mids = (v[1:] + v[:-1]) / 2
    return np.concatenate([[v[0] - (mids[0] - v[0])], mids, [v[-1] + (v[-1] - mids[-1])]])


def _by_base(run: SweepRun, table: dict[str, list[Any]], name: str, x: str | None = None
             ) -> dict[str, tuple[list[float], list[float]]]:
    series: dict[str, tuple[list[float], list[float]]] = {}
    for i, base in enumerate(table["base"]):
        value = _number(table[name][i])
        if table["status"][i] != "ok" or value is None or not math.isfinite(value):
            continue
        xs, ys = series.setdefault(base, ([], []))
        xs.append(float(table[x][i]) if x else float(i))
        ys.append(value)
    return series


def _lines(run: SweepRun, table: dict[str, list[Any]], name: str, directory: Path) -> Path:
    (axis,) = run.spec.grid
    figure, (panel,) = plotting.figure(1, 3.5)
    if axis.is_categorical:  # the categories at 0, 1, ..., named on the ticks
        positions = {str(c): i for i, c in enumerate(axis.categories)}
        table = {**table, axis.name: [positions[str(axis.category(v) if not axis.labels else v)]
                                      for v in table[axis.name]]}
        panel.set_xticks(range(len(positions)), [str(c) for c in axis.categories])
    for base, (xs, ys) in _by_base(run, table, name, axis.name).items():
        panel.plot(xs, ys, marker="o", linewidth=0.8, label=_label(run, base))
    panel.set_xlabel(axis.name)
    panel.set_ylabel(name)
    panel.legend(loc="best", fontsize="small")
    panel.grid(True, alpha=0.3)
    return plotting.save(figure, directory / f"line_{name}.png")


def _category_lines(run: SweepRun, table: dict[str, list[Any]], base: str, name: str, by: Axis, along: Axis,
                    directory: Path) -> Path:
    """Figure ``name`` of ``base`` against the numeric axis ``along``, one line per category of ``by``.

    The legend lists the categories from the largest worst value down, each with it; for the spec's
    ranking figure the title gives the ranking and, when the source's differs, where and the spec's
    ``why`` (000 Sec. 6.4.4, Fig. 6.7).

    Parameters
    ----------
    run : SweepRun
        The sweep.
    table : dict
        :func:`columns` of ``run``.
    base, name : str
        The base scenario or design, and the figure.
    by, along : Axis
        The categorical grid axis and the numeric one.
    directory : Path
        Where the PNG goes (``lines_<base>_<name>.png``).

    Returns
    -------
    Path
        The PNG written.
    """
    series, flagged, not_ok = _category_series(run, table, base, name, by, along)
    worst = _worst(run, by, name, base)
    figure, (panel,) = plotting.figure(1, 4.2, width=8.5)
    colors = {category: f"C{i % 10}" for i, category in enumerate(series)}  # a category's colour in every plot
    for category in _ranked(worst):
        xs, ys = series[category]
        order = np.argsort(xs)
        panel.plot(np.asarray(xs)[order], np.asarray(ys)[order], marker="o", markersize=3.5, linewidth=1.0,
                   color=colors[category], label=f"{category} (worst {_short(worst[category])})")
    if flagged:
        panel.scatter(*zip(*flagged, strict=True), marker="x", color="red", s=30, zorder=3, label="unstable")
    for mark in run.spec.marks:
        category = str(by.category(mark.values[by.name]))
        x = float(mark.values[along.name])
        hits = [y for xx, y in zip(*series[category], strict=True) if xx == x]
        if hits:
            panel.scatter([x], [hits[0]], marker="o", s=160, facecolors="none", edgecolors="black", zorder=3)
            panel.annotate(mark.label, (x, hits[0]), xytext=(8, 8), textcoords="offset points", fontsize="small")
    every = [y for _, ys in series.values() for y in ys]
    if every and min(every) > 0 and max(every) / min(every) > 30:
        panel.set_yscale("log")  # a category tens of times above another: each still readable
    panel.set_xlabel(along.name + (f"  ({not_ok} points not ok, not shown)" if not_ok else ""))
    panel.set_ylabel(name)
    panel.legend(loc="best", fontsize="small", title=f"{by.name}, most sensitive first")
    panel.grid(True, which="both", alpha=0.3)
    title = [f"{_label(run, base)}: {name} against {along.name}, one line per {by.name}", *_ranking_title(run, base,
                                                                                                         name, by)]
    figure.suptitle("\n".join(title), fontsize="medium")
    return plotting.save(figure, directory / f"lines_{base}_{name}.png")


def _category_series(run: SweepRun, table: dict[str, list[Any]], base: str, name: str, by: Axis, along: Axis
                     ) -> tuple[dict[str, tuple[list[float], list[float]]], list[tuple[float, float]], int]:
    """Per category of ``by``: (``along`` values, figure values) of ``base``'s ok points; the unstable ones; how
    many points are not ok."""
    series: dict[str, tuple[list[float], list[float]]] = {str(c): ([], []) for c in by.categories}
    flagged: list[tuple[float, float]] = []
    not_ok = 0
    for i, (point, record) in enumerate(ordered_records(run)):
        if point.base != base:
            continue
        value = _number(record.get("figures", {}).get(name)) if record["status"] == "ok" else None
        if value is None or not math.isfinite(value):
            not_ok += record["status"] != "ok"
            continue
        x = float(point.values[along.name])
        xs, ys = series[str(by.category(point.values[by.name]))]
        xs.append(x)
        ys.append(value)
        if _unstable(run, table, i, name):
            flagged.append((x, value))
    return series, flagged, not_ok


def _ranking_title(run: SweepRun, base: str, name: str, by: Axis) -> list[str]:
    """The title lines of the spec's ranking when ``name`` is its figure and ``by`` its axis (else none)."""
    spec_ranking = run.spec.ranking
    if spec_ranking is None or spec_ranking.figure != name or spec_ranking.by != by.name:
        return []
    info = ranking(run, base)
    lines = ["ranking (by the worst value): " + ", ".join(map(str, info["ranking"]))]
    if spec_ranking.text:
        text = "text: " + ", ".join(spec_ranking.text)
        if info["ranking_agrees_with_text"]:
            lines.append(text + " \N{EM DASH} the same")
        else:
            lines.append(text + " \N{EM DASH} differs: " + "; ".join(info["ranking_differences"]))
            if spec_ranking.why:
                lines.extend(textwrap.wrap("why: " + spec_ranking.why, 110))
    return lines


def _worst(run: SweepRun, by: Axis, name: str, base: str | None = None) -> dict[str, float | None]:
    """The largest value of figure ``name`` over each category's ``ok`` points (of ``base``, or of every base).

    A NaN or a missing value does not count; +inf does (it is the worst). None: no ok point with a value.
    """
    worst: dict[str, float | None] = {str(c): None for c in by.categories}
    for point, record in ordered_records(run):
        if (base is not None and point.base != base) or record["status"] != "ok":
            continue
        value = _number(record.get("figures", {}).get(name))
        if value is None or math.isnan(value):
            continue
        category = str(by.category(point.values[by.name]))
        if worst[category] is None or value > worst[category]:
            worst[category] = value
    return worst


def _short(value: float | None) -> str:
    """A worst value for a legend: three significant digits (``42.8``); ``none`` without one."""
    return "none" if value is None else f"{value:#.3g}".rstrip(".")


def _ranked(worst: dict[str, float | None]) -> list[str]:
    """The categories from the largest worst value down; ties keep the axis's order, None goes last."""
    return sorted(worst, key=lambda c: (worst[c] is None, -worst[c] if worst[c] is not None else 0.0))


def _ordinal(place: int) -> str:
    suffix = "th" if 10 <= place % 100 <= 20 else {1: "st", 2: "nd", 3: "rd"}.get(place % 10, "th")
    return f"{place}{suffix}"


def ranking(run: SweepRun, base: str | None = None) -> dict[str, Any]:
    """The spec's ``ranking``: the categories from the most to the least sensitive, compared with the source's.

    The categories of axis ``ranking.by`` (labels, or values) are sorted by their worst value, the
    largest value of figure ``ranking.figure`` over the category's ``ok`` points (of ``base``, or of
    every base) (000 Sec. 6.4.4, Fig. 6.7: the feedforward's design parameters by the speed error).

    Parameters
    ----------
    run : SweepRun
        The sweep; its spec has a ``ranking``.
    base : str, optional
        Rank on this base's points only (default: every base's).

    Returns
    -------
    dict
        ``ranking_by``, ``ranking_figure``, ``ranking`` (most sensitive first), ``ranking_worst``
        ({category: worst value, None without an ok point}); with the source's order also
        ``text_ranking``, ``ranking_agrees_with_text`` and ``ranking_differences`` (for each category
        whose place differs: ``"B is 3rd here, 4th in the text"``, in the sweep's order), and
        ``ranking_why``.
    """
    spec_ranking = run.spec.ranking
    if spec_ranking is None:
        raise ValueError(f"sweep {run.spec.name} has no ranking")
    by = run.spec.axis(spec_ranking.by)
    names = {str(c): c for c in by.categories}
    worst = _worst(run, by, spec_ranking.figure, base)
    order = _ranked(worst)
    result: dict[str, Any] = {"ranking_by": by.name, "ranking_figure": spec_ranking.figure,
                              "ranking": [names[c] for c in order], "ranking_worst": worst}
    if spec_ranking.text:
        text = list(spec_ranking.text)
        result["text_ranking"] = [names[c] for c in text]
        result["ranking_agrees_with_text"] = order == text
        result["ranking_differences"] = [f"{c} is {_ordinal(i + 1)} here, {_ordinal(text.index(c) + 1)} in the text"
                                         for i, c in enumerate(order) if text.index(c) != i]
        if spec_ranking.why:
            result["ranking_why"] = spec_ranking.why
    return result


def _histogram(run: SweepRun, table: dict[str, list[Any]], name: str, directory: Path) -> Path:
    figure, (panel,) = plotting.figure(1, 3.5)
    series = _by_base(run, table, name)
    every = [v for _, ys in series.values() for v in ys]
    bins = np.histogram_bin_edges(every, bins=30) if every else 10
    for base in run.spec.bases:
        ys = series.get(base, ([], []))[1]
        ok = sum(1 for b, s in zip(table["base"], table["status"], strict=True) if b == base and s == "ok")
        missing = f", {ok - len(ys)} without a value" if ok > len(ys) else ""
        panel.hist(ys, bins=bins, alpha=0.55, label=f"{_label(run, base)} (n = {len(ys)}{missing})")
    failed = sum(1 for s in table["status"] if s != "ok")
    panel.set_xlabel(name + (f"  ({failed} points not ok, not shown)" if failed else ""))
    panel.set_ylabel("points")
    panel.legend(loc="best", fontsize="small")
    panel.grid(True, alpha=0.3)
    return plotting.save(figure, directory / f"hist_{name}.png")


def _scatter(run: SweepRun, table: dict[str, list[Any]], name: str, directory: Path) -> Path:
    draws = run.spec.draws
    figure, panels = plotting.figure(len(draws), 2.6)
    for panel, axis in zip(panels, draws, strict=True):
        for base, (xs, ys) in _by_base(run, table, name, axis.name).items():
            panel.scatter(xs, ys, s=8, alpha=0.7, label=_label(run, base))
        panel.set_xlabel(axis.name)
        panel.set_ylabel(name)
        panel.grid(True, alpha=0.3)
    panels[0].legend(loc="best", fontsize="small")
    return plotting.save(figure, directory / f"scatter_{name}.png")


def marked_points(run: SweepRun, points: list[dict[str, Any]] | None = None) -> list[dict[str, Any]]:
    """Each of the spec's marks with its point of every base (axis values, figures, status)."""
    if points is None:
        table = columns(run)
        points = [{k: table[k][i] for k in table} for i in range(len(table["index"]))]
    grid = {a.name: a for a in run.spec.grid}
    return [{"label": mark.label, **point} for mark in run.spec.marks for point in points
            if all(point[name] == (grid[name].category(value) if grid[name].labels else value)
                   for name, value in mark.values.items())]


def summary(run: SweepRun) -> dict[str, Any]:
    """``stagecell sweep --json``'s object."""
    table = columns(run)
    counts = {status: table["status"].count(status) for status in dict.fromkeys(table["status"])}
    points = [{k: table[k][i] for k in table if k != "reason" or table["status"][i] != "ok"}
              for i in range(len(table["index"]))]
    info = {
        "sweep": run.spec.name, "target": run.spec.target, "bases": list(run.spec.bases),
        "marks": marked_points(run, points), "points": points, "total": len(run.points), "ran": len(run.ran),
        "skipped": len(run.points) - len(run.ran), "statuses": counts, "failures": len(run.failures),
        "workers": run.workers, "wall_seconds": run.wall_s, "cluster_seconds": run.compute_s,
        "points_per_second": run.points_per_second, "out": str(run.out) if run.out else None,
    }
    if run.spec.ranking is not None:
        info.update(ranking(run))
        if len(run.spec.bases) > 1:
            info["ranking_by_base"] = {base: ranking(run, base) for base in run.spec.bases}
    return info


def _cell(value: Any) -> str:
    number = _number(value)
    return f"{number:.4g}" if number is not None and not isinstance(value, bool) else str(value)


def _ranking_html(run: SweepRun, info: dict[str, Any]) -> list[str]:
    """The report's ranking: place, category, worst value, the source's place; then where they differ and why."""
    e = html.escape
    spec_ranking = run.spec.ranking
    text = [str(c) for c in info.get("text_ranking", [])]
    parts = [f"<h2>{e(f'Ranking of {spec_ranking.by} by {spec_ranking.figure}')}</h2>",
             f"<p>{e('The most sensitive first: the largest value of the figure over each category’s ok points.')}"
             "</p>", '<table class="metrics"><tr><th>place</th><th>' + e(spec_ranking.by) + "</th><th>worst "
             + e(spec_ranking.figure) + "</th>" + ("<th>place in the text</th>" if text else "") + "</tr>"]
    for place, category in enumerate(info["ranking"], start=1):
        text_cell = f"<td>{text.index(str(category)) + 1}</td>" if text else ""
        parts.append(f'<tr><td>{place}</td><td class="text">{e(str(category))}</td>'
                     f"<td>{e(_cell(info['ranking_worst'][str(category)]))}</td>{text_cell}</tr>")
    parts.append("</table>")
    if text:
        if info["ranking_agrees_with_text"]:
            parts.append(f"<p>{e('The text ranks them the same: ' + ', '.join(text) + '.')}</p>")
        else:
            parts.append(f"<p>{e('The text ranks them ' + ', '.join(text) + '; differs: ')}"
                         f"{e('; '.join(info['ranking_differences']))}.</p>")
        if spec_ranking.why:
            parts.append(f"<p>{e('Why they may differ: ' + spec_ranking.why)}</p>")
    return parts


def write_report(run: SweepRun, path: Path, plots: list[Path]) -> Path:
    """A self-contained HTML report: the summary, the plots (embedded) and the points that are not ok."""
    from stage_cell.analysis import REPORT_STYLE, embedded_image  # analyze --report's style

    e = html.escape
    info = summary(run)
    spec = run.spec
    parts = ["<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
             f"<title>{e('stage cell sweep: ' + spec.name)}</title><style>{REPORT_STYLE}</style></head><body>",
             f"<h1>{e('Sweep ' + spec.name)}</h1>", f"<p>{e(spec.description)}</p>",
             '<table class="metadata">']
    rows = [("spec", spec.file), (spec.target, ", ".join(spec.bases)),
            ("axes", "; ".join(f"{a.name} = {a.key}" for a in spec.axes)),
            ("points", f"{info['total']} ({info['ran']} run now, {info['skipped']} from before)"),
            ("statuses", ", ".join(f"{k}: {v}" for k, v in info["statuses"].items())),
            ("workers", str(info["workers"])), ("wall time", f"{info['wall_seconds']:.1f} s"),
            ("points per second", f"{info['points_per_second']:.2f} (on the cluster)")]
    parts += [f'<tr><th>{e(k)}</th><td class="text">{e(v)}</td></tr>' for k, v in rows]
    parts.append("</table>")
    marked = info["marks"]
    if marked:
        names = [a.name for a in spec.grid] + list(spec.figures)
        parts.append('<h2>Marked points</h2><table class="metrics"><tr><th>mark</th><th>base</th>'
                     + "".join(f"<th>{e(n)}</th>" for n in names) + "<th>status</th></tr>")
        for m in marked:
            cells = "".join(f"<td>{e(_cell(m[n]))}</td>" for n in names)
            parts.append(f'<tr><td class="text">{e(m["label"])}</td><td class="text">{e(_label(run, m["base"]))}</td>'
                         f'{cells}<td class="text">{e(m["status"])}</td></tr>')
        parts.append("</table>")
    if spec.ranking is not None:
        parts.extend(_ranking_html(run, info))
    parts.extend(embedded_image(p) for p in plots)
    bad = [(p, r) for p, r in ordered_records(run) if r["status"] != "ok"]
    if bad:
        parts.append(f"<h2>Points not ok ({len(bad)})</h2><table class=\"metrics\"><tr><th>base</th><th>values</th>"
                     "<th>status</th><th>reason</th></tr>")
        parts += [f'<tr><td class="text">{e(p.base)}</td><td class="text">{e(str(p.values))}</td>'
                  f'<td class="text">{e(r["status"])}</td><td class="text">{e(r.get("reason", ""))}</td></tr>'
                  for p, r in bad[:200]]
        parts.append("</table>")
    parts.append("</body></html>")
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(parts), encoding="utf-8")
    return path
