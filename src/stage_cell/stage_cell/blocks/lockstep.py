"""The plant's side of the generalized lockstep: which controllers answer when, and the input rows.

DESIGN.md "Lockstep, generalized": a plant advances tick ``k`` only when it holds an
input for tick ``k`` from every controller that drives one of its inputs. A controller
with period n answers the measurement of every n-th tick with a block of n input rows.
The plant therefore steps by the greatest common divisor of its controllers' periods,
measures at the start of every step and, at tick ``k``, waits for the controllers whose
period divides ``k``. Both engines use this class, so they measure at the same ticks
(the measurement noise is drawn per measurement) and assemble the same rows.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass


@dataclass(frozen=True)
class Driver:
    """A controller driving plant inputs ``inputs`` (indices) with blocks of ``period_ticks`` rows."""

    name: str
    period_ticks: int
    inputs: tuple[int, ...]


class InputAssembler:
    """The input rows of one plant from the blocks of the controllers that drive it.

    Every plant input must be driven by exactly one controller (python-control's
    ``interconnect`` rejects doubly driven signals the same way); a ``ValueError`` names
    the input otherwise.
    """

    def __init__(self, input_names: Sequence[str], drivers: Sequence[Driver], plant: str = "plant") -> None:
        self.input_names = tuple(input_names)
        self.drivers = tuple(drivers)
        owner: dict[int, str] = {}
        for driver in self.drivers:
            if driver.period_ticks < 1:
                raise ValueError(f"{driver.name}: period must be at least one tick, got {driver.period_ticks}")
            for i in driver.inputs:
                if i in owner:
                    raise ValueError(f"input {self.input_names[i]!r} of {plant} is driven by both {owner[i]} "
                                     f"and {driver.name}")
                owner[i] = driver.name
        undriven = [name for i, name in enumerate(self.input_names) if i not in owner]
        if undriven:
            raise ValueError(f"inputs {undriven} of {plant} are driven by no controller")
        self.step_ticks = math.gcd(*(d.period_ticks for d in self.drivers))
        n = len(self.input_names)
        #: one controller driving every input in order: its blocks are the plant's input rows as they are
        self.passthrough = len(self.drivers) == 1 and self.drivers[0].inputs == tuple(range(n))
        self._blocks: list[tuple[int, list]] = [(-1, []) for _ in self.drivers]

    def due(self, tick: int) -> list[int]:
        """Indices of the drivers whose next block starts at ``tick``."""
        return [j for j, d in enumerate(self.drivers) if tick % d.period_ticks == 0]

    def set_block(self, driver: int, tick: int, rows: Sequence[Sequence[float]]) -> None:
        """Driver ``driver``'s rows for ticks ``tick .. tick + period - 1`` (its driven inputs, in order)."""
        d = self.drivers[driver]
        if len(rows) != d.period_ticks or len(rows[0]) != len(d.inputs):
            raise ValueError(f"{d.name} at tick {tick}: expected {d.period_ticks} rows of {len(d.inputs)} inputs")
        self._blocks[driver] = (tick, rows)

    def block_of(self, driver: int) -> list:
        """Driver ``driver``'s rows last set (:meth:`set_block`): what its input topic carries."""
        return self._blocks[driver][1]

    def rows(self, tick: int) -> list[tuple[float, ...]]:
        """The plant's input rows for ticks ``tick .. tick + step_ticks - 1``."""
        if self.passthrough:
            first, rows = self._blocks[0]
            if first == tick and len(rows) == self.step_ticks:
                return rows if isinstance(rows[0], tuple) else [tuple(r) for r in rows]
            offset = tick - first
            return [tuple(r) for r in rows[offset:offset + self.step_ticks]]
        out = [[0.0] * len(self.input_names) for _ in range(self.step_ticks)]
        for driver, (first, rows) in zip(self.drivers, self._blocks, strict=True):
            offset = tick - first
            if first < 0 or offset < 0 or offset + self.step_ticks > len(rows):
                raise ValueError(f"{driver.name} holds no input for ticks {tick} .. {tick + self.step_ticks - 1}")
            for j in range(self.step_ticks):
                row = rows[offset + j]
                target = out[j]
                for value, i in zip(row, driver.inputs, strict=True):
                    target[i] = value
        return [tuple(r) for r in out]
