"""Navigation: an occupancy grid of the orchard, an OMPL planner for the Husky footprint, a path
follower, and the navigate action that ties them to the simulator's base."""
