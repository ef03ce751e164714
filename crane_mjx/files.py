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

from crane_mjx.errors import FileContentError


def write_text(path: str | os.PathLike, text: str) -> pathlib.Path:
    """Replace ``path`` by ``text`` (UTF-8) atomically, as ``write_bytes``."""
    return write_bytes(path, text.encode("utf-8"))


def write_bytes(path: str | os.PathLike, data: bytes) -> pathlib.Path:
    """Replace ``path`` by ``data`` atomically (temporary file in the same folder + fsync + rename)."""
    path = pathlib.Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        os.fchmod(fd, 0o666 & ~_umask())  # mkstemp creates 0600; a result file gets the mode open() would give it
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        pathlib.Path(tmp).unlink(missing_ok=True)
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
