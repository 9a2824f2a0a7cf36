"""User mistakes: the CLI reports any ``UserError`` as one line and exits with status 2."""


class UserError(ValueError):
    """A bad input from the user (an agent spelling, a file, a run folder, a setting)."""
