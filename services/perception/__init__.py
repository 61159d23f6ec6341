"""Perception for harvesting: the camera's model and where it sits on the arm (issue 8).

- `camera_calibration`: intrinsics by Zhang's method from checkerboard views, and the board's
  pose in a view by PnP.
- `camera_info`: the ROS `camera_info` YAML file the intrinsics are kept in.
- `hand_eye`: the camera's pose on the flange (eye-in-hand) from arm poses and board poses.

A library only so far: no process runs it, and the simulator has no checkerboard yet.
"""
