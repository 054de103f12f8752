"""Validated API: search a design space (grid or NSGA-II) and extract the feasible Pareto front.

Objectives (both minimised internally): the performance (-eta_e, or the input power) and the
actuator mass. ``grid`` evaluates every design of the product space; ``nsga2`` runs pymoo's
NSGA-II over the level indices of the varied variables (integer genes, SBX + polynomial mutation
with rounding repair, seeded), constraints as normalised violations. Its front is taken over every
design it evaluated, so it is directly comparable with the grid's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from fwnav.design.evaluate import DesignTable
from fwnav.design.run import Engine
from fwnav.design.space import DesignSpace, SpaceError

__all__ = ["SearchResult", "search", "pareto_front", "objective_values", "hypervolume", "MAX_GRID_DESIGNS"]

MAX_GRID_DESIGNS = 20_000_000


@dataclass(frozen=True)
class SearchResult:
    """All evaluated designs (sorted by id), the feasible front's row positions, run statistics."""

    designs: DesignTable
    front: np.ndarray
    method: str
    evaluated: int
    reused: int
    elapsed_s: float
    workers: int
    scheduler: str
    status: str = "ok"
    message: str = ""

    @property
    def success(self) -> bool:
        """True when the search ran to the end (status "ok"), as scipy's OdeResult.success."""
        return self.status == "ok"

    def _best(self) -> dict | None:
        """The front's design of highest eta_e (the front holds only feasible designs)."""
        if len(self.front) == 0:
            return None
        c = self.designs.columns
        k = int(self.front[int(np.argmax(c["eta_e"][self.front]))])
        return {name: (v[k].item() if hasattr(v[k], "item") else v[k]) for name, v in c.items()}

    def __repr__(self) -> str:
        from resonator.results import result_repr

        best = self._best()
        return result_repr(self, designs=len(self.designs), feasible=int(np.count_nonzero(self.designs.columns["feasible"])),
                           front=int(len(self.front)), best_eta_e=float(best["eta_e"]) if best else float("nan"),
                           elapsed_s=float(self.elapsed_s))

    def to_dict(self) -> dict:
        """The run, the counts, the front's design ids and the best design's row (JSON-ready, SI in the keys)."""
        from resonator.results import plain

        ids = self.designs.columns["design_id"]
        return plain({"method": self.method, "designs": len(self.designs),
                      "feasible": int(np.count_nonzero(self.designs.columns["feasible"])),
                      "front_design_ids": [int(ids[k]) for k in self.front], "best": self._best(),
                      "evaluated": self.evaluated, "reused": self.reused, "elapsed_s": self.elapsed_s,
                      "workers": self.workers, "scheduler": self.scheduler,
                      "status": self.status, "message": self.message, "success": self.success})

    def to_json(self, indent: int | None = 2) -> str:
        """:meth:`to_dict` as JSON text."""
        from resonator.results import json_text

        return json_text(self.to_dict(), indent)

    def summary(self) -> str:
        """The search in a few lines: counts, rate, the feasible front and its best design."""
        from emfield.units import format_quantity

        n_feasible = int(np.count_nonzero(self.designs.columns["feasible"]))
        rate = (f", {self.evaluated / self.elapsed_s:.0f} designs/s" if self.evaluated and self.elapsed_s > 0 else "")
        lines = ["[[Design search]]", f"    status   = {self.status} ({self.message})",
                 f"    method   = {self.method}, {self.workers} worker(s), scheduler {self.scheduler}",
                 f"    designs  = {len(self.designs)}: {self.evaluated} computed{rate}, {self.reused} reused",
                 f"    feasible = {n_feasible}; Pareto front {len(self.front)} design(s)"]
        best = self._best()
        if best is not None:
            lines += ["[[Best on the front]] (highest eta_e)",
                      f"    eta_e            = {100 * best['eta_e']:.3g} %",
                      f"    actuator mass    = {format_quantity(best['actuator_mass_kg'], 'kg')}",
                      f"    input power      = {format_quantity(best['input_power_W'], 'W')}",
                      f"    winding          = {best['material']}, {int(best['turns'])} turns in {int(best['layers'])} "
                      f"layer(s) of {format_quantity(2 * best['wire_radius_m'], 'm')} wire"]
        return "\n".join(lines)


def objective_values(table: DesignTable, objective: str) -> np.ndarray:
    """(n, 2) minimised objectives: (-eta_e or input power W, actuator mass kg)."""
    c = table.columns
    perf = -c["eta_e"] if objective == "eta_e" else c["input_power_W"]
    return np.stack([perf, c["actuator_mass_kg"]], axis=1)


def pareto_front(table: DesignTable, objective: str) -> np.ndarray:
    """Positions of the feasible non-dominated designs, by increasing actuator mass."""
    feas = np.flatnonzero(table.columns["feasible"])
    if feas.size == 0:
        return feas
    f = objective_values(table, objective)[feas]
    order = np.lexsort((f[:, 0], f[:, 1]))  # by mass, then performance
    front = []
    best = math.inf
    for k in order:
        if f[k, 0] < best:
            front.append(feas[k])
            best = f[k, 0]
    return np.array(front, dtype=np.int64)


def hypervolume(points: np.ndarray, reference: np.ndarray) -> float:
    """Area dominated by 2-D minimisation points up to ``reference`` (pymoo's HV indicator)."""
    from pymoo.indicators.hv import HV

    inside = points[np.all(points < reference, axis=1)]
    return float(HV(ref_point=reference)(inside)) if inside.size else 0.0


