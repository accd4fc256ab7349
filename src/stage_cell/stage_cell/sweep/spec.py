"""Sweep specs (``config/sweeps/*.yaml``): a base scenario or design, the axes, the figures to collect.

A spec names what it varies (``run``: scenarios; ``design``: design specs, each a name in
``config/`` or a path), its **axes** and the **figures**, dotted paths into the JSON that
``stagecell run --json`` or ``stagecell design --json`` prints. An axis overrides one key of the
base's documents, given as a dotted path (``feedback.bandwidth_hz``; list items by index). A path
may pass through a reference to another config file and continue in it: the short form's
``plant`` (``plant.truth.parameters.k_theta_N_m_per_rad``), a graph's ``plants.<name>.plant`` or
``.coordinates``, a design's ``plant.file``. Axes are

- grids: ``values: [...]``, ``linspace: [start, stop, num]`` or ``logspace: [start, stop, num]``
  (the exponents' base-10 values); several grid axes span their product;
  A grid axis may carry ``labels: [...]``, one distinct string per value, for values that are not
  numbers (a list of parameter names, say): the plots, the table and the ranking name the values
  by their labels;
- Monte Carlo draws: ``distribution`` ``uniform`` (``low``, ``high``), ``normal`` (``mean``, ``std``,
  optional ``low``/``high`` truncation) or ``loguniform`` (``low``, ``high``), with ``relative_to``
  (a path whose base value scales them); all draw axes share ``samples`` and ``seed``, so each draw
  is one joint sample, crossed with the grid.

``ranking: {by: <grid axis>, figure: <figure>, text: [...], why: "..."}`` orders the categories of
the axis ``by`` (its labels, or its values) by the largest value of ``figure`` over each category's
``ok`` points, the most sensitive first (000 Sec. 6.4.4, Fig. 6.7: each parameter the PMSM's
feedforward is designed on, ranked by the speed error it causes). ``text`` is the source's order
and ``why`` says why the two may differ; :func:`stage_cell.sweep.report.ranking` compares them.

Everything is checked before anything runs: unknown paths, empty axes, bad distributions and
figures that are not in the base's JSON name the file and the key (:func:`load_sweep`,
:func:`stage_cell.sweep.points.check_first_points`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from stage_cell.config import ConfigError, Section, load_yaml, resolve

DISTRIBUTIONS = ("uniform", "normal", "loguniform")
TARGETS = ("run", "design")


@dataclass(frozen=True)
class Axis:
    """One overridden key: a grid of ``values``, or draws of ``distribution`` (see the module docstring)."""

    name: str
    key: str
    values: tuple[Any, ...] = ()
    distribution: str = ""
    low: float | None = None
    high: float | None = None
    mean: float | None = None
    std: float | None = None
    relative_to: str = ""
    file_key: str = ""
    #: a grid axis's names of its values (one per value, distinct); empty: the values name themselves
    labels: tuple[str, ...] = ()

    @property
    def is_grid(self) -> bool:
        return not self.distribution

    @property
    def is_categorical(self) -> bool:
        """A grid axis whose values are categories, not numbers: it has labels or a value that is not a number."""
        return self.is_grid and (bool(self.labels) or not all(_is_number(v) for v in self.values))

    def category(self, value: Any) -> Any:
        """The name of grid ``value``: its label, or the value itself (a list or mapping as compact JSON).

        Parameters
        ----------
        value : Any
            One of :attr:`values`.

        Returns
        -------
        Any
            The label if the axis has labels; else a number or string as it is, anything else as JSON.
        """
        if self.labels:
            return self.labels[self.values.index(value)]
        if isinstance(value, str) or _is_number(value):
            return value
        return json.dumps(value, separators=(",", ":"))

    @property
    def categories(self) -> tuple[Any, ...]:
        """The name of every grid value, in the axis's order (:meth:`category`)."""
        return tuple(self.category(v) for v in self.values)


@dataclass(frozen=True)
class Mark:
    """A grid point the spec points out: ``values`` has one value of every grid axis, by axis name."""

    label: str
    values: dict[str, Any]


