"""Views chosen to see what the camera has not: their gain over the canopy record, and the base
poses (view stations) whose views reveal the most of it."""
