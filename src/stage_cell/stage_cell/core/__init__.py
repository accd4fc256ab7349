"""Control core: pure numpy/scipy/python-control math, no rclpy (DESIGN.md layer 1)."""
