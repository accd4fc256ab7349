"""The JSON form of every ``--json`` output: infinities as strings, numpy values as plain numbers."""

from __future__ import annotations

import math
from pathlib import Path


def jsonable(value: object, nan: object = None) -> object:
    """``value`` made JSON-safe.

    Infinities become the strings ``"inf"`` / ``"-inf"`` (the issue's form for an infinite
    margin), NaN becomes ``nan`` (``None``, i.e. null, unless the caller says otherwise),
    numpy scalars and arrays become Python numbers and lists, paths become strings;
    dicts, lists and tuples are converted item by item.
    """
    if isinstance(value, dict):
        return {str(k): jsonable(v, nan) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v, nan) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return value
    if hasattr(value, "tolist") and not isinstance(value, int | float):  # numpy scalars and arrays
        value = value.tolist()
        if isinstance(value, list):
            return [jsonable(v, nan) for v in value]
    if isinstance(value, float):
        if math.isnan(value):
            return nan
        if math.isinf(value):
            return "inf" if value > 0 else "-inf"
    if isinstance(value, Path):
        return str(value)
    return value
