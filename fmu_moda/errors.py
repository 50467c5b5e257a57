"""The one exception type that reaches the user as a one-line message.

Every bad input (a broken FMU, a malformed workflow, a Modelica error) is
raised as :class:`UserError`. The CLI prints ``str(error)`` on one line and
exits with code 2; it never prints a traceback for these.
"""


class UserError(Exception):
    """A bad input, described in one line that says where and what to do.

    Parameters
    ----------
    message : str
        The whole line shown to the user. Name the file, the variable or the
        line, and say what to do about it.
    """

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))
