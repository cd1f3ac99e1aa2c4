"""The one exception type a user can cause."""


class MarkerServoError(Exception):
    """Something the user can fix: a bad file, an unknown name, a malformed input.

    The message says what was wrong and what to do; the CLI prints it in one line.
    """
