"""User-facing error type: the CLI prints its one-line message and exits with code 2."""


class UserError(Exception):
    """A mistake in user input (config, flags, files); the message names the field and the fix."""
