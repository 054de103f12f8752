"""Private: the one output convention of the commands, ``--out PATH`` (repeatable).

* ``--out FILE.ext``: the format comes from the extension (``.csv``, ``.json``, ``.png``/``.svg``/``.pdf``);
* ``--out DIR`` (no extension, or an existing folder): the command's full set of files in DIR, through
  the output-folder safety of :mod:`fwnav._outputs` (manifest, the user's files never replaced or
  deleted, inputs inside DIR refused, an interrupted run leaves DIR as it was);
* ``--out -``: the command's data on standard output (its summary lines then go to stderr).

The old spellings (``--json FILE``, ``--plot FILE``, ``--report DIR``) are deprecated aliases that
add to the same list, with one ``warning: ... is deprecated`` line on stderr once the command ran; every check names the
flag the user typed. Every path is checked before any work, and two outputs on one path are refused.
"""

from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from emfield.errors import InputError
from fwnav._outputs import (FIGURE_SUFFIXES, check_distinct, check_output, check_output_folder, output_folder,
                            write_figure, write_text, write_whole)

__all__ = ["STDOUT", "add_out_argument", "add_deprecated_out_alias", "deprecated_flag", "OutputPlan", "plan_outputs",
           "refuse_file_out", "warn_deprecated", "DEPRECATED"]

STDOUT = "-"
# extensions that name a file (not a folder) in a command that writes folders only
_FILE_LIKE = (".csv", ".json", ".html", ".htm", ".txt", ".toml", ".h5", *FIGURE_SUFFIXES)


DEPRECATED = "_deprecated"   # namespace attribute: the warnings fwnav.cli.main prints when the command ran


def warn_deprecated(namespace, old: str, new: str) -> None:
    """Record one "warning: OLD is deprecated, use NEW" line; :func:`fwnav.cli.main` prints it on stderr
    once the command has run (a refused command line keeps its one error line)."""
    notes = list(getattr(namespace, DEPRECATED, None) or [])
    line = f"warning: {old} is deprecated, use {new}"
    if line not in notes:
        notes.append(line)
    setattr(namespace, DEPRECATED, notes)


class _OutAction(argparse.Action):
    """Append ``(flag as typed, value)`` to ``dest``; a deprecated alias also prints its warning."""

    def __init__(self, option_strings, dest, new_form: str | None = None, **kwargs):
        self.new_form = new_form
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        if self.new_form is not None:
            warn_deprecated(namespace, option_string, self.new_form)
        given = list(getattr(namespace, self.dest, None) or [])
        given.append((option_string, values))
        setattr(namespace, self.dest, given)