@dataclass(frozen=True)
class Ranking:
    """Rank the categories of grid axis ``by`` by the largest value of ``figure`` (000 Sec. 6.4.4, Fig. 6.7).

    ``text`` is the source's order of the same categories (empty: none given), ``why`` a free text
    on why the sweep's order may differ from it.
    """

    by: str
    figure: str
    text: tuple[str, ...] = ()
    why: str = ""


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep spec; :func:`stage_cell.sweep.points.points` expands it."""

    name: str
    file: str
    description: str
    target: str  # "run" or "design"
    bases: tuple[str, ...]
    grid: tuple[Axis, ...]
    draws: tuple[Axis, ...]
    samples: int
    seed: int
    figures: dict[str, str]
    fixed: dict[str, Any] = field(default_factory=dict)
    #: boolean figures that mark a point stable (the plots shade where they are false)
    stability: tuple[str, ...] = ()
    #: per base: a label for the plots and tables (default: the base's name)
    labels: dict[str, str] = field(default_factory=dict)
    #: grid points to point out (a seed's table entries): ringed on the maps, listed in the report
    marks: tuple[Mark, ...] = ()
    #: the categories of a grid axis ranked by a figure (``ranking:``); None: no ranking
    ranking: Ranking | None = None

    @property
    def axes(self) -> tuple[Axis, ...]:
        return self.grid + self.draws

    def axis(self, name: str) -> Axis:
        """The axis named ``name`` (KeyError if there is none)."""
        for axis in self.axes:
            if axis.name == name:
                return axis
        raise KeyError(name)


def _grid_values(item: Section) -> tuple[Any, ...]:
    given = [k for k in ("values", "linspace", "logspace") if item.has(k)]
    if len(given) != 1:
        raise item.error("values", f"a grid axis has exactly one of values, linspace, logspace; got {given or 'none'}")
    kind = given[0]
    raw = item.raw(kind)
    if kind == "values":
        if not isinstance(raw, list) or not raw:
            raise item.error(kind, f"expected a non-empty list of values, got {raw!r}")
        for value in raw:
            if isinstance(value, float) and not math.isfinite(value):
                raise item.error(kind, f"values must be finite, got {value!r}")
        return tuple(raw)
    if not (isinstance(raw, list) and len(raw) == 3 and all(_is_number(v) for v in raw[:2])
            and isinstance(raw[2], int) and not isinstance(raw[2], bool)):
        raise item.error(kind, f"expected [start, stop, num] with an integer num, got {raw!r}")
    if raw[2] < 1:
        raise item.error(kind, f"the axis is empty: num = {raw[2]}")
    values = np.linspace(raw[0], raw[1], raw[2]) if kind == "linspace" else np.logspace(raw[0], raw[1], raw[2])
    # rounded to 12 significant digits so that 0.3 + 2 * 0.1 prints and hashes as 0.5
    return tuple(float(f"{v:.12g}") for v in values)


def _is_number(value: object) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _draw_axis(item: Section, name: str, key: str) -> Axis:
    distribution = item.string("distribution", choices=DISTRIBUTIONS)
    relative = item.string("relative_to", "")
    low = high = mean = std = None
    if distribution in ("uniform", "loguniform"):
        low, high = item.number("low"), item.number("high")
        if not low < high:
            raise item.error("high", f"needs low < high, got low {low}, high {high}")
        if distribution == "loguniform" and low <= 0:
            raise item.error("low", f"loguniform needs low > 0, got {low}")
    else:
        mean, std = item.number("mean"), item.number("std", positive=True)
        low = item.number("low") if item.has("low") else None
        high = item.number("high") if item.has("high") else None
        if low is not None and high is not None and not low < high:
            raise item.error("high", f"needs low < high, got low {low}, high {high}")
    return Axis(name, key, (), distribution, low, high, mean, std, relative, item.path)


def _labels(item: Section, values: tuple[Any, ...]) -> tuple[str, ...]:
    """A grid axis's ``labels``: one distinct, non-empty string per value (empty if not given)."""
    if not item.has("labels"):
        return ()
    raw = item.raw("labels")
    if not isinstance(raw, list) or not all(isinstance(v, str) and v for v in raw):
        raise item.error("labels", f"expected a list of non-empty strings, one per value, got {raw!r}")
    if len(raw) != len(values):
        raise item.error("labels", f"{len(raw)} labels for {len(values)} values; give one label per value")
    repeated = sorted({v for v in raw if raw.count(v) > 1})
    if repeated:
        raise item.error("labels", f"labels must be distinct; repeated: {repeated}")
    return tuple(raw)


def _axes(section: Section) -> tuple[list[Axis], list[Axis]]:
    raw = section.raw("axes")
    if not isinstance(raw, list) or not raw:
        raise section.error("axes", "expected a non-empty list of axes")
    grid, draws, names = [], [], set()
    for i, entry in enumerate(raw):
        item = Section(entry, section.file, section.key(f"axes[{i}]"))
        key = item.string("key")
        if not key or any(not part for part in key.split(".")):
            raise item.error("key", f"expected a dotted key path, got {key!r}")
        name = item.string("name", key.rsplit(".", 1)[-1])
        if name in names or name in ("base", "status", "reason", "key", "wall_s"):
            raise item.error("name", f"column name {name!r} is taken; name the axis with name:")
        names.add(name)
        if item.has("distribution"):
            draws.append(_draw_axis(item, name, key))
        else:
            values = _grid_values(item)
            grid.append(Axis(name, key, values, file_key=item.path, labels=_labels(item, values)))
        item.done()
    return grid, draws


