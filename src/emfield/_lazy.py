"""Validated API (packaging): package attributes imported on first use (PEP 562), for the packages'
``__init__`` modules.

`import emfield.errors` (the CLI, the readers) then costs no Magpylib, SciPy or numba import; this
is most of the start-up of a command that refuses its input at once. ``from emfield import
get_table`` and ``emfield.cache`` work as with eager imports.
"""

from __future__ import annotations

import importlib
from typing import Callable


def lazy_exports(package: str, exports: dict[str, str], namespace: dict) -> tuple[Callable, Callable]:
    """``(__getattr__, __dir__)`` for ``package``: ``exports`` maps each public name to its module;
    a submodule name imports the submodule. A name once imported is kept in ``namespace``."""
    def __getattr__(name: str):
        module = exports.get(name)
        if module is None:
            try:
                return importlib.import_module(f"{package}.{name}")
            except ModuleNotFoundError as exc:
                if exc.name != f"{package}.{name}":
                    raise                      # the submodule exists but one of its imports is missing
                raise AttributeError(f"module {package!r} has no attribute {name!r}") from None
        value = getattr(importlib.import_module(module), name)
        namespace[name] = value
        return value

    def __dir__() -> list[str]:
        return sorted(set(namespace) | set(exports))

    return __getattr__, __dir__
