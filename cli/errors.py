"""The CLI's two kinds of failure, by exit status."""


class InputError(ValueError):
    """A bad file or argument: exit status 2."""


class FleetError(RuntimeError):
    """The fleet could not do what was asked: exit status 1."""
