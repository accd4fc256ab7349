"""Blocks: each node's behaviour as a plain object with explicit state and a step.

No ROS, no wall clock, no threads (DESIGN.md layer 2). The offline engine and the
ROS nodes compose the same blocks, so both produce the same samples.
"""
