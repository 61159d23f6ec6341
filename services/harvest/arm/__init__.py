"""The arm model shared by the map and base placement: kinematics, inverse kinematics, collision."""
