"""Analysis of recorded runs: a bag back into signals, tracking metrics, spectra, plots, HTML reports.

One topic per module:

- :mod:`~stage_cell.analysis.loading`: a bag (or the offline engine's topics) into a :class:`RunData`;
- :mod:`~stage_cell.analysis.metrics`: the tracking metrics of every tracked output;
- :mod:`~stage_cell.analysis.sync`: ``y_m - y_s`` of a master-slave pair and its metrics;
- :mod:`~stage_cell.analysis.inputs`: input peaks against the actuator limits, and the warnings;
- :mod:`~stage_cell.analysis.spectrum`: the error's amplitude spectrum and its strongest line;
- :mod:`~stage_cell.analysis.tables`: the metrics as table text for the terminal and the reports;
- :mod:`~stage_cell.analysis.plots`: the PNG plots of one run;
- :mod:`~stage_cell.analysis.comparison`: several runs side by side;
- :mod:`~stage_cell.analysis.report`: a self-contained HTML report;
- :mod:`~stage_cell.analysis.moves`: per-move metrics from a bag's move log;
- :mod:`~stage_cell.analysis.summary`: ``stagecell run --json``'s object of an offline run (not
  re-exported here: it runs the offline engine, which itself reads its runs through this package).

A bag of the cell gives exactly the numbers the offline engine prints for the same run. Pure Python:
no rclpy import; matplotlib is used through its Agg canvas only (no pyplot, no global backend switch).
The names below are re-exported from their modules.
"""

from stage_cell.analysis.comparison import Comparison, compare
from stage_cell.analysis.inputs import input_lines, input_peaks, input_summary, run_warnings
from stage_cell.analysis.loading import (
    REQUIRED_METADATA,
    REQUIRED_TOPICS,
    BagError,
    RunData,
    Signals,
    load_run,
    run_data,
)
from stage_cell.analysis.metrics import axis_metrics, run_metrics
from stage_cell.analysis.moves import move_lines, move_results, move_summary
from stage_cell.analysis.plots import write_plots
from stage_cell.analysis.report import REPORT_STYLE, embedded_image, write_report
from stage_cell.analysis.spectrum import error_lines, error_spectrum
from stage_cell.analysis.sync import SYNC_NAME, sync_error, sync_metrics
from stage_cell.analysis.tables import (
    METRIC_COLUMNS,
    RUN_METRIC_KEYS,
    format_settling,
    format_value,
    metric_cells,
    metric_lines,
    metric_table,
)

__all__ = [
    "METRIC_COLUMNS",
    "REPORT_STYLE",
    "REQUIRED_METADATA",
    "REQUIRED_TOPICS",
    "RUN_METRIC_KEYS",
    "SYNC_NAME",
    "BagError",
    "Comparison",
    "RunData",
    "Signals",
    "axis_metrics",
    "compare",
    "embedded_image",
    "error_lines",
    "error_spectrum",
    "format_settling",
    "format_value",
    "input_lines",
    "input_peaks",
    "input_summary",
    "load_run",
    "metric_cells",
    "metric_lines",
    "metric_table",
    "move_lines",
    "move_results",
    "move_summary",
    "run_data",
    "run_metrics",
    "run_warnings",
    "sync_error",
    "sync_metrics",
    "write_plots",
    "write_report",
]
