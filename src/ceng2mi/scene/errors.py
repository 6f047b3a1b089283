"""Errors that the command line reports as one line and exit status 2."""


class UserError(Exception):
    """Bad input or usage: printed as one line, exit status 2, no traceback."""


class SceneError(UserError):
    """A scene file that breaks the format (docs/scene-format.md).

    ``str(err)`` is the exact line both engines print: ``FILE:LINE: message``, or
    ``FILE: message`` when no line applies.
    """

    def __init__(self, path, line, message):
        self.path = str(path)
        self.line = line
        self.message = message
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {message}")
