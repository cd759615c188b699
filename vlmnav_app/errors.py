"""User-facing errors: one line, no traceback. The CLI prints `str(error)` and exits 2."""


class UserError(Exception):
    """Bad input from a user (a file, a flag, an upload). The message is one line."""


class SceneError(UserError):
    """A scene file that cannot be loaded: the message names the file, the field and the problem."""

    def __init__(self, source: str, field: str, problem: str):
        self.source, self.field, self.problem = source, field, problem
        super().__init__(f"{source}: {field}: {problem}")
