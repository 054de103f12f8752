"""The import rule between the packages, read from the source (lazy imports inside functions too):

    emfield ─► resonator (physics) ─► resonator.diagnosis ─► fwnav

Each package imports only those to its left; kernels import no I/O, plotting or application code;
only fwnav prints.
"""

from __future__ import annotations

import ast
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


def _imports(path: Path, module: str):
    tree = ast.parse(path.read_text(encoding="utf-8"))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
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


KERNELS = [(p, m) for p, m in SOURCES if "kernels" in p.name or p.name in ("interp.py", "_sheet.py", "_loop.py")]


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