def load_sweep(name_or_path: str) -> SweepSpec:
    """Read and check ``config/sweeps/<name>.yaml`` (or a path); ConfigError names the file and key."""
    path = resolve("sweeps", name_or_path)
    root = load_yaml(path)
    description = str(root.raw("description", "")).strip()
    given = [t for t in TARGETS if root.has(t)]
    if len(given) != 1:
        raise root.error("run", f"a sweep names exactly one of run (scenarios) or design (design specs); got "
                                f"{given or 'none'}")
    target = given[0]
    raw = root.raw(target)
    bases = tuple(raw) if isinstance(raw, list) else (raw,)
    if not bases or not all(isinstance(b, str) and b for b in bases) or len(set(bases)) != len(bases):
        raise root.error(target, f"expected a name or a list of distinct names, got {raw!r}")
    for base in bases:
        try:
            resolve("scenarios" if target == "run" else "designs", base)
        except ConfigError as exc:
            raise root.error(target, exc.reason) from None
    grid, draws = _axes(root)
    samples = root.integer("samples", 0, minimum=0)
    if draws and samples < 1:
        raise root.error("samples", "Monte Carlo axes need samples >= 1")
    if samples and not draws:
        raise root.error("samples", "samples without a Monte Carlo axis (one with a distribution)")
    seed = root.integer("seed", 0, minimum=0)
    figures_section = root.section("figures")
    figures = {name: figures_section.string(name) for name in figures_section.keys()}
    if not figures:
        raise root.error("figures", "name at least one figure: column -> dotted path into the JSON result")
    figures_section.done()
    taken = {a.name for a in grid + draws}
    clash = sorted(taken & set(figures))
    if clash:
        raise root.error("figures", f"figure names {clash} are also axis names")
    fixed_section = root.section("fixed", required=False)
    fixed = {key: fixed_section.raw(key) for key in fixed_section.keys()}
    fixed_section.done()
    stability = tuple(root.strings("stability", []))
    unknown = [s for s in stability if s not in figures]
    if unknown:
        raise root.error("stability", f"{unknown} are not figures; figures are {sorted(figures)}")
    labels_section = root.section("labels", required=False)
    labels = {key: labels_section.string(key) for key in labels_section.keys()}
    for key in labels:
        if key not in bases:
            raise labels_section.error(key, f"not a base of the sweep: {list(bases)}")
    labels_section.done()
    marks = _marks(root, grid)
    ranking = _ranking(root, grid, figures)
    root.done()
    return SweepSpec(path.stem, str(root.file), description, target, bases, tuple(grid), tuple(draws), samples,
                     seed, figures, fixed, stability, labels, marks, ranking)


def _ranking(section: Section, grid: list[Axis], figures: dict[str, str]) -> Ranking | None:
    """The spec's ``ranking``: ``by`` a grid axis, ``figure`` a figure, ``text`` the axis's categories in the source's
    order (each once), ``why`` free text."""
    if not section.has("ranking"):
        return None
    item = section.section("ranking")
    by = item.string("by")
    axes = {a.name: a for a in grid}
    if by not in axes:
        raise item.error("by", f"{by!r} is not a grid axis; grid axes are {sorted(axes)}")
    name = item.string("figure")
    if name not in figures:
        raise item.error("figure", f"{name!r} is not a figure; figures are {sorted(figures)}")
    text: tuple[str, ...] = ()
    if item.has("text"):
        categories = [str(c) for c in axes[by].categories]
        raw = item.raw("text")
        if not isinstance(raw, list):
            raise item.error("text", f"expected a list of the categories of axis {by!r}: {categories}; got {raw!r}")
        given = [str(v) for v in raw]
        if sorted(given) != sorted(categories):
            raise item.error("text", f"expected the categories of axis {by!r} in the source's order, each once: "
                                     f"{categories}; got {given}")
        text = tuple(given)
    why = str(item.raw("why", "")).strip()
    item.done()
    return Ranking(by, name, text, why)


def _marks(section: Section, grid: list[Axis]) -> tuple[Mark, ...]:
    raw = section.raw("marks", [])
    if not isinstance(raw, list):
        raise section.error("marks", f"expected a list of {{label, values}}, got {raw!r}")
    marks = []
    for i, entry in enumerate(raw):
        item = Section(entry, section.file, section.key(f"marks[{i}]"))
        label = item.string("label")
        values_section = item.section("values")
        values = {name: values_section.raw(name) for name in values_section.keys()}
        names = [a.name for a in grid]
        if sorted(values) != sorted(names):
            raise item.error("values", f"a mark gives one value of every grid axis {names}, got {sorted(values)}")
        for axis in grid:
            if axis.labels and values[axis.name] in axis.labels and values[axis.name] not in axis.values:
                values[axis.name] = axis.values[axis.labels.index(values[axis.name])]  # a mark may name a label
            if values[axis.name] not in axis.values:
                raise values_section.error(axis.name, f"{values[axis.name]!r} is not on the grid: {list(axis.values)}")
        values_section.done()
        item.done()
        marks.append(Mark(label, values))
    return tuple(marks)


def sweep_path(name_or_path: str) -> Path:
    return resolve("sweeps", name_or_path)
