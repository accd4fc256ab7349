"""The stage cell: multirate precision-motion control on ROS 2.

Layers (``../shared/DESIGN.md``): the control core (pure numpy/scipy/control),
blocks (one per node, plain objects with a ``step``), two engines composing the
blocks (rclpy nodes in lockstep, and the offline loop), and bag analysis.
"""

__version__ = "0.1.0"
