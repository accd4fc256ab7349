"""The parts behind :class:`stage_cell.launcher.Cell`, one job each.

- :mod:`.spec`: what is started (:class:`~.spec.NodeSpec`, with its label and fully
  qualified ROS name) and how a start or a run fails (:class:`~.spec.CellError`).
- :mod:`.process_group`: the node processes (command line, params file, log, environment,
  CPU affinity, death with the launcher; signals, reaping, exit codes, log tails).
- :mod:`.readiness`: the ``READY <name>`` handshake and its timeout.
- :mod:`.stop_policy`: how the cell stops (SIGTERM, grace period, SIGKILL, the
  ``stop_last`` nodes after the others) and how the launcher's own signals take part.

Callers use :mod:`stage_cell.launcher`; this package does not import rclpy.
"""
