"""fwnav: the application around :mod:`emfield`, :mod:`resonator` and :mod:`resonator.diagnosis`.

The ``fwnav`` command (:mod:`fwnav.cli`, one module per subcommand in :mod:`fwnav.commands`),
the main job :func:`reproduce` (the one-page report of the paper prototype), the report pages and
figures, and the progress display. This is the only package that prints.

The last package of the import order; the physics and the identification are imported from the
packages to its left::

    emfield ─► resonator ─► resonator.diagnosis ─► fwnav

Its modules by role (the roles: docs/architecture.md): no kernels; a validated API of its own
(:mod:`fwnav.design`'s space, evaluation and search, :class:`fwnav.reproduce.ReproduceConfig`); the rest
are edges (the CLI, the `fwnav reproduce` pipeline and its pages, figures, files, progress).
"""

from importlib.metadata import PackageNotFoundError as _PackageNotFoundError
from importlib.metadata import version as _version

try:
    __version__ = _version("fwnav")
except _PackageNotFoundError:  # a source tree that was never installed
    __version__ = "0+unknown"

# The main job is fwnav.reproduce.reproduce(ReproduceConfig(...)); it is not re-exported here so
# that the name fwnav.reproduce keeps one meaning (the module).
__all__ = ["__version__", "main"]


def __getattr__(name: str):
    # fwnav.main without importing the CLI (numpy, h5py, numba) with the package: the console
    # script (fwnav._console) imports it under its Ctrl-C guard
    if name == "main":
        from fwnav.cli import main

        return main
    raise AttributeError(f"module 'fwnav' has no attribute {name!r}")
