"""The fabric: Zenoh sessions, typed publish/subscribe/query, liveliness and the action pattern."""
