"""Exceptions shared by every layer: one class per kind of user-facing failure.

`InputError` is what the CLI turns into exit code 2 with a one-line message: bad device files,
bad measured data, bad arguments. Anything else reaching the CLI is an internal error (exit 1).
"""

from __future__ import annotations

__all__ = ["InputError", "DeviceError", "CacheError", "TableWarning"]


class InputError(ValueError):
    """Bad input from the user (file, key, value or argument); the message says what was expected."""


class DeviceError(InputError):
    """A device description (TOML) is missing, malformed or physically inconsistent."""


class CacheError(RuntimeError):
    """A cache file could not be read or written (not the user's fault: it is rebuilt)."""


class TableWarning(UserWarning):
    """A k_em table is valid but may mislead: its peak or the rest position is at (or near) its edge."""
