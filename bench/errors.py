"""The one exception type the command line turns into a single error line and exit code 2."""


class UserError(Exception):
    """Bad input or an impossible request, stated in one line for the user."""
