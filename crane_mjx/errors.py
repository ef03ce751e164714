"""The errors a user can cause: a command-line tool prints their message as one line and exits 2.

``UserError`` is the base the CLIs catch; its subclasses say what was wrong.  Every message is one line
that names the flag, the config key or the file, so that it can be acted on without a traceback.
"""

from __future__ import annotations


class UserError(Exception):
    """A bad input (value, file, directory); ``str(err)`` is the one-line message shown to the user."""

    def __str__(self) -> str:
        # one line whatever the message holds (a value pasted with a newline, an OS error's text)
        return " ".join(super().__str__().split())


class ConfigError(UserError, ValueError):
    """A configuration value is out of range or of the wrong type; ``key`` is its dotted name if known."""

    def __init__(self, message: str, key: str | None = None):
        super().__init__(message)
        self.key = key


class FileContentError(UserError, ValueError):
    """A file the project wrote (JSON summary, marker, result) is truncated, damaged or of another layout."""


class OutputError(UserError, OSError):
    """A result could not be written (a full disk, a read-only folder): the message names the file and the
    cause, and the command that raised it says what to do."""


class FolderInUse(UserError):
    """Another process holds the output folder's lock (``crane_mjx.files.FolderLock``)."""
