"""Mission control: the mission executor service and the `orchard` command line."""
