"""The localiser: the base's pose in `map` from the lidar against the surveyed map, and odometry."""
