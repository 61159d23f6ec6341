"""Tiny real services the supervisor tests run as separate processes."""
