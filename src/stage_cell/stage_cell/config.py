"""Strict YAML configuration: every key known, every error naming the file and key.

``config/plants/*.yaml`` and ``config/scenarios/*.yaml`` are read through
:class:`Section`, which hands out values by key and, when a section has been
read, rejects whatever keys nobody asked for (a misspelt ``T_y_s`` must not be
silently ignored). Periods are parsed exactly (``"1/6000"`` is a
:class:`~fractions.Fraction`), so "is T_y a multiple of T_u" is decided in
integers, never by comparing floats.
"""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path
from typing import Any

import yaml

REPO_ROOT = Path(__file__).resolve().parents[3]


def _config_dir() -> Path:
    """The repository's ``config/`` (a source tree, the editable install); an installed package's (colcon's install
    space: ``<prefix>/share/stage_cell/config``, which setup.py installs) when there is no source tree."""
    source = REPO_ROOT / "config"
    installed = Path(__file__).resolve().parents[4] / "share" / "stage_cell" / "config"
    return source if source.is_dir() or not installed.is_dir() else installed


CONFIG_DIR = _config_dir()


class ConfigError(ValueError):
    """A configuration problem, with the file and the dotted key path it concerns."""

    def __init__(self, file: str | Path, key: str, reason: str) -> None:
        self.file, self.key, self.reason = str(file), key, reason
        where = f"{file}: {key}" if key else str(file)
        super().__init__(f"{where}: {reason}")


