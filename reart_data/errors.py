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


def run_command(prog: str, run, args, verbose: bool = False, debug: bool = False) -> int:
    """Run a CLI subcommand ``run(args)`` the way every reart-data command line does: logging to
    stderr (INFO with ``verbose``, DEBUG with ``debug``), a :class:`ReartError` printed as one
    line ``<prog>: error: ...`` with exit code 2 (no traceback), Ctrl-C as exit code 130."""
    import logging
    import sys

    level = logging.DEBUG if debug else logging.INFO if verbose else logging.WARNING
    logging.basicConfig(level=level, format="%(levelname)s %(name)s: %(message)s")
    try:
        return int(run(args) or 0)
    except ReartError as e:
        print(f"{prog}: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
