"""A stop is a tick: the launcher and the plants of a running cell agree on one, through the run folder.

A Ctrl-C (or SIGTERM) of the launcher used to stop every process where it stood: the plants at
different ticks, each with the tail of its last log block unpublished, and the bag ended wherever the
truth did. Now the launcher asks for a stop and the cell chooses one tick that every plant runs to:

1. The launcher writes ``request`` into the cell's stop folder (``RUN/stop``; who asked, ``user``).
2. Each plant looks for it after each of its log blocks (a ``stat``, a few times a second of wall time at
   real time). A plant that finds it writes ``<plant>.held``: the tick it holds at (every tick below it
   simulated and published) and its step in ticks, and waits.
3. When every plant holds (or has finished), the launcher writes ``decision``: the stop tick, the first
   multiple of every plant's step at or after the largest held tick.
4. Each plant runs to the stop tick and ends as at the end of a scenario (its last block published,
   ``DONE ... stop=user``); the recorder, which reads the decision as well, says ``COMPLETE`` once every
   topic holds samples up to it, records the stop tick in the bag's metadata, and the launcher stops
   the processes.

Files, not topics: the launcher's other handshakes with its processes (``READY``, ``DONE``, ``COMPLETE``)
are lines in their logs, a plant then needs no subscription polled at every tick, and a file is there
for a node that looks late. Each file is written whole (a temporary file renamed over it).
This module does not import rclpy.
"""

from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

REQUEST = "request"
DECISION = "decision"
HELD_SUFFIX = ".held"


def _write(path: Path, document: dict) -> None:
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(document))
    os.replace(tmp, path)


def _read(path: Path) -> dict | None:
    try:
        return json.loads(path.read_text())
    except (FileNotFoundError, json.JSONDecodeError):  # not there, or (never, with rename) half written
        return None


@dataclass(frozen=True)
class Held:
    """A plant holding for the stop: every tick below ``tick`` simulated; it steps by ``step_ticks``."""

    plant: str
    tick: int
    step_ticks: int


def stop_tick(held: list[Held]) -> int:
    """The tick every plant can stop at: the first multiple of every plant's step at or after the largest held tick.

    >>> stop_tick([Held("a", 1024, 1), Held("b", 1000, 4)])
    1024
    >>> stop_tick([Held("a", 1021, 1), Held("b", 1000, 4)])
    1024
    """
    if not held:
        raise ValueError("no plant holds: there is no stop tick to choose")
    step = math.lcm(*(h.step_ticks for h in held))
    latest = max(h.tick for h in held)
    return -(-latest // step) * step


@dataclass(frozen=True)
class StopFolder:
    """The stop folder of one run (``RUN/stop``): what the launcher and the plants write there."""

    path: Path

    # -- the launcher ---------------------------------------------------------------------------------
    def request(self, by: str = "user") -> None:
        """Ask every plant to hold (step 1)."""
        self.path.mkdir(parents=True, exist_ok=True)
        _write(self.path / REQUEST, {"by": by})

    def held(self) -> dict[str, Held]:
        """The plants that hold so far, by name (step 2)."""
        found: dict[str, Held] = {}
        for file in sorted(self.path.glob(f"*{HELD_SUFFIX}")):
            document = _read(file)
            if document is not None:
                found[document["plant"]] = Held(document["plant"], int(document["tick"]), int(document["step_ticks"]))
        return found

    def decide(self, tick: int, by: str = "user") -> None:
        """The stop tick (step 3)."""
        _write(self.path / DECISION, {"tick": int(tick), "by": by})

    # -- the plants and the recorder ------------------------------------------------------------------
    def requested(self) -> bool:
        """Whether a stop was asked for (a ``stat``)."""
        return (self.path / REQUEST).exists()

    def hold(self, plant: str, tick: int, step_ticks: int) -> None:
        """This plant holds at ``tick`` (step 2)."""
        _write(self.path / f"{plant}{HELD_SUFFIX}", {"plant": plant, "tick": int(tick), "step_ticks": int(step_ticks)})

    def decision(self) -> tuple[int, str] | None:
        """``(stop tick, who asked)`` once decided (step 3), else None."""
        document = _read(self.path / DECISION)
        return None if document is None else (int(document["tick"]), str(document.get("by", "user")))
