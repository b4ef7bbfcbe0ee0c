"""The one exception type for mistakes a user can make (unknown robot, bad file, bad value).

The command line turns it into a one-line message and exit code 2; library users can catch it.
Every message names what was wrong and how to fix it (the valid choices, the file, the key).
"""


class UserError(Exception):
    """A mistake in what the user asked for; the message says how to fix it."""


def read_toml(path, what: str) -> dict:
    """The TOML file at `path` as a dict; a UserError naming `what` ("study file", "config file")
    when it is missing, unreadable or not valid TOML."""
    import tomllib
    from pathlib import Path

    path = Path(path)
    if not path.is_file():
        raise UserError(f"{what} '{path}' not found; give the path of a .toml file")
    try:
        return tomllib.loads(path.read_text())
    except tomllib.TOMLDecodeError as exc:
        raise UserError(f"{what} '{path}' is not valid TOML: {exc}") from None
    except OSError as exc:
        raise UserError(f"cannot read {what} '{path}': {exc.strerror}") from None
