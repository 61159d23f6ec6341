"""The one contract every service imports: message models, the world file and the key expressions."""
