"""Edge: output files of the commands, checked before the work and written without half-files.

Every ``--out``, ``--json``, ``--plot`` and ``--report`` path goes through :func:`check_output`
before anything is computed (so a path that cannot be written costs a second, not the result),
and is written by :func:`write_text` / :func:`write_figure` / :func:`output_folder`: the file
appears complete or not at all, and a write error (``OSError``, or h5py's ``RuntimeError``)
becomes one InputError naming the option and the path (CLI exit 2).

Folders: fwnav creates at most the last folder of an output path; a deeper missing path is
refused, because it is usually a typo.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator

from emfield.errors import InputError
from resonator._csv import atomic_path, umask

__all__ = ["FIGURE_SUFFIXES", "check_output", "check_output_folder", "write_text", "write_with", "write_whole",
           "write_figure", "output_folder", "writing"]

FIGURE_SUFFIXES = (".png", ".svg", ".pdf")
FIGURE_DPI = 150


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.exists() and b.exists() and os.path.samefile(a, b)
    except OSError:
        return False


def _writable_folder(option: str, value: str, folder: Path) -> None:
    """``folder`` exists (or only its last component is missing) and can be written into."""
    folder = folder if str(folder) else Path(".")
    if folder.exists():
        if not folder.is_dir():
            raise InputError(f"{option} {value}: {folder} is not a folder")
        target = folder
    else:
        parent = folder.parent
        if not parent.is_dir():
            raise InputError(f"{option} {value}: folder {parent} does not exist (fwnav creates at most the "
                             f"last folder of an output path; create {parent} first or check for a typo)")
        target = parent
    if not os.access(target, os.W_OK | os.X_OK):
        raise InputError(f"{option} {value}: folder {target} is not writable; choose another output path")


def check_output(value: str | os.PathLike | None, option: str, suffixes: Iterable[str] = (),
                 inputs: Iterable[str | os.PathLike | None] = ()) -> Path | None:
    """Refuse, before any work, an output file that cannot be written; returns it as a Path.

    Parameters
    ----------
    value : path or None
        The option's value (None: not requested, returns None).
    option : str
        The option name for the message (``--json``).
    suffixes : iterable of str
        Accepted file endings (lower case, with the dot); empty = any.
    inputs : iterable of paths
        Input files of the command: an output that is one of them is refused (it would overwrite it).
    """
    if value is None:
        return None
    path = Path(value).expanduser()
    suffixes = tuple(suffixes)
    for inp in inputs:
        if inp is not None and _same_file(path, Path(inp)):
            raise InputError(f"{option} {value}: is also an input file of this command; writing it would "
                             f"overwrite the input; choose another name")
    if path.is_dir():
        raise InputError(f"{option} {value}: is a folder; give a file name such as "
                         f"{path / ('out' + (suffixes[0] if suffixes else ''))}")
    if suffixes and path.suffix.lower() not in suffixes:
        raise InputError(f"{option} {value}: expected a file name ending in {' or '.join(suffixes)}, "
                         f"got {path.suffix or 'no extension'}")
    _writable_folder(option, str(value), path.parent)
    if path.exists() and not os.access(path, os.W_OK):
        raise InputError(f"{option} {value}: exists and is read-only")
    return path


def check_output_folder(value: str | os.PathLike | None, option: str,
                        inputs: Iterable[str | os.PathLike | None] = ()) -> Path | None:
    """Refuse, before any work, an output folder that cannot be created or written into."""
    if value is None:
        return None
    path = Path(value).expanduser()
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {value}: exists and is not a folder")
    for inp in inputs:
        if inp is not None and _same_file(path, Path(inp)):
            raise InputError(f"{option} {value}: is also an input of this command; choose another folder")
    _writable_folder(option, str(value), path)
    # The report is built next to the target and renamed into place: the parent must be writable too.
    _writable_folder(option, str(value), path.absolute().parent)
    return path


@contextmanager
def writing(option: str, path: Path) -> Iterator[Path]:
    """Map a write error inside the block to one InputError naming ``option`` and ``path``."""
    try:
        yield path
    except (OSError, RuntimeError) as exc:  # RuntimeError: h5py reports some disk errors so
        reason = getattr(exc, "strerror", None) or str(exc)
        raise InputError(f"{option} {path}: cannot write ({reason})") from exc


@contextmanager
def _atomic(option: str, path: Path) -> Iterator[Path]:
    """A temporary file next to ``path``, renamed onto it when the block succeeds, removed otherwise."""
    with writing(option, path):
        path.parent.mkdir(exist_ok=True)
        with atomic_path(path) as tmp:
            yield tmp


def write_text(option: str, path: Path, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` in one piece; returns the path."""
    with _atomic(option, path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return path


def write_with(option: str, path: Path, writer) -> Path:
    """Call ``writer(temporary_path)`` (a library's own file writer) and rename the result onto ``path``."""
    with _atomic(option, path) as tmp:
        writer(tmp)
    return path


def write_whole(option: str, path: Path, writer) -> Path:
    """Call ``writer(path)``, a library writer that itself builds the file next to ``path`` and renames
    it into place (no temporary file of ours around its own); returns the path."""
    with writing(option, path):
        path.parent.mkdir(exist_ok=True)
        writer(path)
    return path


def write_figure(option: str, path: Path, fig) -> Path:
    """Save a matplotlib Figure in the format its extension names (PNG, SVG or PDF)."""
    fmt = path.suffix.lower().lstrip(".")
    if "." + fmt not in FIGURE_SUFFIXES:
        raise InputError(f"{option} {path}: expected a file name ending in {' or '.join(FIGURE_SUFFIXES)}")
    from fwnav._figures import styled

    with _atomic(option, path) as tmp, styled():
        fig.savefig(tmp, format=fmt, dpi=FIGURE_DPI, metadata={"Creator": "fwnav"} if fmt != "png"
                    else {"Software": "fwnav"})
    return path


@contextmanager
def output_folder(option: str, target: Path) -> Iterator[Path]:
    """Build a folder's content in a temporary folder next to ``target``; replace ``target`` at the end.

    An interrupted or failed build leaves ``target`` as it was; files of an earlier run that the
    new build did not write are gone afterwards.
    """
    target = Path(target)
    with writing(option, target):
        target.absolute().parent.mkdir(exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".building", dir=target.absolute().parent))
    try:
        yield tmp
        with writing(option, target):
            os.chmod(tmp, 0o777 & ~umask())
            old = None
            if target.exists():
                old = target.absolute().parent / f".{target.name}.old-{os.getpid()}"
                target.replace(old)
            try:
                tmp.replace(target)
            except OSError:
                if old is not None:
                    old.replace(target)
                raise
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
