"""Files that must survive a kill: written atomically, read with one clear error when damaged.

A JSON file the project rewrites while it runs (``train_summary.json``, ``checkpoints/best.json``, a
sweep's results) is written to a temporary file in the same folder, flushed to disk and renamed over the
old one (``os.replace`` is atomic on POSIX file systems), so a reader, or a run resumed after ``kill -9``,
sees either the old or the new file, never half of one.
"""

from __future__ import annotations

import json
import os
import pathlib
import tempfile
from typing import Any

from crane_mjx.errors import FileContentError, FolderInUse, OutputError


def write_text(path: str | os.PathLike, text: str) -> pathlib.Path:
    """Replace ``path`` by ``text`` (UTF-8) atomically, as ``write_bytes``."""
    return write_bytes(path, text.encode("utf-8"))


def write_bytes(path: str | os.PathLike, data: bytes) -> pathlib.Path:
    """Replace ``path`` by ``data`` atomically (temporary file in the same folder + fsync + rename)."""
    path = pathlib.Path(path)
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp creates 0600; a result file gets the mode open() would give it
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException as err:
        if tmp is not None:
            pathlib.Path(tmp).unlink(missing_ok=True)
        if isinstance(err, OSError) and not isinstance(err, OutputError):
            raise OutputError(f"cannot write {path}: {err.strerror or err}") from err
        raise
    return path


def _umask() -> int:
    """The process's umask, read without setting it (os.umask would change it for every thread meanwhile)."""
    try:
        for line in pathlib.Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except (OSError, ValueError):
        pass
    return 0o022


def write_json(path: str | os.PathLike, data: Any, indent: int = 2) -> pathlib.Path:
    """``json.dumps(data)`` written atomically (NaN as Python's json writes and reads it)."""
    return write_text(path, json.dumps(data, indent=indent))


def read_json(path: str | os.PathLike, what: str = "file") -> Any:
    """The JSON in ``path``; ``FileContentError`` naming the file if it is not JSON (truncated, damaged).

    ``what`` says what the file is for the message ("training summary", "best-checkpoint marker")."""
    path = pathlib.Path(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as err:
        raise FileContentError(
            f"{path} ({what}) is not valid JSON, probably truncated or damaged (line {err.lineno}, column {err.colno})"
        ) from err
    except UnicodeDecodeError as err:
        raise FileContentError(f"{path} ({what}) is not a text file (damaged)") from err


def read_json_dict(path: str | os.PathLike, what: str, required: tuple[str, ...] = ()) -> dict:
    """``read_json`` of a file that must hold an object with the keys ``required``."""
    data = read_json(path, what)
    if not isinstance(data, dict):
        raise FileContentError(f"{path} ({what}) holds a {type(data).__name__}, not a JSON object (damaged)")
    missing = [k for k in required if k not in data]
    if missing:
        raise FileContentError(f"{path} ({what}) lacks {', '.join(map(repr, missing))} (damaged or another layout)")
    return data


LOCK_FILE = ".lock"


class FolderLock:
    """One writer per output folder: an exclusive ``fcntl.flock`` on ``<folder>/.lock``, which the OS releases
    when the process ends in any way (``kill -9`` included), so no stale lock outlives its holder.  The file
    names the holder (pid, host, start time, command) for the refusal a second process gets; it is left in
    place, and a later process overwrites it.  ``acquire`` makes the folder; ``check`` only looks (``--dry-run``:
    it writes nothing).  The lock goes with the object (``release``, or when it is garbage-collected: a command
    keeps it in a local of its ``main``)."""

    def __init__(self, folder: str | os.PathLike, what: str = "output folder"):
        self.folder = pathlib.Path(folder)
        self.what = what
        self._fd: int | None = None

    @property
    def path(self) -> pathlib.Path:
        return self.folder / LOCK_FILE

    def acquire(self, command: str = "") -> FolderLock:
        import fcntl
        import socket
        import sys
        import time

        try:
            self.folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o666 & ~_umask())
        except OSError as err:
            raise OutputError(f"cannot create {self.path}: {err.strerror or err}") from err
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            err = self._in_use(fd)
            os.close(fd)
            raise err from None
        holder = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%d %H:%M:%S %Z"),
            "command": command or " ".join(sys.argv),
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(holder).encode(), 0)
        self._fd = fd
        return self

    def check(self) -> None:
        """Raise ``FolderInUse`` if another process holds the folder's lock now (nothing is created)."""
        import fcntl

        try:
            fd = os.open(self.path, os.O_RDWR)
        except OSError:
            return  # no lock file: nobody ever held it, or the folder does not exist yet
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise self._in_use(fd) from None
        finally:
            os.close(fd)  # closing releases a lock taken here

    def _in_use(self, fd: int) -> FolderInUse:
        return FolderInUse(f"{self.folder} is in use by {_holder(fd)}: one process writes a {self.what} at a time")

    def release(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None

    def __del__(self) -> None:  # a command's lock, kept in a local, goes when its main returns
        self.release()

    def __enter__(self) -> FolderLock:
        return self.acquire() if self._fd is None else self

    def __exit__(self, *exc) -> None:
        self.release()


def _holder(fd: int) -> str:
    """Who holds a lock, as its file says: 'process 123 on host h (since ...: command)'."""
    try:
        info = json.loads(os.pread(fd, 4096, 0).decode() or "{}")
    except (OSError, ValueError):
        info = {}
    if not info:
        return "another process (its lock file names none)"
    return (
        f"process {info.get('pid', '?')} on host {info.get('host', '?')} since {info.get('started', '?')} "
        f"({info.get('command', '')})"
    )
