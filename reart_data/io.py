"""Atomic file writing (write to a temporary name in the same folder, then rename), and reading
JSON and YAML files with one-line errors that name the file and, for YAML, the line."""

from __future__ import annotations

import contextlib
import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path


def _read_umask() -> int:
    """The process umask without changing it (``Umask:`` of /proc/self/status, Linux >= 4.7);
    elsewhere by setting and restoring it, which is done once, at import, before any thread."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


_UMASK_AT_START = _read_umask()


def current_umask() -> int:
    """The process umask, read safely: never set to 0, even for a moment (another thread's files
    would be created world-writable). Where it cannot be read, the value at import."""
    if os.path.exists("/proc/self/status"):
        return _read_umask()
    return _UMASK_AT_START


def fsync_path(path: str | Path) -> None:
    """Flush a file (or a folder: its entries, e.g. after a rename) to the disk."""
    flags = os.O_RDONLY | (getattr(os, "O_DIRECTORY", 0) if Path(path).is_dir() else 0)
    try:
        fd = os.open(path, flags)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass  # some file systems cannot sync folders
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; on success it is synced to disk, renamed to
    ``path`` and the folder synced (it survives a power cut, not only kill -9), else removed."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".part" + "".join(path.suffixes[-1:]),
                               dir=path.parent)
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        if tmp_path.exists():  # mkstemp makes 0600 files: give the result the usual umask mode
            os.chmod(tmp_path, 0o666 & ~current_umask())
            fsync_path(tmp_path)
        os.replace(tmp_path, path)
        fsync_path(path.parent)
    except BaseException:
        tmp_path.unlink(missing_ok=True)
        raise


@contextlib.contextmanager
def atomic_folder(path: str | Path) -> Iterator[Path]:
    """Yield an empty temporary folder beside ``path``; on success it replaces ``path`` (an existing
    folder is moved aside first and removed after), on failure it is removed. Readers see the old
    folder or the new one, never a half-written one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".part", dir=path.parent))
    os.chmod(tmp, 0o777 & ~current_umask())  # mkdtemp makes 0700 folders
    try:
        yield tmp
        for f in sorted(tmp.rglob("*")):
            fsync_path(f)
        fsync_path(tmp)
        replace_folder(tmp, path)
        fsync_path(path.parent)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def replace_folder(src: Path, dst: Path) -> None:
    """Put the finished folder ``src`` at ``dst`` (same parent) with renames, replacing ``dst``."""
    if dst.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{dst.name}.", suffix=".old", dir=dst.parent))
        os.replace(dst, old / dst.name)
        os.replace(src, dst)
        shutil.rmtree(old, ignore_errors=True)
    else:
        os.replace(src, dst)


def atomic_write_bytes(path: str | Path, data: bytes) -> None:
    """Write bytes to ``path`` atomically."""
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)


def atomic_write_text(path: str | Path, text: str) -> None:
    """Write text (UTF-8) to ``path`` atomically."""
    atomic_write_bytes(path, text.encode("utf-8"))


def load_json_object(path: str | Path) -> dict:
    """The JSON object in ``path``; anything else (bad JSON, not UTF-8, not an object) is an
    :class:`~reart_data.errors.InputError` naming the file."""
    import json

    from .errors import InputError

    path = Path(path)
    try:
        d = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as e:
        raise InputError(f"not valid JSON ({e})", path) from None
    if not isinstance(d, dict):
        raise InputError("expected a JSON object", path)
    return d


def load_yaml(path: str | Path):
    """The YAML document in ``path`` (``yaml.safe_load``); an unreadable file or a syntax error is an
    :class:`~reart_data.errors.InputError` naming the file (and the line and column)."""
    import yaml

    from .errors import InputError

    path = Path(path)
    try:
        return yaml.safe_load(path.read_text())
    except OSError as err:
        raise InputError(f"cannot read ({err.strerror or err})", path) from None
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise InputError(f"not valid YAML{at}: {getattr(err, 'problem', None) or err}", path) from None


def cache_dir() -> Path:
    """Where converted assets are kept: ``$REART_CACHE_DIR``, else ``$XDG_CACHE_HOME/reart-data``,
    else ``~/.cache/reart-data``."""
    if os.environ.get("REART_CACHE_DIR"):
        return Path(os.environ["REART_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "reart-data"
