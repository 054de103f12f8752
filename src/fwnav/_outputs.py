"""Edge: output files of the commands, checked before the work and written without half-files.

Every ``--out``, ``--json``, ``--plot`` and ``--report`` path goes through :func:`check_output`
or :func:`check_output_folder` before anything is computed (so a path that cannot be written
costs a second, not the result), and is written by :func:`write_text` / :func:`write_figure` /
:func:`output_folder`: the file appears complete or not at all, and a write error (``OSError``,
or h5py's ``RuntimeError``) becomes one InputError naming the option and the path (CLI exit 2).

Folders: fwnav creates at most the last folder of an output path; a deeper missing path is
refused, because it is usually a typo. fwnav never deletes or replaces a file it did not write:
an output folder keeps a manifest (:data:`MANIFEST_NAME`) naming, per command, the files fwnav
wrote there; only those may be replaced (or removed when a later run of the same command no
longer writes them). An input inside an output folder, and two outputs on one path, are
refused before the work.
"""

from __future__ import annotations

import json
import os
import shutil
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Iterable, Iterator

from emfield.errors import InputError
from resonator.csvwriter import atomic_path

__all__ = ["FIGURE_SUFFIXES", "MANIFEST_NAME", "check_output", "check_output_folder", "check_distinct", "write_text",
           "write_whole", "write_figure", "output_folder", "claim_outputs", "owned_files", "writing"]

FIGURE_SUFFIXES = (".png", ".svg", ".pdf")
FIGURE_DPI = 150
MANIFEST_NAME = ".fwnav-manifest.json"
MANIFEST_FORMAT = "fwnav output manifest"
MANIFEST_VERSION = 1
_STAGING_PREFIX = ".fwnav-building-"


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
                        inputs: Iterable[str | os.PathLike | None] = (), names: Iterable[str] = ()) -> Path | None:
    """Refuse, before any work, an output folder that cannot be created or written into.

    Parameters
    ----------
    value : path or None
        The option's value (None: not requested, returns None).
    option : str
        The option name for the message (``--report``).
    inputs : iterable of paths
        Input files of the command: one inside the folder (or the folder itself) is refused.
    names : iterable of str
        Files (relative paths) the command will write there: one that exists and that fwnav did
        not write (not in the folder's manifest) is refused, so the user's file is kept.
    """
    if value is None:
        return None
    path = Path(value).expanduser()
    if path.exists() and not path.is_dir():
        raise InputError(f"{option} {value}: exists and is not a folder")
    for inp in inputs:
        if inp is not None and _inside(Path(inp), path):
            raise InputError(f"{option} {value}: the input {inp} is inside this output folder; fwnav keeps what it "
                             f"reads apart from what it writes: choose another output folder or move the input")
    _writable_folder(option, str(value), path)
    if path.is_dir():
        owned = _owned(read_manifest(option, path))
        for name in names:
            if _exists(path / name) and not _is_owned(name, owned):
                raise InputError(_not_ours(option, path, name))
    return path


def check_distinct(*outputs: tuple[str, Path | None]) -> None:
    """Refuse two outputs (``(option, path)`` pairs; None = not requested) on one path."""
    seen: list[tuple[str, Path]] = []
    for option, path in outputs:
        if path is None:
            continue
        for other, before in seen:
            if os.path.abspath(before) == os.path.abspath(path) or _same_file(before, path):
                raise InputError(f"{other} {before} and {option} {path}: two outputs on one path; give each its own")
        seen.append((option, Path(path)))


def _inside(inp: Path, folder: Path) -> bool:
    """``inp`` is ``folder`` or lies under it (symbolic links resolved)."""
    try:
        a, b = inp.resolve(), folder.resolve()
    except (OSError, RuntimeError):
        return False
    return a == b or b in a.parents


def _exists(p: Path) -> bool:
    return p.exists() or p.is_symlink()


def _not_ours(option: str, folder: Path, name: str) -> str:
    return (f"{option} {folder}: {name} exists there and was not written by fwnav (it is not named in "
            f"{folder / MANIFEST_NAME}); fwnav replaces only its own files: move {name} away or choose another "
            f"output folder")


def read_manifest(option: str, folder: Path) -> dict[str, list[str]]:
    """The folder's manifest, ``{command: [relative paths]}``; empty when there is none."""
    path = Path(folder) / MANIFEST_NAME
    if not _exists(path):
        return {}
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise InputError(f"{option} {folder}: {path} is unreadable ({exc}); fwnav will not guess which files are its "
                         f"own: choose another output folder") from None
    writers = data.get("writers") if isinstance(data, dict) else None
    if not isinstance(data, dict) or data.get("format") != MANIFEST_FORMAT or \
            data.get("version") != MANIFEST_VERSION or not isinstance(writers, dict):
        version = data.get("version") if isinstance(data, dict) else None
        raise InputError(f"{option} {folder}: {path} is not a manifest of this fwnav (expected format "
                         f"{MANIFEST_FORMAT!r} version {MANIFEST_VERSION}, got version {version!r}); choose another "
                         f"output folder")
    out = {}
    for command, files in writers.items():
        if not isinstance(files, list) or not all(isinstance(f, str) and _safe_relative(f) for f in files):
            raise InputError(f"{option} {folder}: {path}: writers.{command}: expected a list of relative paths "
                             f"inside the folder")
        out[str(command)] = list(files)
    return out


