"""User-facing errors: the CLI prints their message on one line and exits non-zero."""


class UserError(Exception):
    """Bad input from the user (a file, a field or a flag); the message names it."""
