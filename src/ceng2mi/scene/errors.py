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


def make_output_folder(folder, option):
    """Create a command's output ``folder`` (a Path) with its parents, or raise a UserError
    naming the ``option`` it came from and why (``--report out: cannot create the folder: ...``)."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise UserError(f"{option} {folder}: cannot create the folder: {e.strerror}") from None
