"""The live view's options on the command line (``--live``, ``--live-rate``): the launcher's side of
:mod:`stage_cell.nodes.live_view`, which serves the cell's signals over the Foxglove WebSocket protocol."""

from __future__ import annotations

import argparse
import math

#: The live view's samples per second of simulated time on each channel (:mod:`stage_cell.nodes.live_view`), and
#: the most it may be asked for: a plot of more than 1 kHz of a stage's signals shows nothing more.
LIVE_RATE_HZ = 200.0
MAX_LIVE_RATE_HZ = 1000.0


def add_live_view_argument(parser: argparse.ArgumentParser) -> None:
    """``--live [PORT]`` and ``--live-rate HZ``: the cell's signals over the Foxglove WebSocket protocol."""
    parser.add_argument(
        "--live", nargs="?", type=int, const=8765, default=None, metavar="PORT",
        help="ros: serve each plant's true outputs, reference, error and inputs, and the moves, live over the "
             "Foxglove WebSocket protocol on PORT (default 8765; 0: any free port), on localhost unless --network; "
             "the URL to open in Foxglove (Open connection, Foxglove WebSocket) is printed once the cell is ready")
    parser.add_argument(
        "--live-rate", type=float, default=LIVE_RATE_HZ, metavar="HZ",
        help=f"ros --live: samples per second of simulated time on each channel (default {LIVE_RATE_HZ:g}, at most "
             f"{MAX_LIVE_RATE_HZ:g})")


def live_view_option_error(args: argparse.Namespace) -> str | None:
    """What is wrong with ``--live``/``--live-rate``, if anything."""
    port, rate = getattr(args, "live", None), getattr(args, "live_rate", LIVE_RATE_HZ)
    if port is not None and not 0 <= port <= 65535:
        return f"--live: port {port} is not in 0..65535"
    if not (math.isfinite(rate) and 0 < rate <= MAX_LIVE_RATE_HZ):
        return f"--live-rate: {rate} is not in (0, {MAX_LIVE_RATE_HZ:g}] samples per second of simulated time"
    return None

