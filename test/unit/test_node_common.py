"""Message helpers of the nodes: exact stamps and the reusable SampleBlock writer (no ROS graph needed)."""

from __future__ import annotations

from fractions import Fraction

import numpy as np
import pytest

from stage_cell.nodes.common import BlockWriter, make_block, stamp_ns, stamp_of


@pytest.mark.parametrize("tick_s", [Fraction(1, 3000), Fraction(1, 6000), Fraction(1, 5000), Fraction(1, 2000),
                                    Fraction(3, 7000), Fraction(1, 2_000_000_000)])
def test_stamp_is_the_exact_tick_time_rounded_like_round_fraction(tick_s: Fraction) -> None:
    """Integer arithmetic gives ``round(tick * T_u * 1e9)`` (half to even) for every tick."""
    for tick in [*range(0, 5000), 10**7 + 1, 10**9 + 3, 2**40 + 5]:
        assert stamp_ns(tick, tick_s) == round(tick * tick_s * 1_000_000_000), tick
    sec, nanosec = stamp_of(10**7 + 1, tick_s)
    assert sec * 1_000_000_000 + nanosec == stamp_ns(10**7 + 1, tick_s) and 0 <= nanosec < 1_000_000_000


def test_block_writer_fills_the_message_make_block_builds() -> None:
    """Every field equal, also after the writer's message was reused for another tick."""
    tick_s = Fraction(1, 3000)
    writer = BlockWriter(("u.f_x", "u.tau_y"), 1, tick_s)
    writer.block(3, (9.0, 9.0, 9.0, 9.0))
    for tick, rows in ((7, [(1.5, -2.25)]), (123457, [(0.1, 0.2), (0.3, 0.4)])):
        reused = writer.block(tick, [v for row in rows for v in row])
        built = make_block(tick, 1, ("u.f_x", "u.tau_y"), rows, tick_s)
        assert reused == built
        assert list(reused.data) == [v for row in rows for v in row] and reused.num_samples == len(rows)


def test_make_block_of_an_array_is_the_block_of_its_rows_sample_major() -> None:
    """An ndarray (C or Fortran order, a strided view, integers) gives the message its rows as lists give, bit for
    bit (NaN, -0.0 and the extremes included); an empty array gives no data."""
    from rclpy.serialization import serialize_message

    tick_s = Fraction(1, 5000)
    rows = np.array([[1.5, -0.0, np.nan], [np.inf, 5e-324, -1.7976931348623157e308]])
    names = ("y.a", "y.b", "y.c")
    as_lists = serialize_message(make_block(11, 2, names, [list(r) for r in rows], tick_s))
    wide = np.zeros((2, 6))
    wide[:, ::2] = rows
    for variant in (rows, np.asfortranarray(rows), wide[:, ::2]):
        assert serialize_message(make_block(11, 2, names, variant, tick_s)) == as_lists
    integers = np.array([[1, -2, 3]])
    assert list(make_block(0, 1, names, integers, tick_s).data) == [1.0, -2.0, 3.0]
    empty = make_block(0, 1, names, np.zeros((0, 3)), tick_s)
    assert empty.num_samples == 0 and len(empty.data) == 0
