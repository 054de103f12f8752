"""fwnav._jit: the kernel groups, the cache check and the one compile message."""

import io
import subprocess
import sys
from types import SimpleNamespace

import pytest

from fwnav import _jit as J
from fwnav.progress import Progress


def test_every_group_names_cached_numba_dispatchers():
    for name, group in J.GROUPS.items():
        assert group.entries and group.compile_s > 0, name
        assert callable(getattr(J, group.warm)), name
        for module, attr in group.entries:
            disp = J._dispatcher(module, attr)
            assert disp._cache.__class__.__name__ == "FunctionCache", (name, attr)  # njit(cache=True)
    for command, groups in J.COMMAND_GROUPS.items():
        assert groups and set(groups) <= set(J.GROUPS), command


def test_with_csv_adds_the_writer_only_for_csv_output():
    assert J.with_csv(("hb",), "s.CSV") == ("hb", "csv")
    assert J.with_csv(("hb",), "s.json") == ("hb",)
    assert J.with_csv(("hb",), None) == ("hb",)


def test_the_message_and_the_phase_only_when_a_group_is_missing(monkeypatch):
    calls = []
    monkeypatch.setattr(J, "compile_groups", lambda groups: calls.append(tuple(groups)) or 0.0)
    monkeypatch.setattr(J, "missing", lambda groups: [g for g in groups if g == "hb"])
    monkeypatch.setattr(J.os, "getloadavg", lambda: (0.5, 0.5, 0.5))   # a quiet machine: the reference figure
    out = io.StringIO()
    progress = Progress(stream=out, threshold_s=0.0)
    assert J.ensure_compiled(("hb", "time"), progress) is True
    assert calls == [("hb",)]
    text = out.getvalue()
    assert text.count(f"compiling the solvers for this machine (once, about {J.GROUPS['hb'].compile_s:.0f} s)") == 1
    assert [r.name for r in progress.records] == ["compiling the solvers"]
    out2 = io.StringIO()
    assert J.ensure_compiled(("time",), Progress(stream=out2, threshold_s=0.0)) is False
    assert out2.getvalue() == "" and calls == [("hb",)]


def test_the_estimate_stretches_with_the_load(monkeypatch):
    monkeypatch.setattr(J.os, "cpu_count", lambda: 2)
    monkeypatch.setattr(J.os, "getloadavg", lambda: (8.0, 8.0, 8.0))
    lists = [["hb"], ["time", "rk4"]]
    longest = max(J.GROUPS["hb"].compile_s, J.GROUPS["time"].compile_s + J.GROUPS["rk4"].compile_s)
    assert J.expected_seconds(lists) == pytest.approx(4.0 * longest)
    monkeypatch.setattr(J.os, "getloadavg", lambda: (0.1, 0.1, 0.1))
    assert J.expected_seconds(lists) == pytest.approx(longest)


def test_quiet_progress_says_nothing(monkeypatch):
    monkeypatch.setattr(J, "compile_groups", lambda groups: 0.0)
    monkeypatch.setattr(J, "missing", lambda groups: list(groups))
    out = io.StringIO()
    assert J.ensure_compiled(("csv",), Progress(quiet=True, stream=out))
    assert out.getvalue() == ""


def test_module_entry_refuses_unknown_groups():
    assert J.main(["nope"]) == 2
    assert J.main([]) == 2


@pytest.mark.slow
def test_a_cold_cache_compiles_once_and_says_so(tmp_path):
    """In a fresh numba cache the first `fwnav sweep --method time` says it compiles; the cache check
    then finds the group and a second run says nothing (numba's own index, not a marker file)."""
    env = {"NUMBA_CACHE_DIR": str(tmp_path / "numba"), "PATH": "/usr/bin:/bin"}
    cmd = [sys.executable, "-c", "from fwnav.cli import main; raise SystemExit(main())", "sweep", "--method", "time",
           "--current-rms", "0.02", "--f-start", "250", "--f-stop", "280", "--points", "3", "--coupling", "constant"]
    probe = [sys.executable, "-c", "from fwnav._jit import missing; print(missing(['time']))"]
    assert subprocess.run(probe, env=env, capture_output=True, text=True, check=True).stdout.strip() == "['time']"
    first = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    assert first.returncode == 0, first.stderr
    assert first.stderr.count("compiling the solvers for this machine (once, about") == 1
    assert subprocess.run(probe, env=env, capture_output=True, text=True, check=True).stdout.strip() == "[]"
    second = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=900)
    assert second.returncode == 0 and "compiling the solvers" not in second.stderr


def test_split_balances_and_keeps_a_group_after_the_one_it_runs(monkeypatch):
    groups = ["hb", "diagnose", "time", "rk4", "dopri5", "design", "csv"]
    lists = J.split(groups, 2)
    assert len(lists) == 2 and sorted(g for lst in lists for g in lst) == sorted(groups)
    # a group whose warm-up runs another's kernels lands after it, in the same list
    monkeypatch.setattr(J, "AFTER", {"csv": "hb"})
    home = next(lst for lst in J.split(groups, 2) if "hb" in lst)
    assert home.index("csv") > home.index("hb")
    costs = sorted(J.compile_seconds(lst) for lst in lists)
    assert costs[1] - costs[0] <= max(J.GROUPS[g].compile_s for g in groups)   # greedy bound
    assert len(J.split(groups, 1)) == 1 and sorted(J.split(groups, 1)[0]) == sorted(groups)
    assert J.split(["diagnose"], 2) == [["diagnose"]]   # without hb in the set it stands alone