def search(space: DesignSpace, out_dir, method: str | None = None, scheduler: str | None = None,
           workers: int | None = None, progress: bool = False, quiet: bool = False,
           dashboard: bool = False) -> SearchResult:
    """Evaluate the space by ``method`` (default: the SPACE file's) on Dask, storing chunks in out_dir.

    Parameters
    ----------
    space : DesignSpace
        The validated space.
    out_dir : str or Path
        Run directory (chunks, manifest).
    method : {'grid', 'nsga2'}, optional
        Search method.
    scheduler : str, optional
        Dask scheduler address; default a local cluster.
    workers : int, optional
        Local cluster size (default: :func:`fwnav.design.run.default_workers`; 0 = in this process).
    progress : bool
        tqdm bar with designs/s.
    quiet : bool
        Silence Dask's logs entirely.
    dashboard : bool
        Start the Dask dashboard of a local cluster.
    """
    method = space.search.method if method is None else method
    if method not in ("grid", "nsga2"):
        raise SpaceError(f"--search: expected grid or nsga2, got {method!r}")
    if method == "grid" and space.size > MAX_GRID_DESIGNS:
        raise SpaceError(f"{space.source}: [space] has {space.size:.3g} designs, above the grid limit "
                         f"{MAX_GRID_DESIGNS:.0e}; use --search nsga2")
    opt = space.search
    total = space.size if method == "grid" else opt.population * opt.generations
    with Engine(space, out_dir, scheduler, workers, progress, expected_total=total, quiet=quiet,
                dashboard=dashboard) as eng:
        if method == "grid":
            eng.evaluate(np.arange(space.size, dtype=np.int64))
        else:
            _nsga2(space, eng)
        designs = eng.stored()
        stats = (eng.evaluated, eng.reused, eng.elapsed_s, eng.workers)
    front = pareto_front(designs, opt.objective)
    return SearchResult(designs, front, method, stats[0], stats[1], stats[2], stats[3],
                        scheduler or ("in-process" if stats[3] == 0 else f"local cluster, {stats[3]} workers"),
                        message=f"{method}: {len(designs)} designs, {int(designs.columns['feasible'].sum())} feasible, "
                                f"{front.size} on the front")


def _violations(table: DesignTable, space: DesignSpace) -> np.ndarray:
    """(n, 6) normalised constraint values, <= 0 when satisfied (pymoo's G)."""
    c, con = table.columns, space.constraints

    def ratio(x, lim):
        return np.zeros_like(x) - 1.0 if math.isinf(lim) else x / lim - 1.0

    fits = np.isfinite(c["kem_rest_N_per_A"]) & (c["kem_rest_N_per_A"] != 0.0)
    g = np.stack([
        np.where(fits, -1.0, 1.0),
        ratio(c["actuator_mass_kg"], con.actuator_mass_kg_max),
        ratio(np.nan_to_num(c["current_rms_A"], nan=0.0), con.current_rms_A_max),
        ratio(np.nan_to_num(c["voltage_rms_V"], nan=0.0), con.voltage_rms_V_max),
        ratio(np.nan_to_num(c["current_density_A_per_m2"], nan=0.0), con.current_density_A_per_m2_max),
        con.kem_stroke_fraction_min - np.nan_to_num(c["kem_stroke_fraction"], nan=0.0),
    ], axis=1)
    return g


def _nsga2(space: DesignSpace, eng: Engine) -> None:
    from pymoo.algorithms.moo.nsga2 import NSGA2
    from pymoo.core.problem import Problem
    from pymoo.operators.crossover.sbx import SBX
    from pymoo.operators.mutation.pm import PM
    from pymoo.operators.repair.rounding import RoundingRepair
    from pymoo.operators.sampling.rnd import IntegerRandomSampling
    from pymoo.optimize import minimize

    names = space.names
    varied = [j for j, n in enumerate(names) if n in space.varied]
    if not varied:
        eng.evaluate(np.zeros(1, dtype=np.int64))
        return
    upper = np.array([space.shape[j] - 1 for j in varied], dtype=float)
    objective = space.search.objective

    class _Problem(Problem):
        def __init__(self):
            super().__init__(n_var=len(varied), n_obj=2, n_ieq_constr=6, xl=np.zeros(len(varied)), xu=upper,
                             vtype=int)

        def _evaluate(self, x, out, *args, **kwargs):
            lv = np.zeros((x.shape[0], len(names)), dtype=np.int64)
            lv[:, varied] = np.clip(np.round(x), 0, upper).astype(np.int64)
            table = eng.evaluate(space.encode(lv))
            f = objective_values(table, objective)
            # designs without coupling have no performance: the constraint ranks them, F stays finite
            f[:, 0] = np.nan_to_num(f[:, 0], nan=1e30)
            out["F"] = f
            out["G"] = _violations(table, space)

    algorithm = NSGA2(pop_size=space.search.population, sampling=IntegerRandomSampling(),
                      crossover=SBX(prob=0.9, eta=15, vtype=float, repair=RoundingRepair()),
                      mutation=PM(eta=20, vtype=float, repair=RoundingRepair()), eliminate_duplicates=True)
    minimize(_Problem(), algorithm, ("n_gen", space.search.generations), seed=space.search.seed, verbose=False)

