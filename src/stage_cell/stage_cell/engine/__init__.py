"""Engines composing the blocks: the offline loop here, the ROS graph in stage_cell.nodes."""
