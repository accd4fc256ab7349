"""The points of a sweep: resolved documents with one value per axis, each keyed by its hash.

A point travels to a worker as documents, not paths: the base scenario (or design spec) with
every config file it references inlined (``{"$ref": "plants/gantry_stage", "$doc": {...}}``), the
axis values written into them. :func:`materialize` writes them back to files in a folder of the
worker's, so the worker needs the package but none of the submitting machine's config files.
The point's key is a hash of its resolved documents: equal documents are the same point, on any
machine, which is what ``--resume`` relies on.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from stage_cell.config import ConfigError, resolve
from stage_cell.sweep.spec import Axis, SweepSpec

REF, DOC = "$ref", "$doc"
#: where a document names another config file: (path pattern, config kind); "*" matches any key
REFERENCES = {
    "scenarios": ((("plant",), "plants"), (("plants", "*", "plant"), "plants"),
                  (("plants", "*", "coordinates"), "coordinates")),
    "designs": ((("plant", "file"), "plants"), (("simulations", "*"), "scenarios")),
    "plants": (),
    "coordinates": (),
}


def resolved_document(kind: str, name_or_path: str) -> dict:
    """The document of ``config/<kind>/<name>.yaml`` with every file it references inlined."""
    path = resolve(kind, name_or_path)
    data = yaml.safe_load(path.read_text()) or {}
    for pattern, ref_kind in REFERENCES[kind]:
        for parent, key in _matches(data, pattern):
            value = parent[key]
            if isinstance(value, str):
                parent[key] = {REF: f"{ref_kind}/{Path(value).stem}", DOC: resolved_document(ref_kind, value)}
    return data


def _matches(data: object, pattern: tuple[str, ...]) -> Iterator[tuple[Any, Any]]:
    """``(container, key)`` of every place ``pattern`` reaches in ``data``."""
    if not pattern:
        return
    head, rest = pattern[0], pattern[1:]
    if isinstance(data, dict):
        keys = list(data) if head == "*" else [head] if head in data else []
    elif isinstance(data, list) and head == "*":
        keys = list(range(len(data)))
    else:
        keys = []
    for key in keys:
        if rest:
            yield from _matches(data[key], rest)
        else:
            yield data, key


def _step(node: object, part: str, where: str) -> tuple[Any, Any]:
    if isinstance(node, dict) and REF in node:
        node = node[DOC]
    if isinstance(node, list):
        if not part.isdigit() or int(part) >= len(node):
            raise KeyError(f"{where}: {part!r} is not an index of a list of {len(node)}")
        return node, int(part)
    if not isinstance(node, dict):
        raise KeyError(f"{where}: {part!r} goes into a {type(node).__name__}, not a mapping")
    return node, part


def lookup(document: dict, key: str) -> Any:
    """The value at dotted ``key`` (through inlined files); KeyError names the first missing part."""
    node: Any = document
    walked = []
    for part in key.split("."):
        container, index = _step(node, part, ".".join(walked) or "the document")
        if isinstance(container, dict) and index not in container:
            raise KeyError(f"{'.'.join(walked) or 'the document'} has no {part!r}")
        node = container[index]
        walked.append(part)
    if isinstance(node, dict) and REF in node:
        return node[DOC]
    return node


def assign(document: dict, key: str, value: Any) -> None:
    """Set dotted ``key`` to ``value``; every part but the last must exist (the loaders check the last)."""
    parts = key.split(".")
    node: Any = document
    walked: list[str] = []
    for part in parts[:-1]:
        container, index = _step(node, part, ".".join(walked) or "the document")
        if isinstance(container, dict) and index not in container:
            raise KeyError(f"{'.'.join(walked) or 'the document'} has no {part!r}")
        node = container[index]
        walked.append(part)
    container, index = _step(node, parts[-1], ".".join(walked) or "the document")
    container[index] = _plain(value)


def _plain(value: Any) -> Any:
    """numpy scalars as Python numbers: documents are YAML and JSON."""
    if isinstance(value, np.generic):
        return value.item()
    return value


def point_key(document: dict) -> str:
    """The hash of a resolved document (sorted JSON): the identity of a point."""
    text = json.dumps(document, sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


@dataclass(frozen=True)
class Point:
    """One run or design: its axis values, its resolved documents and their key."""

    index: int
    base: str
    values: dict[str, Any]
    document: dict
    key: str


def _draw(rng: np.random.Generator, axis: Axis) -> float:
    if axis.distribution == "uniform":
        return float(rng.uniform(axis.low, axis.high))
    if axis.distribution == "loguniform":
        return float(math.exp(rng.uniform(math.log(axis.low), math.log(axis.high))))
    for _ in range(10000):  # a truncated normal by rejection
        value = float(rng.normal(axis.mean, axis.std))
        if (axis.low is None or value >= axis.low) and (axis.high is None or value <= axis.high):
            return value
    raise ValueError(f"axis {axis.name}: no draw of normal({axis.mean}, {axis.std}) inside [{axis.low}, {axis.high}] "
                     "in 10000 tries")


def draws(spec: SweepSpec) -> list[dict[str, float]]:
    """The Monte Carlo samples: ``samples`` joint draws of every draw axis from ``seed`` (same for every base)."""
    if not spec.draws:
        return [{}]
    rng = np.random.default_rng(spec.seed)
    return [{axis.name: _draw(rng, axis) for axis in spec.draws} for _ in range(spec.samples)]


def points(spec: SweepSpec) -> list[Point]:
    """Every point of ``spec``: bases x grid product x draws, in that order; ConfigError for a bad key path."""
    kind = "scenarios" if spec.target == "run" else "designs"
    samples = draws(spec)
    result = []
    for base in spec.bases:
        template = resolved_document(kind, base)
        for key, value in spec.fixed.items():
            _assign_checked(spec, template, key, value, f"fixed.{key}")
        relative = {a.name: _relative_base(spec, template, a) for a in spec.draws if a.relative_to}
        for grid_values in itertools.product(*(a.values for a in spec.grid)):
            for sample in samples:
                document = copy.deepcopy(template)
                values: dict[str, Any] = {}
                for axis, value in zip(spec.grid, grid_values, strict=True):
                    values[axis.name] = value
                for axis in spec.draws:
                    factor = sample[axis.name]
                    values[axis.name] = factor * relative[axis.name] if axis.relative_to else factor
                for axis in spec.axes:
                    _assign_checked(spec, document, axis.key, values[axis.name], f"{axis.file_key}.key")
                result.append(Point(len(result), base, values, document, point_key(document)))
    return result


def _assign_checked(spec: SweepSpec, document: dict, key: str, value: Any, where: str) -> None:
    try:
        assign(document, key, value)
    except KeyError as exc:
        raise ConfigError(spec.file, where, f"{key}: {exc.args[0]}") from None


def _relative_base(spec: SweepSpec, document: dict, axis: Axis) -> float:
    try:
        value = lookup(document, axis.relative_to)
    except KeyError as exc:
        raise ConfigError(spec.file, f"{axis.file_key}.relative_to", f"{axis.relative_to}: {exc.args[0]}") from None
    if isinstance(value, bool) or not isinstance(value, int | float) or not math.isfinite(value):
        raise ConfigError(spec.file, f"{axis.file_key}.relative_to", f"{axis.relative_to} is {value!r}, not a number")
    return float(value)


def materialize(document: dict, kind: str, name: str, directory: Path) -> Path:
    """Write ``document`` and the files it inlines under ``directory``; the main file's path.

    Each file keeps its name (``<directory>/<kind>/<name>.yaml``), so the scenario, plant and
    design names the results carry are the originals'.
    """
    document = copy.deepcopy(document)

    def extract(node: Any) -> Any:
        if isinstance(node, dict):
            if REF in node:
                ref_kind, ref_name = node[REF].split("/", 1)
                return str(materialize(node[DOC], ref_kind, ref_name, directory))
            return {k: extract(v) for k, v in node.items()}
        if isinstance(node, list):
            return [extract(v) for v in node]
        return node

    document = extract(document)
    path = directory / kind / f"{name}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(yaml.safe_dump(document, sort_keys=False))
    return path


def figure(result: dict, path: str) -> Any:
    """The value at dotted ``path`` in a JSON result; KeyError names the missing part."""
    node: Any = result
    walked = []
    for part in path.split("."):
        if isinstance(node, list) and part.isdigit() and int(part) < len(node):
            node = node[int(part)]
        elif isinstance(node, dict) and part in node:
            node = node[part]
        else:
            raise KeyError(f"{path}: {'.'.join(walked) or 'the result'} has no {part!r}")
        walked.append(part)
    return node
