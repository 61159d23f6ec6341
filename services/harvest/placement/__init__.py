"""Base placement (paper 3.5-3.6): inverse reachability, candidates, grouping, cover, planner."""
