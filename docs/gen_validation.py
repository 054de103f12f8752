"""Regenerate docs/validation.md: what is validated, against what, and the list of every test.

The summary table at the top is written by hand (below, ``SUMMARY``); the test list is read from
the test files themselves (module docstring + each test's name and first docstring line), so it
cannot miss a test. Run: python docs/gen_validation.py
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
TESTS = ROOT / "tests"

SUMMARY = """# Validation: what is checked, and against what

Physics is validated against **independent references written for the tests** (closed forms,
elliptic integrals, scipy `solve_ivp` at tight tolerance, energy balance), never against numbers
the code printed. The README's test command runs the fast selection; `.ci/run` also runs the tests
marked `slow` (`pytest -m slow`). `pytest tests/emfield/test_field.py -q` runs one module.

| what | reference it is checked against | tests |
|---|---|---|
| B_r of the magnet (Magpylib) and the per-turn k_em table | equivalent current sheet with complete elliptic integrals (Bulirsch cel, own code), ≤ 1e-9 relative | `emfield/test_field.py`, `emfield/test_sheet.py`, `emfield/test_coupling.py` |
| k_em limits and invariants | far field → dipole; centred coil → k_em(0) = 0 and odd; scaling all lengths by a scales k_em by a; reciprocity k_em = dΦ/ds ≤ 1e-6; the default range holds the peak and the fringe | `emfield/test_coupling.py`, `emfield/test_table.py` |
| coil resistance (Table 1), winding geometry | ρℓ/(πa²) with the paper's and the true wire length; the closed-form wire length against a turn-by-turn sum; turn centres and cross-section quadrature | `emfield/test_coupling.py`, `emfield/test_winding.py`, `emfield/test_geometry.py` |
| coil temperature rise | R_b I² over convection from the outer cylinder, by hand | `emfield/test_thermal.py` |
| coil inductance | Neumann integral and Magpylib Circle fields; the layer-pair sum equals the all-pairs sum | `emfield/test_inductance.py` |
| k_em interpolation kernel | cubic Hermite error bound, C¹ continuity; outside the table an error unless clamped | `emfield/test_interp.py`, `emfield/test_table.py` |
| HDF5 cache | hit without field computation, invalidation, corruption and a checksum of the arrays, two concurrent builders, a full disk | `emfield/test_cache.py` |
| device files | every bad input gets one message naming file/key/expectation; cross-checks of the geometry and the mechanics | `emfield/test_device.py` |
| model and force kernels | closed forms of every force term; packing of the parameter array | `resonator/test_kernels.py`, `resonator/test_model.py` |
| time-domain solvers | transient vs scipy DOP853 (rtol 1e-11); linear steady state vs the closed form \\|Z\\| = k_em I/√((k−mω²)² + (Rω)²); hysteresis; parallel = serial; the RK4 step from the fastest time scale (quasi-static closed form far below resonance, static balance of a very stiff spring, DOPRI5); both sweep engines through one call | `resonator/test_simulate.py`, `resonator/test_steady.py` |
| harmonic balance | closed-form linear response; a test-local RK4 written term by term; Duffing HB vs time domain on the stable branch; folds vs time-domain jumps; the chord-Newton fast path vs full Newton and H = 15 / DOP853 | `resonator/test_hb.py`, `resonator/test_hb_fastpath.py` |
| power ledger | closure ≤ 1e-6 (default) and ≤ 1e-9 (tight); energy conservation without damping and drive; closed-form linear powers; the paper's readings | `resonator/test_power.py` |
| the paper's Sections IV–V | Fig. 8 (267 Hz independent of amplitude), Fig. 10 (shift, jumps, hysteresis), Section V arithmetic | `resonator/test_paper.py` |
| measured-data reader | every bad input (file/line/column); dropouts and outliers reported, never silently dropped | `diagnosis/test_measured.py` |
| diagnosis | a seeded generator hides an effect (or none, or two) in CSV files; `fwnav diagnose` must name it with its sign; weak effects give []; JSON schema; features against closed forms; the strong regime (Q 100–1000) and the real frid_magmech sweeps | `diagnosis/test_hidden_effects.py`, `diagnosis/test_diagnose.py`, `diagnosis/test_strong_regime.py`, `diagnosis/test_vocabulary.py` |
| time series and Silverbox | scipy solve_ivp on the continuous-time ODE; the real Silverbox record (skipped, with the reason, when the data folder is absent) | `diagnosis/test_timeseries.py`, `diagnosis/test_silverbox.py` |
| `fwnav reproduce` and its report | every linked file is a PNG that decodes; every figure axis has a unit (recorded from the Figure objects before saving, `figures.json`); every number on the page has a data-key and equals summary.json; no number with a unit outside a keyed element; no external resource; exit codes 0/1/2 | `fwnav/test_reproduce.py`, `fwnav/test_report.py`, `fwnav/test_figures.py`, `fwnav/test_progress.py` |
| the CLI | `--help` of every command (nested ones too) has a one-line example; `--version`; exit codes 0/1/2; `--quiet`/`--verbose`; CSV schemas of simulate/sweep/efficiency; outputs checked before the work and written atomically; one flag style | `fwnav/test_cli*.py` |
| examples | the three scripts in examples/ run as written | `fwnav/test_examples.py` |
| `fwnav design` | the closed-form coupling vs the Magpylib per-turn table ≤ 1e-9 and Maxwell's formula; η_e = β/(β + R_m) vs the Bond Graph ledger; masses and resistance by hand; grid vs NSGA-II fronts; resume; bit-identical on 1 and 2 workers of a real scheduler | `emfield/test_closed_form.py`, `fwnav/design/test_design_*.py` |
| the layout | each package imports only those to its left; kernels import no edges; only fwnav prints | `test_architecture.py` |

