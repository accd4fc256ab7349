"""The registry of block kinds: every kind of the cell, one module each.

A kind (:class:`~stage_cell.kinds.base.BlockKind`) is a typed spec parsed from YAML, a
builder and a block; the engines and the launcher look kinds up here and never name
one. Adding a kind is one module in this package plus one line below (the model is
ros2_control's controller registry: a new controller never changes the manager).

============  ==========  =====================================  ======================================
kind          role        spec (``stage_cell.kinds``)            block (``stage_cell.blocks``)
============  ==========  =====================================  ======================================
trajectory    preview     ``trajectory.TrajectorySpec``          ``trajectory.TrajectoryBlock``
feedforward   preview     ``feedforward.FeedforwardSpec``        ``feedforward.FeedforwardBlock``
feedback      controller  ``feedback.FeedbackSpec``              ``feedback.FeedbackBlock``
synchronizer  stream      ``synchronizer.SynchronizerSpec``      ``synchronizer.SynchronizerBlock``
attitude_     controller  ``attitude.AttitudeSpec``              ``attitude.AttitudeBlock``
controller
coordinate_   controller  ``coordinate_servo.                    ``feedback.FeedbackBlock`` around
servo                     CoordinateServoSpec``                  ``coordinate_servo.CoordinateServo``
============  ==========  =====================================  ======================================
"""

from __future__ import annotations

from stage_cell.kinds import attitude, coordinate_servo, feedback, feedforward, synchronizer, trajectory
from stage_cell.kinds.base import KINDS, BlockKind, BlockSpec, ParseContext, Port, Ports, kind_of, register

register(trajectory.KIND)
register(feedforward.KIND)
register(feedback.KIND)
register(synchronizer.KIND)
register(attitude.KIND)
register(coordinate_servo.KIND)

__all__ = ["KINDS", "BlockKind", "BlockSpec", "ParseContext", "Port", "Ports", "kind_of", "register"]