def _safe_relative(name: str) -> bool:
    p = Path(name)
    return bool(name) and not p.is_absolute() and ".." not in p.parts and name != MANIFEST_NAME


def _owned(manifest: dict[str, list[str]]) -> set[str]:
    return {f for files in manifest.values() for f in files}


def _is_owned(name: str, owned: set[str]) -> bool:
    """``name`` is named in the manifest, or lies in a folder it names (an entry ending in ``/``)."""
    name = Path(name).as_posix()
    return name in owned or (name + "/") in owned or any(o.endswith("/") and name.startswith(o) for o in owned)


def owned_files(option: str, folder: Path) -> set[str]:
    """Every relative path the folder's manifest names (folders end in ``/``)."""
    return _owned(read_manifest(option, folder))


def _write_manifest(folder: Path, manifest: dict[str, list[str]]) -> None:
    data = {"format": MANIFEST_FORMAT, "version": MANIFEST_VERSION,
            "note": "files written by fwnav; only these may be replaced or removed by fwnav",
            "writers": {k: sorted(set(v)) for k, v in sorted(manifest.items()) if v}}
    with atomic_path(folder / MANIFEST_NAME) as tmp:
        tmp.write_text(json.dumps(data, indent=2) + "\n", encoding="utf-8")


def claim_outputs(option: str, folder: Path, command: str, names: Iterable[str]) -> None:
    """Name ``names`` as files of ``command`` in the folder's manifest *before* writing them in place
    (a resumable store that grows during the work); creates the folder (the last level only)."""
    folder = Path(folder)
    with writing(option, folder):
        folder.mkdir(exist_ok=True)
        manifest = read_manifest(option, folder)
        owned = _owned(manifest)
        names = [Path(n).as_posix() + ("/" if str(n).endswith("/") else "") for n in names]
        for name in names:
            if _exists(folder / name) and not _is_owned(name.rstrip("/"), owned):
                raise InputError(_not_ours(option, folder, name.rstrip("/")))
        manifest[command] = sorted(set(manifest.get(command, ())) | set(names))
        _write_manifest(folder, manifest)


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
def output_folder(option: str, target: Path, command: str, keep: Iterable[str] = ()) -> Iterator[Path]:
    """Build a command's files in a staging folder inside ``target``; move them into place at the end.

    Only files fwnav wrote (named in ``target``'s manifest) are replaced; a file of the user on a
    name the build wrote is refused (InputError) before anything is moved, and every other file
    of the folder is left alone. Files that an earlier run of the same ``command`` wrote and this
    build did not are removed; ``keep`` names files of the command written in place (see
    :func:`claim_outputs`), which stay. An interrupted or failed build leaves ``target`` as it was.
    """
    target = Path(target)
    created = False
    with writing(option, target):
        if not target.is_dir():
            target.mkdir()          # the last level only: check_output_folder refused a deeper path
            created = True
        staging = Path(tempfile.mkdtemp(prefix=_STAGING_PREFIX, dir=target))
    try:
        yield staging
        with writing(option, target):
            _commit(option, target, staging, command, tuple(keep))
        created = False
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        if created:
            try:
                target.rmdir()      # a folder this failed run made, left empty
            except OSError:
                pass


def _commit(option: str, target: Path, staging: Path, command: str, keep: tuple[str, ...]) -> None:
    manifest = read_manifest(option, target)
    owned = _owned(manifest)
    files = sorted(p.relative_to(staging).as_posix() for p in staging.rglob("*") if p.is_file() or p.is_symlink())
    for name in files:                       # every refusal before the first move: all or nothing
        dest = target / name
        if name == MANIFEST_NAME:
            raise InputError(f"{option} {target}: a build may not write {MANIFEST_NAME}")
        if dest.is_dir() and not dest.is_symlink():
            raise InputError(f"{option} {target}: {name} is a folder there; fwnav would write a file of that name: "
                             f"move it away or choose another output folder")
        if _exists(dest) and not _is_owned(name, owned):
            raise InputError(_not_ours(option, target, name))
        for parent in Path(name).parents:
            if str(parent) != "." and _exists(target / parent) and not (target / parent).is_dir():
                raise InputError(f"{option} {target}: {parent} is a file there, where fwnav writes the folder of "
                                 f"{name}: move it away or choose another output folder")
    before = set(manifest.get(command, ()))
    # Claimed first (a crash between moves leaves files the next run may replace), trimmed after.
    manifest[command] = sorted(before | set(files) | set(keep))
    _write_manifest(target, manifest)
    for name in files:
        dest = target / name
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staging / name, dest)
    for name in sorted(before - set(files) - set(keep)):
        if name.endswith("/") or any(name in v for k, v in manifest.items() if k != command):
            continue                          # a folder entry, or a file another command also wrote
        stale = target / name
        if stale.is_file() or stale.is_symlink():
            stale.unlink()
        for parent in Path(name).parents:      # folders the stale file leaves empty
            if str(parent) == ".":
                break
            try:
                (target / parent).rmdir()
            except OSError:
                break
    manifest[command] = sorted(set(files) | set(keep))
    _write_manifest(target, manifest)
