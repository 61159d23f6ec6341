"""The PyBullet simulator: the orchard, the robot, its sensors and a clock."""
