"""The reachability map (paper 3.4): build, indices, file, queries, verification and plot."""
