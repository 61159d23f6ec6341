"""The one contract every service imports: messages, the world file and the key expressions."""
