"""What a live cell shows while it runs: its pace, the lag between its plants, the moves queued (issue 26).

``stagecell launch --interactive`` paces the plants at a real-time factor, but a cell that cannot keep it
runs slower, and then a move of 0.4 s takes a second of wall time. :class:`LiveStatus` listens to every
plant's clock topic and the trajectory generators' move logs (on the launcher's own rclpy node) and
reads the CPU time of the cell's processes from ``/proc``; every ``period_s`` it gives one status line,
and once, when the cell runs below 0.9 of the pace asked for over a window of ``window_s``, a warning
that says by how much, what that does to a move, and which process bounds the cell when one uses most
of a core.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from stage_cell.launch.process_group import process_cpu_seconds

if TYPE_CHECKING:
    from stage_cell.engine.ros import CellClient
    from stage_cell.scenario import Scenario

#: Below this fraction of the pace asked for, the cell is said to be behind.
BEHIND = 0.9
#: A process using this fraction of a core or more bounds the cell (it cannot go faster).
BOUND_CPU = 0.9


@dataclass
class _Sample:
    wall_s: float
    sim_s: float
    cpu_s: dict[int, float]


@dataclass
class LiveStatus:
    """The status of a running cell, from its clocks, move logs and processes (see the module docstring).

    ``processes``: pid -> the labels of the nodes it holds (``Cell.pids`` grouped); ``asked_rtf``: the pace
    the plants were asked for (0: as fast as possible, never "behind").
    """

    client: CellClient
    scenario: Scenario
    asked_rtf: float
    processes: Mapping[int, list[str]]
    period_s: float = 5.0
    window_s: float = 3.0
    ticks: dict[str, int] = field(default_factory=dict)  # plant -> latest tick on its clock topic
    move_ends: list[int] = field(default_factory=list)  # end ticks of the accepted moves
    warned: bool = False
    _samples: deque = field(default_factory=lambda: deque(maxlen=512))
    _next_line_s: float = 0.0

    def __post_init__(self) -> None:
        from rosgraph_msgs.msg import Clock
        from stage_interfaces.msg import MoveRecord

        from stage_cell.engine.ros import move_log_topics
        from stage_cell.nodes.common import reliable_qos

        tick_ns = float(self.scenario.tick_s) * 1e9
        node = self.client.node
        for plant in self.scenario.plants:
            self.ticks[plant] = 0

            def on_clock(msg: Clock, plant: str = plant) -> None:
                tick = round((msg.clock.sec * 1_000_000_000 + msg.clock.nanosec) / tick_ns)
                self.ticks[plant] = max(self.ticks[plant], tick)

            node.create_subscription(Clock, self.scenario.clock_topics(plant)[0], on_clock, 10)
        for topic in move_log_topics(self.scenario):
            node.create_subscription(MoveRecord, topic, lambda msg: self.move_ends.append(int(msg.end_tick)),
                                     reliable_qos())
        self._next_line_s = time.monotonic() + self.period_s

    # -- figures ---------------------------------------------------------------------------------------
    def sim_s(self) -> float:
        """Simulated time of the slowest plant (s)."""
        return min(self.ticks.values()) * float(self.scenario.tick_s)

    def lag_ticks(self) -> int:
        return max(self.ticks.values()) - min(self.ticks.values())

    def moves_queued(self) -> int:
        """Accepted moves that have not ended yet (by the slowest plant's clock)."""
        now = min(self.ticks.values())
        return sum(1 for end in self.move_ends if end > now)

    def sample(self) -> None:
        """Take the figures now (call a few times a second)."""
        self._samples.append(_Sample(time.monotonic(), self.sim_s(),
                                     {pid: process_cpu_seconds(pid) or 0.0 for pid in self.processes}))

    def window(self) -> tuple[_Sample, _Sample] | None:
        """The oldest sample within ``window_s`` of the newest, and the newest (None before a window)."""
        if len(self._samples) < 2:
            return None
        last = self._samples[-1]
        first = next((s for s in self._samples if last.wall_s - s.wall_s <= self.window_s), last)
        if last.wall_s - first.wall_s < 0.5 * self.window_s or last.sim_s == first.sim_s == 0.0:
            return None
        return first, last

    def achieved_rtf(self) -> float | None:
        span = self.window()
        if span is None:
            return None
        first, last = span
        return (last.sim_s - first.sim_s) / (last.wall_s - first.wall_s)

    def bottleneck(self) -> tuple[int, float] | None:
        """The process with the most CPU over the window, if it uses at least :data:`BOUND_CPU` of a core."""
        span = self.window()
        if span is None or not self.processes:
            return None
        first, last = span
        wall = last.wall_s - first.wall_s
        use = {pid: (last.cpu_s[pid] - first.cpu_s[pid]) / wall for pid in self.processes}
        pid = max(use, key=use.__getitem__)
        return (pid, use[pid]) if use[pid] >= BOUND_CPU else None

    # -- what is printed -------------------------------------------------------------------------------
    def status_line(self) -> str:
        rtf = self.achieved_rtf()
        pace = "pace not measured yet" if rtf is None else f"{rtf:.2f} x real time"
        asked = f" (asked {self.asked_rtf:g})" if self.asked_rtf > 0 else " (as fast as it can)"
        plants = ""
        if len(self.ticks) > 1:
            plants = ", plants " + ", ".join(f"{p} {t}" for p, t in self.ticks.items()) + \
                f" (lag {self.lag_ticks()} ticks)"
        return (f"status: t = {self.sim_s():.2f} s simulated, {pace}{asked}{plants}, "
                f"{self.moves_queued()} move(s) queued")

    def behind_warning(self) -> str | None:
        """The warning, once, when the cell runs below :data:`BEHIND` of the pace asked for."""
        if self.warned or self.asked_rtf <= 0:
            return None
        rtf = self.achieved_rtf()
        if rtf is None or rtf >= BEHIND * self.asked_rtf or rtf <= 0:
            return None
        self.warned = True
        text = (f"warning: the cell runs at {rtf:.2f} x real time, below the {self.asked_rtf:g} x asked for: "
                f"moves take {self.asked_rtf / rtf:.1f} x their duration in wall time")
        bound = self.bottleneck()
        if bound is not None:
            pid, use = bound
            text += (f"; process {pid} ({', '.join(self.processes[pid])}) uses {use:.0%} of a core and bounds "
                     "the cell")
        return text

    def poll(self) -> list[tuple[str, bool]]:
        """Sample, and what to print now: ``(line, is_warning)``; a status line every ``period_s`` (0: none)."""
        self.sample()
        out: list[tuple[str, bool]] = []
        warning = self.behind_warning()
        if warning:
            out.append((warning, True))
        if self.period_s > 0 and time.monotonic() >= self._next_line_s:
            self._next_line_s += self.period_s
            out.append((self.status_line(), False))
        return out