@pytest.mark.slow
def test_processes_side_by_side_fill_the_cache(tmp_path, monkeypatch):
    """Two `python -m fwnav._jit` processes in an empty cache: afterwards this process finds both
    groups cached (the children wrote numba's shared cache)."""
    probe = [sys.executable, "-c", "from fwnav._jit import missing; print(missing(['csv', 'rk4']))"]
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    assert subprocess.run(probe, capture_output=True, text=True, check=True).stdout.strip() == "['csv', 'rk4']"
    assert J.compile_in_processes(["csv", "rk4"], 2) == []
    assert subprocess.run(probe, capture_output=True, text=True, check=True).stdout.strip() == "[]"


def test_diagnose_compiles_the_kernels_of_the_data_it_has():
    from fwnav.commands.diagnose import kernel_groups

    def data(**kinds):
        return SimpleNamespace(**{k: kinds.get(k, []) for k in ("sweeps", "ring_downs", "statics", "series")})

    base = J.COMMAND_GROUPS["diagnose"]
    assert kernel_groups(data(sweeps=[1]), base) == base
    assert kernel_groups(data(series=[1]), base) == ("timeseries",)
    assert kernel_groups(data(ring_downs=[1], series=[1]), base) == (*base, "timeseries")
    assert kernel_groups(data(), base) == base


@pytest.mark.slow
def test_the_new_groups_warm_ups_compile_their_entry_kernels(tmp_path, monkeypatch):
    """The k_em table, time-series and continuation warm-ups leave every entry kernel of their group in
    an empty cache (the continuation after the HB sweep it shares its Newton kernels with)."""
    groups = ["emfield", "timeseries", "hb", "hb-continuation"]
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    probe = [sys.executable, "-c", f"from fwnav._jit import missing; print(missing({groups!r}))"]
    assert subprocess.run(probe, capture_output=True, text=True, check=True).stdout.strip() == repr(groups)
    subprocess.run([sys.executable, "-m", "fwnav._jit", *groups], check=True, timeout=900)
    assert subprocess.run(probe, capture_output=True, text=True, check=True).stdout.strip() == "[]"


_TABLE_USES = """
import json
import numpy as np
from emfield import get_table, paper_prototype
from emfield.coupling import compute_coupling
from emfield.inductance import inductance_report
from emfield.interp_kernels import kem_interp
from fwnav._jit import GROUPS, _dispatcher

device = paper_prototype()
for method in ("per_turn", "sliding_average"):
    table = get_table(device, method=method)          # loaded, with its point check
    for s in (table.z_m, np.linspace(-1e-4, 1e-4, 3)):  # on its own (read-only) grid, and elsewhere
        table.kem_at(s), table.slope_at(s)
    kem_interp(0.0, table.z0_m, table.dz_m, table.kem_N_per_A, table.dkem_dz_N_per_A_m)
compute_coupling(device, np.linspace(-1e-4, 1e-4, 3), "sliding_average", 3)
inductance_report(device.coil, 1.0, 100.0)
print(json.dumps({name: sum(_dispatcher(module, name).stats.cache_misses.values())
                  for module, name in GROUPS["emfield"].entries}))
"""


@pytest.mark.slow
def test_the_emfield_group_covers_what_a_loaded_table_runs(tmp_path, monkeypatch):
    """After the emfield warm-up, a process that loads the prototype's tables (per turn and sliding
    average), interpolates them on their read-only grids and elsewhere, and computes the coil's
    inductance compiles none of the group's kernels: each version it needs came from the warm-up."""
    import json

    # both tables in a cache of this test's own, built beforehand (with the usual numba cache), so
    # that the run below loads them whatever other tests left in the shared one
    monkeypatch.setenv("FWNAV_CACHE", str(tmp_path / "tables"))
    build = ("from emfield import get_table, paper_prototype\n"
             "for method in ('per_turn', 'sliding_average'):\n    get_table(paper_prototype(), method=method)")
    subprocess.run([sys.executable, "-c", build], check=True, timeout=900)
    tables = {p: p.stat().st_mtime_ns for p in (tmp_path / "tables").glob("*.h5")}
    assert len(tables) == 2
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path / "numba"))
    subprocess.run([sys.executable, "-m", "fwnav._jit", "emfield"], check=True, timeout=900)
    run = subprocess.run([sys.executable, "-c", _TABLE_USES], capture_output=True, text=True, timeout=900)
    assert run.returncode == 0, run.stderr[-2000:]
    assert {p: p.stat().st_mtime_ns for p in (tmp_path / "tables").glob("*.h5")} == tables  # loaded, not built
    misses = json.loads(run.stdout.strip().splitlines()[-1])
    assert set(misses) == {name for _, name in J.GROUPS["emfield"].entries}
    assert not any(misses.values()), misses
