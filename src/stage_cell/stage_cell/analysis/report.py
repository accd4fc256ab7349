"""A self-contained HTML report of one or several runs: metric table, metadata, problems, embedded plots."""

from __future__ import annotations

import base64
import html
import json
import tempfile
from pathlib import Path

from stage_cell.analysis.comparison import compare
from stage_cell.analysis.loading import RunData
from stage_cell.analysis.plots import safe_name, write_plots
from stage_cell.analysis.tables import METRIC_COLUMNS, metric_cells


def embedded_image(path: Path) -> str:
    data = base64.b64encode(Path(path).read_bytes()).decode("ascii")
    return f'<img src="data:image/png;base64,{data}" alt="{html.escape(Path(path).stem)}">'


def _metadata_value(value: object) -> str:
    return value if isinstance(value, str) else json.dumps(value, sort_keys=True)


REPORT_STYLE = """
body { font-family: sans-serif; margin: 2em; color: #222; }
table { border-collapse: collapse; margin: 1em 0; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; font-size: 0.9em; }
th { background: #eee; } td.text { text-align: left; }
img { max-width: 100%; display: block; margin: 0.5em 0 1.5em; }
.problems { color: #a00; }
"""


def write_report(runs: list[RunData], path: Path, plots_dir: Path | None = None) -> Path:
    """A self-contained HTML report of ``runs`` at ``path`` (plots embedded as base64 PNG).

    One metric table row per run and axis, each run's metadata and problems, its
    plots (:func:`write_plots`) and, for several runs, the overlaid error per axis
    (:func:`compare`). With ``plots_dir`` the PNG files are kept there (one
    sub-directory per run), otherwise they are made in a temporary directory.
    All text is HTML-escaped.
    """
    if not runs:
        raise ValueError("no run to report")
    path = Path(path)
    e = html.escape
    with tempfile.TemporaryDirectory(prefix="stagecell-report-") as scratch:
        base = Path(plots_dir) if plots_dir is not None else Path(scratch)
        comparison = compare(runs, base if len(runs) > 1 else None)
        titles = ", ".join(dict.fromkeys(run.scenario or run.label for run in runs))
        parts = [
            "<!DOCTYPE html>", '<html lang="en"><head><meta charset="utf-8">',
            f"<title>{e('stage cell report: ' + titles)}</title><style>{REPORT_STYLE}</style></head><body>",
            f"<h1>{e('Stage cell report: ' + titles)}</h1>",
            "<p>Errors are reference minus true output in SI units (m or rad); settling time in seconds "
            "from the end of the motion until the error stays inside the tolerance band.</p>",
            "<h2>Metrics</h2>", '<table class="metrics"><tr><th>run</th><th>scenario</th><th>axis</th>',
            "".join(f"<th>{e(title)}</th>" for _, title in METRIC_COLUMNS), "</tr>",
        ]
        for row in comparison.rows:
            cells = "".join(f"<td>{e(cell)}</td>" for cell in metric_cells(row))
            parts.append(
                f'<tr><td class="text">[{row["run"]}] {e(row["label"])}</td><td class="text">{e(row["scenario"])}</td>'
                f'<td class="text">{e(row["axis"])}</td>{cells}</tr>'
            )
        parts.append("</table>")
        if comparison.plots:
            parts.append("<h2>Comparison</h2>")
            parts.extend(embedded_image(plot) for plot in comparison.plots)
        for number, run in enumerate(runs, start=1):
            parts.append(f"<h2>[{number}] {e(run.label)}</h2><p>bag: <code>{e(str(run.bag))}</code></p>")
            if run.problems:
                parts.append('<ul class="problems">' + "".join(f"<li>{e(p)}</li>" for p in run.problems) + "</ul>")
            parts.append('<table class="metadata">')
            parts.extend(
                f'<tr><th>{e(str(key))}</th><td class="text">{e(_metadata_value(value))}</td></tr>'
                for key, value in sorted(run.metadata.items())
            )
            parts.append("</table>")
            run_dir = base / f"{number:02d}-{safe_name(run.label)}" if len(runs) > 1 else base
            parts.extend(embedded_image(plot) for plot in write_plots(run, run_dir))
        parts.append("</body></html>")
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text("\n".join(parts), encoding="utf-8")
    return path
