"""The one exception type users see: a single line naming the file and the fault."""

from __future__ import annotations

from pathlib import Path


class ReartError(Exception):
    """A user-facing error. ``str(err)`` is one line: ``<where>: <what is wrong>``."""

    def __init__(self, what: str, where: str | Path | None = None):
        self.what = what
        self.where = None if where is None else str(where)
        super().__init__(f"{self.where}: {what}" if self.where else what)


class InputError(ReartError):
    """Bad input data (a file, a config, an argument)."""


class RenderSetupError(ReartError):
    """No working OpenGL platform (EGL or OSMesa)."""
