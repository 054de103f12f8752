"""Validated API: the exceptions shared by every package: one class per kind of user-facing failure.

`InputError` is what the CLI turns into exit code 2 with a one-line message: bad device files,
bad measured data, bad arguments. Anything else reaching the CLI is an internal error (exit 1).
"""

from __future__ import annotations

__all__ = ["InputError", "DeviceError", "CacheError", "TableWarning", "ArgumentTypeError", "check_type",
           "regular_file_stat"]


class InputError(ValueError):
    """Bad input from the user (file, key, value or argument); the message says what was expected."""


class DeviceError(InputError):
    """A device description (TOML) is missing, malformed or physically inconsistent."""


class CacheError(RuntimeError):
    """A cache file could not be read or written (not the user's fault: it is rebuilt)."""


class TableWarning(UserWarning):
    """A k_em table is valid but may mislead: its peak or the rest position is at (or near) its edge."""


class ArgumentTypeError(InputError, TypeError):
    """An API argument of the wrong type: a TypeError to Python callers, an InputError (exit 2) to the CLI."""


def check_type(where: str, name: str, value, types, expected: str):
    """``value`` when it is an instance of ``types`` (bool never counts as a number); else
    ArgumentTypeError "where: name expected <expected>, got <type> <value>"."""
    if not isinstance(value, types) or (isinstance(value, bool) and bool not in _as_tuple(types)):
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        raise ArgumentTypeError(f"{where}: {name} expected {expected}, got {type(value).__name__} {shown}")
    return value


def _as_tuple(types) -> tuple:
    return types if isinstance(types, tuple) else (types,)


def regular_file_stat(path, what: str, error: type[Exception], expected: str | None = None):
    """``os.stat`` of an input file that must be a regular file, else ``error`` naming it and what was
    expected (missing, unreadable, a directory, or a device, pipe or socket such as ``/dev/zero``):
    the one check before any input file is opened. ``what`` names the file ("device file"),
    ``expected`` the content a wrong kind of file is refused for (default ``what``)."""
    import os
    import stat

    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{path}: no such {what}") from None
    except OSError as exc:
        raise error(f"{path}: cannot read {what}: {exc}") from exc
    expected = expected or what
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{path}: is a directory, not a {expected}")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{path}: is not a regular file (a device, pipe or socket); expected a {expected}")
    return st
