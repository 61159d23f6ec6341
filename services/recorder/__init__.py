"""The recorder: every sample under a key expression into one MCAP file that Foxglove opens."""
