"""Design and analysis tools run by ``stagecell design SPEC`` (issue 5).

A spec is ``config/designs/SPEC.yaml`` (or any path) with a ``kind`` that names
one of :data:`KINDS`; the kind's module reads the rest of the spec through a
strict :class:`~stage_cell.config.Section` and returns a :class:`DesignResult`:
one JSON-able object, the lines of a readable table, and the PNG files written
when a plots folder is given. The math lives in :mod:`stage_cell.core`; these
modules only wire a spec to it.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from stage_cell.config import ConfigError, Section, load_yaml, resolve

#: kind -> module (each has ``run(spec: Section, plots_dir: Path | None) -> DesignResult``)
KINDS: dict[str, str] = {
    "self_resonance_cancellation": "stage_cell.design.src",
    "lssco": "stage_cell.design.lssco",
    "peak_filter": "stage_cell.design.peak_filter",
    "aflv_feedback": "stage_cell.design.aflv",
    "multirate_pwm": "stage_cell.design.multirate_pwm",
    "pmsm_robustness": "stage_cell.design.pmsm_robustness",
}


@dataclass
class DesignResult:
    """What a design run produced: ``data`` for ``--json``, ``table`` lines for the terminal."""

    spec: str
    kind: str
    data: dict
    table: list[str]
    plots: list[Path] = field(default_factory=list)


def format_value(value: object, digits: int = 2) -> str:
    """A table cell: ``-`` for None, ``inf``, a float with ``digits`` decimals, else ``str``."""
    if value is None:
        return "-"
    if isinstance(value, float):
        return "inf" if math.isinf(value) else f"{value:.{digits}f}"
    return str(value)


def spec_plant(spec: Section, model: str) -> tuple[str, object]:
    """The spec's ``plant`` key and its loaded plant file, which must be of ``model`` (ConfigError naming the key)."""
    from stage_cell.plants import load_plant

    name = spec.string("plant")
    plant = load_plant(name)
    if plant.model != model:
        raise spec.error("plant", f"{name} is a {plant.model} plant, not {model}")
    return name, plant


def spec_path(name_or_path: str) -> Path:
    """``config/designs/NAME.yaml`` or a path; ConfigError naming what was looked for."""
    return resolve("designs", name_or_path)


def run_design(name_or_path: str, plots_dir: Path | None = None) -> DesignResult:
    """Load the spec, dispatch on its ``kind`` and run it."""
    path = spec_path(name_or_path)
    spec = load_yaml(path)
    kind = spec.string("kind", choices=tuple(KINDS))
    runner: Callable[[Section, Path | None], DesignResult] = importlib.import_module(KINDS[kind]).run
    if plots_dir is not None:
        Path(plots_dir).mkdir(parents=True, exist_ok=True)
    result = runner(spec, plots_dir)
    result.spec, result.kind = path.stem, kind
    return result


__all__ = ["KINDS", "ConfigError", "DesignResult", "format_value", "run_design", "spec_path", "spec_plant"]