class Section:
    """A mapping read key by key; :meth:`done` rejects keys that were never read."""

    def __init__(self, data: Any, file: str | Path, path: str = "") -> None:
        if data is None:
            data = {}
        if not isinstance(data, dict):
            raise ConfigError(file, path, f"expected a mapping, got {type(data).__name__}")
        self.data: dict[str, Any] = data
        self.file = file
        self.path = path
        self._read: set[str] = set()

    def key(self, name: str) -> str:
        return f"{self.path}.{name}" if self.path else name

    def error(self, name: str, reason: str) -> ConfigError:
        return ConfigError(self.file, self.key(name), reason)

    def has(self, name: str) -> bool:
        return name in self.data

    def raw(self, name: str, default: Any = ..., ) -> Any:
        self._read.add(name)
        if name not in self.data:
            if default is ...:
                raise self.error(name, "required key is missing")
            return default
        return self.data[name]

    def section(self, name: str, required: bool = True) -> Section:
        value = self.raw(name, ... if required else None)
        return Section(value, self.file, self.key(name))

    def string(self, name: str, default: Any = ..., choices: tuple[str, ...] | None = None) -> str:
        value = self.raw(name, default)
        if not isinstance(value, str):
            raise self.error(name, f"expected a string, got {value!r}")
        if choices is not None and value not in choices:
            raise self.error(name, f"{value!r} is not one of {list(choices)}")
        return value

    def number(self, name: str, default: Any = ..., positive: bool = False, minimum: float | None = None) -> float:
        value = self.raw(name, default)
        number = to_number(value)
        if number is None or not math.isfinite(number):
            raise self.error(name, f"expected a finite number, got {value!r}")
        if positive and not number > 0:
            raise self.error(name, f"must be positive, got {value!r}")
        if minimum is not None and number < minimum:
            raise self.error(name, f"must be >= {minimum}, got {value!r}")
        return float(number)

    def exact(self, name: str, default: Any = ...) -> Fraction:
        """A positive period or time, exactly: ``"1/6000"``, ``0.0002`` or ``2e-4``."""
        value = self.raw(name, default)
        try:
            fraction = Fraction(str(value).strip()) if not isinstance(value, bool) else None
        except (ValueError, ZeroDivisionError):
            fraction = None
        if fraction is None or fraction <= 0:
            raise self.error(name, f"expected a positive number of seconds such as 0.0002 or '1/6000', got {value!r}")
        return fraction

    def integer(self, name: str, default: Any = ..., minimum: int | None = None) -> int:
        value = self.raw(name, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(name, f"expected an integer, got {value!r}")
        if minimum is not None and value < minimum:
            raise self.error(name, f"must be >= {minimum}, got {value}")
        return value

    def boolean(self, name: str, default: Any = ...) -> bool:
        value = self.raw(name, default)
        if not isinstance(value, bool):
            raise self.error(name, f"expected true or false, got {value!r}")
        return value

    def numbers(self, name: str, default: Any = ...) -> list[float]:
        value = self.raw(name, default)
        if not isinstance(value, list) or not value:
            raise self.error(name, f"expected a non-empty list of numbers, got {value!r}")
        out = []
        for i, item in enumerate(value):
            number = to_number(item)
            if number is None or not math.isfinite(number):
                raise ConfigError(self.file, f"{self.key(name)}[{i}]", f"expected a finite number, got {item!r}")
            out.append(float(number))
        return out

    def strings(self, name: str, default: Any = ...) -> list[str]:
        value = self.raw(name, default)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.error(name, f"expected a list of strings, got {value!r}")
        return list(value)

    def number_map(self, name: str, default: Any = ...) -> dict[str, float]:
        sub = self.section(name, required=default is ...) if default is ... or self.has(name) else None
        if sub is None:
            self._read.add(name)
            return dict(default)
        return {key: sub.number(key) for key in list(sub.data)}

    def keys(self) -> list[str]:
        return list(self.data)

    def done(self) -> None:
        unknown = [k for k in self.data if k not in self._read]
        if unknown:
            expected = sorted(self._read)
            raise ConfigError(
                self.file, self.key(unknown[0]),
                f"unknown key{'s' if len(unknown) > 1 else ''} {unknown}; expected one of {expected}",
            )


def to_number(value: Any) -> float | None:
    """A YAML scalar as a float: numbers, and strings such as ``"1/6000"`` or ``"2e-4"``."""
    if isinstance(value, bool):
        return None
    if isinstance(value, int | float):
        return float(value)
    if isinstance(value, str):
        try:
            return float(Fraction(value.strip()))
        except (ValueError, ZeroDivisionError):
            try:
                return float(value)
            except ValueError:
                return None
    return None


def load_yaml(path: Path) -> Section:
    try:
        text = path.read_text()
    except OSError as exc:
        raise ConfigError(path, "", f"cannot read: {exc.strerror}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigError(path, "", f"not valid YAML: {exc}") from None
    return Section(data, _display(path))


def _display(path: Path) -> str:
    try:
        return str(path.resolve().relative_to(REPO_ROOT))
    except ValueError:
        return str(path)


def source_path(display: str) -> Path:
    """The absolute path of a file named as :func:`_display` names it (relative to the repository inside it), for
    a process that may run in another working directory (the cell's nodes)."""
    path = Path(display)
    if path.is_absolute():
        return path
    inside = REPO_ROOT / path
    return inside if inside.exists() else path.resolve()


def resolve(kind: str, name_or_path: str) -> Path:
    """``config/<kind>/<name>.yaml`` for a bare name, else the given path."""
    candidate = Path(name_or_path)
    if candidate.suffix in (".yaml", ".yml") or "/" in name_or_path:
        if not candidate.exists():
            raise ConfigError(name_or_path, "", "file not found")
        return candidate
    path = CONFIG_DIR / kind / f"{name_or_path}.yaml"
    if not path.exists():
        available = ", ".join(available_names(kind)) or "none"
        raise ConfigError(
            _display(path), "", f"no {kind[:-1]} named {name_or_path!r}; available: {available}"
        )
    return path


def available_names(kind: str) -> list[str]:
    return sorted(p.stem for p in (CONFIG_DIR / kind).glob("*.yaml"))


def ticks_of(section: Section, name: str, period: Fraction, tick: Fraction, what: str = "") -> int:
    """``period / tick`` as an integer, or a ConfigError saying it is not a multiple."""
    ratio = period / tick
    if ratio.denominator != 1:
        # Accept float spellings that are a multiple to 1e-9 (e.g. 0.0006666666666666666).
        nearest = round(ratio)
        if nearest >= 1 and abs(float(ratio) - nearest) <= 1e-9 * nearest:
            return int(nearest)
        raise section.error(
            name, f"{what or name} = {float(period)!r} s is not an integer multiple of T_u = {float(tick)!r} s "
            f"(ratio {float(ratio):.6g})",
        )
    return int(ratio)
