"""Errors that are the user's to fix: the CLI prints them as one line, never a traceback."""


class UserError(Exception):
    """A mistake in what the user asked for (a path, an option, a file): says what and what to do."""