Speed is not tested here; it is measured by the scripts in `benchmarks/` (see
[benchmarks.md](benchmarks.md)).

## Every test

"""


def _first_line(doc: str | None) -> str:
    return (doc or "").strip().splitlines()[0].strip() if doc and doc.strip() else ""


def _tests_of(path: Path) -> tuple[str, list[tuple[str, str, bool]]]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    module_doc = _first_line(ast.get_docstring(tree))
    out = []
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.name.startswith("test"):
            slow = any("slow" in ast.unparse(d) for d in node.decorator_list)
            out.append((node.name, _first_line(ast.get_docstring(node)), slow))
        if isinstance(node, ast.ClassDef) and node.name.startswith("Test"):
            for sub in node.body:
                if isinstance(sub, (ast.FunctionDef, ast.AsyncFunctionDef)) and sub.name.startswith("test"):
                    slow = any("slow" in ast.unparse(d) for d in sub.decorator_list)
                    out.append((f"{node.name}.{sub.name}", _first_line(ast.get_docstring(sub)), slow))
    names = {n for n, _, _ in out}
    ordered = sorted(set(out), key=lambda t: (t[0].count("."), [n for n, _, _ in out].index(t[0])))
    assert len(ordered) == len(names)
    return module_doc, ordered


def render() -> str:
    parts = [SUMMARY]
    total = 0
    files = sorted(TESTS.rglob("test_*.py"))
    for path in files:
        doc, tests = _tests_of(path)
        total += len(tests)
        parts.append(f"### `{path.relative_to(ROOT).as_posix()}` ({len(tests)} tests)\n")
        if doc:
            parts.append(f"{doc}\n")
        for name, line, slow in tests:
            mark = " *(slow)*" if slow else ""
            parts.append(f"- `{name}`{mark}" + (f" — {line}" if line else ""))
        parts.append("")
    parts.insert(1, f"{total} test functions in {len(files)} modules "
                    "(parametrised cases count once).\n")
    return "\n".join(parts) + "\n"


def main() -> int:
    target = Path(__file__).with_name("validation.md")
    target.write_text(render(), encoding="utf-8")
    print(f"wrote {target}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