class _DeprecatedValue(argparse.Action):
    """A deprecated flag that sets another option's value (``--method rk4`` -> ``--integrator rk4``)."""

    def __init__(self, option_strings, dest, target: str = "", new_flag: str = "", **kwargs):
        self.target, self.new_flag = target, new_flag
        super().__init__(option_strings, dest, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        warn_deprecated(namespace, f"{option_string} {values}", f"{self.new_flag} {values}")
        setattr(namespace, self.target, values)


def deprecated_flag(p, old: str, target: str, new_flag: str, choices) -> None:
    """A hidden ``old`` flag whose value goes to ``target`` (the dest of ``new_flag``), with a warning."""
    p.add_argument(old, action=_DeprecatedValue, target=target, new_flag=new_flag, choices=choices,
                   dest=f"_deprecated_{old.lstrip('-').replace('-', '_')}", help=argparse.SUPPRESS)


def add_out_argument(p, formats: dict[str, str], folder_set: tuple[str, ...] | None, stdout_format: str | None,
                     example: str) -> None:
    """``--out PATH`` (repeatable). ``formats``: extension -> what it holds; ``folder_set``: the files a
    folder gets; ``stdout_format``: the extension written for ``--out -`` (None: not offered)."""
    forms = [f"{ext} {what}" for ext, what in formats.items()]
    if folder_set:
        forms.append(f"a folder (no extension): {', '.join(folder_set)}")
    if stdout_format:
        forms.append(f"- standard output ({stdout_format})")
    p.add_argument("--out", action=_OutAction, dest="outputs", metavar="PATH", default=None,
                   help=f"write the result; the format follows the extension: {'; '.join(forms)}; repeat for "
                        f"several (e.g. {example})")


def add_deprecated_out_alias(p, old: str, example: str, metavar: str) -> None:
    """``old`` (--json, --plot, --report): accepted for one release, adds to ``--out``, with a warning."""
    p.add_argument(old, action=_OutAction, dest="outputs", new_form=f"--out {example}", metavar=metavar,
                   help=argparse.SUPPRESS)


# what a deprecated alias accepted before (its value keeps that meaning)
_ALIAS_SUFFIXES = {"--json": (".json",), "--plot": FIGURE_SUFFIXES}


@dataclass
class OutputPlan:
    """The checked outputs of one run: files (path, extension, flag), folders (path, flag), stdout."""

    command: str
    files: list = field(default_factory=list)
    folders: list = field(default_factory=list)
    folder_set: tuple = ()
    stdout_format: str | None = None
    _data_stream: object = None

    @property
    def to_stdout(self) -> bool:
        return self.stdout_format is not None

    @property
    def requested(self) -> bool:
        return bool(self.files or self.folders or self.to_stdout)

    def wants(self, ext: str) -> bool:
        """Some output needs the content of this extension (figures: any of them)."""
        exts = {e for _, e, _ in self.files}
        if self.folders:
            exts |= {Path(n).suffix for n in self.folder_set}
        if self.stdout_format:
            exts.add(self.stdout_format)
        if ext in FIGURE_SUFFIXES:
            return bool(exts & set(FIGURE_SUFFIXES))
        return ext in exts

    def divert_summary(self) -> None:
        """With ``--out -``: the command's own lines go to stderr from now on, the data to the standard
        output of this moment (:func:`fwnav.cli.main` puts sys.stdout back when the command returns)."""
        if self.to_stdout and self._data_stream is None:
            self._data_stream = sys.stdout
            sys.stdout = sys.stderr

    def write(self, produce: Callable[[str], object]) -> list[Path]:
        """Write every output; ``produce(ext)`` returns text, a matplotlib Figure, or a writer
        ``callable(path)`` that writes the file whole itself. Returns the written paths."""
        written: list[Path] = []
        cache: dict[str, object] = {}

        def content(ext: str):
            key = "figure" if ext in FIGURE_SUFFIXES else ext
            if key not in cache:
                cache[key] = produce(ext)
            return cache[key]

        for path, ext, flag in self.files:
            written.append(_write_one(flag, path, ext, content(ext)))
        for folder, flag in self.folders:
            with output_folder(flag, folder, self.command) as stage:
                for name in self.folder_set:
                    _write_one(flag, stage / name, Path(name).suffix, content(Path(name).suffix))
            written.extend(folder / name for name in self.folder_set)
        if self.to_stdout:
            self.write_stdout(content(self.stdout_format))
        return written

    def write_stdout(self, data) -> None:
        """``--out -``: the data (text, or a writer of a file) on the command's standard output."""
        _to_stdout(data, self._data_stream or sys.stdout)


def _write_one(flag: str, path: Path, ext: str, data) -> Path:
    if isinstance(data, str):
        return write_text(flag, path, data)
    if callable(data):
        return write_whole(flag, path, data)
    return write_figure(flag, path, data)


def _to_stdout(data, stream) -> None:
    if isinstance(data, str):
        stream.write(data)
        stream.flush()
        return
    tmp = Path(tempfile.mkdtemp(prefix="fwnav-stdout-"))
    try:
        data(tmp / "out")
        with open(tmp / "out", encoding="utf-8") as f:
            shutil.copyfileobj(f, stream)
        stream.flush()
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _is_folder(value: str, path: Path) -> bool:
    """A folder: one that exists, a name without an extension, or a name ending in a slash."""
    return path.is_dir() or path.suffix == "" or str(value).endswith(("/", os.sep))


def plan_outputs(args, command: str, formats, folder_set: tuple[str, ...] = (), stdout_format: str | None = None,
                 inputs=()) -> OutputPlan:
    """Check every ``--out`` (and alias) of ``args.outputs`` before any work; returns the plan."""
    plan = OutputPlan(command, folder_set=tuple(folder_set))
    inputs = tuple(i for i in inputs if i is not None)
    seen: list[tuple[str, Path | None]] = []
    for flag, value in getattr(args, "outputs", None) or []:
        if value == STDOUT:
            if stdout_format is None:
                raise InputError(f"{flag} -: {command} writes no standard-output form; give a file or a folder")
            if plan.to_stdout:
                raise InputError(f"{flag} -: standard output given twice; give it once")
            plan.stdout_format = stdout_format
            continue
        path = Path(value).expanduser()
        if flag == "--report" or (flag == "--out" and _is_folder(value, path)):
            if not folder_set:
                raise InputError(f"{flag} {value}: {command} writes single files; give a name ending in "
                                 f"{' or '.join(formats)}")
            plan.folders.append((check_output_folder(value, flag, inputs, folder_set), flag))
            seen.append((flag, path))
            continue
        suffixes = _ALIAS_SUFFIXES.get(flag, tuple(formats))
        checked = check_output(value, flag, suffixes, inputs)
        plan.files.append((checked, checked.suffix.lower(), flag))
        seen.append((flag, checked))
    check_distinct(*seen)
    plan.divert_summary()
    return plan


def refuse_file_out(value, option: str, command: str, writes: str) -> None:
    """A command that writes a folder only: ``-`` and a file name (an extension such as .json) are refused."""
    if value is None:
        return
    if str(value) == STDOUT:
        raise InputError(f"{option} -: {command} writes a folder ({writes}), not standard output; give a folder")
    path = Path(value)
    if path.suffix.lower() in _FILE_LIKE and not path.is_dir():
        raise InputError(f"{option} {value}: {command} writes a folder ({writes}); give a folder name without "
                         f"the {path.suffix} extension")

