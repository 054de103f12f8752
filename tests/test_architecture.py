"""The import rule between the packages, read from the source (lazy imports inside functions too):

    emfield ─► resonator (physics) ─► resonator.diagnosis ─► fwnav

Each package imports only those to its left; kernels import no I/O, plotting or application code;
only fwnav prints; the application holds no numerical kernels (no numba); no package imports a
``_private`` module or name of another package.
"""

from __future__ import annotations

import ast
import re
from collections import Counter
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
ORDER = ("emfield", "resonator", "resonator.diagnosis", "fwnav")
KERNEL_FORBIDDEN = ("h5py", "matplotlib", "fwnav", "jinja2", "dask", "distributed", "emfield.cache",
                    "emfield.device")


def _package_of(module: str) -> str:
    for name in reversed(ORDER):
        if module == name or module.startswith(name + "."):
            return name
    return ""


def _sources():
    for path in sorted(SRC.rglob("*.py")):
        rel = path.relative_to(SRC).with_suffix("")
        parts = rel.parts[:-1] if rel.name == "__init__" else rel.parts
        yield path, ".".join(parts)


def _import_nodes(path: Path, module: str):
    """(node, imported module) of every import statement, relative ones resolved."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            yield node, name


def _imports(path: Path, module: str):
    for node, name in _import_nodes(path, module):
        yield node.lineno, name


SOURCES = list(_sources())


def test_sources_found():
    names = {m for _, m in SOURCES}
    assert {"emfield", "resonator", "resonator.diagnosis", "fwnav"} <= names


@pytest.mark.parametrize("path,module", SOURCES, ids=[m for _, m in SOURCES])
def test_each_package_imports_only_those_to_its_left(path, module):
    own = ORDER.index(_package_of(module))
    for line, name in _imports(path, module):
        other = _package_of(name)
        if other:
            assert ORDER.index(other) <= own, f"{path}:{line}: {module} imports {name} ({other} is to its right)"


# Every kernel module is named *_kernels.py, so the rule needs no list of exceptions.
KERNELS = [(p, m) for p, m in SOURCES if p.name.endswith("_kernels.py")]


@pytest.mark.parametrize("path,module", KERNELS, ids=[m for _, m in KERNELS])
def test_kernels_import_no_edges(path, module):
    for line, name in _imports(path, module):
        assert not any(name == f or name.startswith(f + ".") for f in KERNEL_FORBIDDEN), \
            f"{path}:{line}: kernel module imports {name}"


@pytest.mark.parametrize("path,module", [(p, m) for p, m in SOURCES if _package_of(m) != "fwnav"],
                         ids=[m for p, m in SOURCES if _package_of(m) != "fwnav"])
def test_only_the_application_prints(path, module):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id == "print":
            pytest.fail(f"{path}:{node.lineno}: library code prints; warn through warnings/logging instead")
        if (isinstance(node, ast.Attribute) and node.attr in ("stderr", "stdout")
                and isinstance(node.value, ast.Name) and node.value.id == "sys"):
            pytest.fail(f"{path}:{node.lineno}: library code writes to sys.{node.attr}")


def _private_imports(path: Path, module: str):
    """(line, dotted name) of each import of a _private module or name of another package.

    The dotted name ends at its first private part: ``from resonator.csvwriter import write_csv`` and
    ``from resonator import _csv`` both give ``resonator.csvwriter``.
    """
    own = _package_of(module)
    for node, target in _import_nodes(path, module):
        names = [None] if isinstance(node, ast.Import) else [alias.name for alias in node.names]
        for name in names:
            other = _package_of(target)
            if not other or other == own:
                continue
            # a name imported from a package may be a submodule: resonator import _kernels
            parts = target.split(".") + ([name] if name else [])
            for k in range(len(other.split(".")), len(parts)):
                if parts[k].startswith("_"):
                    yield node.lineno, ".".join(parts[: k + 1])
                    break


# Private imports across packages still there, each in a file under concurrent edit (issue #21
# items 7, 10, 11) or of a shared private module not yet made public. An entry fixed must be
# removed here (test_pending_private_imports_are_current), so the list only shrinks.
PENDING_PRIVATE = {
    # json_text/plain are public in resonator.results; this import line sits next to the kernel imports
    "resonator.diagnosis.timeseries._fit": {"resonator._checks"},
}


@pytest.mark.parametrize("path,module", SOURCES, ids=[m for _, m in SOURCES])
def test_no_private_import_across_packages(path, module):
    allowed = PENDING_PRIVATE.get(module, set())
    for line, what in _private_imports(path, module):
        assert what in allowed, f"{path}:{line}: {module} imports {what}, private to another package"


def test_pending_private_imports_are_current():
    found = {(m, what) for p, m in SOURCES for _, what in _private_imports(p, m)}
    stale = sorted((m, w) for m, ws in PENDING_PRIVATE.items() for w in ws if (m, w) not in found)
    assert not stale, f"fixed, remove from PENDING_PRIVATE: {stale}"


@pytest.mark.parametrize("path,module", [(p, m) for p, m in SOURCES if _package_of(m) == "fwnav"],
                         ids=[m for p, m in SOURCES if _package_of(m) == "fwnav"])
def test_the_application_holds_no_kernels(path, module):
    """The physics lives in emfield and resonator: fwnav has no numba code and no *_kernels module."""
    assert not path.name.endswith("_kernels.py"), f"{path}: a kernel module in the application"
    for line, name in _imports(path, module):
        assert name != "numba" and not name.startswith("numba."), f"{path}:{line}: the application imports numba"


def test_kernel_modules_are_found_by_name():
    names = Counter(p.name for p, _ in KERNELS)
    # the renamed emfield kernels are among them, and no module named like a kernel hides elsewhere
    assert {"interp_kernels.py", "_sheet_kernels.py", "loop_kernels.py", "_elliptic_kernels.py",
            "designs_kernels.py"} <= set(names)
    for path, module in SOURCES:
        if "kernels" in path.name:
            assert path.name.endswith("_kernels.py"), f"{path}: a kernel module must be named *_kernels.py"


@pytest.mark.parametrize("path,module", SOURCES, ids=[m for _, m in SOURCES])
def test_docstrings_use_the_one_vocabulary(path, module):
    """Item 12 of issue 21: package order and module roles (kernels / validated API / edges), stated in
    docs/architecture.md; the numbered "Layer 1/2/3" of the old docstrings mixed the two."""
    text = path.read_text(encoding="utf-8")
    assert text.startswith('"""'), f"{path}: every module begins with a docstring that names its role"
    doc = text[3:text.find('"""', 3)]   # the module docstring, read without parsing the file
    assert not re.search(r"\blayers?\s*[123]\b|\bthree layers\b", doc, re.IGNORECASE), \
        f"{path}: its docstring speaks of layers; use the package order or the module roles of docs/architecture.md"
