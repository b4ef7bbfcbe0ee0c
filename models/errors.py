"""The one exception type for mistakes a user can make (unknown robot, bad file, bad value).

The command line turns it into a one-line message and exit code 2; library users can catch it.
Every message names what was wrong and how to fix it (the valid choices, the file, the key).
"""


class UserError(Exception):
    """A mistake in what the user asked for; the message says how to fix it."""
