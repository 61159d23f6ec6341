"""Deployment: the fleet file, the Zenoh configurations and the supervisor."""
