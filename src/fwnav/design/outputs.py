"""Edge: what `fwnav design` writes in DIR: CSVs, best.toml, figures and design.html.

* ``designs.csv`` (every evaluated design, by id) and ``pareto.csv`` (the feasible front);
* ``best.toml``: the device file of the chosen front point (the most efficient feasible design, or
  the one of least input power with ``objective = "input_power"``), read by
  :func:`emfield.load_device` and ``fwnav reproduce --device``;
* ``pareto.png`` (front, all feasible designs, the paper prototype marked), ``eta_map.png`` (best
  eta_e over the two map variables), ``kem.png`` (k_em(s) of the best design and the prototype);
* ``design.html``: what changed from the prototype and why, and the time-domain re-check.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from emfield import load_device, paper_prototype
from emfield.loop_kernels import winding_kem
from emfield.geometry import cross_section_rule
from fwnav.design.csvfile import take, write_csv
from fwnav.design.evaluate import DesignTable, device_values, electrical_efficiency, evaluate_values, prototype_values
from fwnav.design.materials import conductance_per_mass
from fwnav.design.search import SearchResult
from fwnav.design.space import DesignSpace

__all__ = ["Chosen", "choose_best", "device_toml", "eta_map", "write_tables", "write_best_toml", "write_figures",
           "write_html", "prototype_row", "explain_changes"]


PAPER_PROTOTYPE = "paper prototype"


@dataclass(frozen=True)
class Chosen:
    """The chosen front point (a one-row table) and the baseline (the paper prototype, or the user's
    ``--device``) evaluated the same way; ``baseline_name`` names it in the lines and figures."""

    best: DesignTable
    prototype: DesignTable
    status: str = "ok"
    message: str = ""
    baseline_name: str = PAPER_PROTOTYPE
    declared_resistance_ohm: float | None = None


def prototype_row(space: DesignSpace, device=None) -> DesignTable:
    """The baseline evaluated as a design under the space's target and constraints: the paper
    prototype, or ``device`` (an :class:`emfield.Device`) when given."""
    if device is None:
        return evaluate_values(space, prototype_values(space))
    values, in_space = device_values(device, space)
    return evaluate_values(in_space, values)


def choose_best(result: SearchResult, space: DesignSpace, device=None, device_name: str | None = None) -> Chosen:
    """Most efficient (or least input power) feasible design; status 'none' when nothing is feasible.
    ``device`` (with its file name ``device_name``) replaces the paper prototype as the baseline."""
    proto = prototype_row(space, device)
    name = PAPER_PROTOTYPE if device is None else (device_name or "the device")
    declared = (paper_prototype() if device is None else device).coil.resistance_ohm
    if result.front.size == 0:
        return Chosen(take(result.designs, np.array([], dtype=np.int64)), proto, "none",
                      "no feasible design: relax [constraints] or widen [space]", name, declared)
    c = take(result.designs, result.front).columns
    k = int(np.argmax(c["eta_e"]) if space.search.objective == "eta_e" else np.argmin(c["input_power_W"]))
    return Chosen(take(result.designs, result.front[[k]]), proto, baseline_name=name, declared_resistance_ohm=declared)


def _row(table: DesignTable) -> dict:
    return {k: v[0] for k, v in table.columns.items()}


def device_toml(row: dict, space: DesignSpace) -> str:
    """A device file (emfield.device format) of one design row."""
    mat = space.materials[row["material"]]

    def f(x) -> str:
        return repr(float(x))

    return "\n".join([
        f"# Chosen by `fwnav design` (design id {int(row['design_id'])}, {row['material']} wire, "
        f"density {mat.density_kg_per_m3:g} kg/m^3).",
        f"# eta_e {row['eta_e']:.4f} at {space.target.amplitude_m:g} m, {space.target.frequency_Hz:g} Hz; "
        f"actuator mass {row['actuator_mass_kg']:.6g} kg.",
        "# resistance_ohm is not declared: it follows from the wire length and resistivity_ohm_m.",
        "",
        "[magnet]",
        f"diameter_m = {f(row['magnet_diameter_m'])}",
        f"height_m = {f(row['magnet_height_m'])}",
        f"polarization_T = {f(row['polarization_T'])}",
        "",
        "[coil]",
        f"inner_radius_m = {f(row['coil_inner_radius_m'])}",
        f"wire_radius_m = {f(row['wire_radius_m'])}",
        f"turns = {int(row['turns'])}",
        f"layers = {int(row['layers'])}",
        f"insulation_m = {f(row['insulation_m'])}",
        f"resistivity_ohm_m = {f(mat.resistivity_ohm_m)}",
        "",
        "[mechanics]",
        f"mass_kg = {f(row['moving_mass_kg'])}            # structure + magnet",
        f"stiffness_N_per_m = {f(row['stiffness_N_per_m'])}  # k = m (2 pi f1)^2",
        f"damping_N_s_per_m = {f(space.target.mechanical_damping_N_s_per_m)}",
        f"rest_offset_m = {f(row['rest_offset_m'])}",
        "",
    ])


def write_tables(result: SearchResult, out_dir) -> list[Path]:
    """designs.csv and pareto.csv."""
    out = Path(out_dir)
    return [write_csv(result.designs, out / "designs.csv"), write_csv(take(result.designs, result.front), out / "pareto.csv")]


def write_best_toml(chosen: Chosen, space: DesignSpace, out_dir) -> Path:
    """best.toml, validated by reading it back with :func:`emfield.load_device`."""
    path = Path(out_dir) / "best.toml"
    path.write_text(device_toml(_row(chosen.best), space), encoding="utf-8")
    load_device(path)
    return path


def _kem_curve(row: dict, space: DesignSpace, s: np.ndarray) -> np.ndarray:
    rule = cross_section_rule(space.search.quadrature)
    a, ins = float(row["wire_radius_m"]), float(row["insulation_m"])
    return winding_kem(s, 0.5 * float(row["magnet_diameter_m"]), float(row["magnet_height_m"]),
                       float(row["polarization_T"]), float(row["coil_inner_radius_m"]) + a + ins, 2.0 * (a + ins),
                       int(row["turns_per_layer"]), int(row["layers"]), a, rule.dx, rule.dy, rule.weight)


MAP_CELLS_MAX = 200   # cells per axis of eta_map.png: a 10 000 x 10 000 level space is drawn in 200 x 200
MAP_TICKS = 9


def eta_map(designs: DesignTable, space: DesignSpace) -> tuple[np.ndarray, tuple, tuple, bool]:
    """(grid [%], x levels, y levels, binned): the best feasible eta_e over the two map variables.

    One pass over the evaluated designs (their level indices decoded from the design ids), into at
    most :data:`MAP_CELLS_MAX` cells per axis (consecutive levels share a cell when there are more):
    the cost follows what is drawn, never the size of the level product.
    """
    xn, yn = space.map_variables
    xs, ys = space.levels[xn], space.levels[yn]
    nx, ny = min(len(xs), MAP_CELLS_MAX), min(len(ys), MAP_CELLS_MAX)
    c = designs.columns
    feas = np.asarray(c["feasible"], dtype=bool)
    idx = space.decode(np.asarray(c["design_id"], dtype=np.int64)[feas])
    names = list(space.levels)
    ix = idx[:, names.index(xn)] * nx // len(xs)
    iy = idx[:, names.index(yn)] * ny // len(ys)
    grid = np.full((ny, nx), np.nan)
    np.fmax.at(grid, (iy, ix), np.asarray(c["eta_e"], dtype=np.float64)[feas] * 100.0)
    return grid, xs, ys, (nx < len(xs) or ny < len(ys))


def write_figures(result: SearchResult, chosen: Chosen, space: DesignSpace, out_dir) -> list[Path]:
    """pareto.png, eta_map.png (when two map variables exist), kem.png."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    paths = []
    c = result.designs.columns
    feas = c["feasible"]
    perf_name = "eta_e" if space.search.objective == "eta_e" else "input_power_W"
    scale = 100.0 if perf_name == "eta_e" else 1e6
    label = "eta_e [%]" if perf_name == "eta_e" else "input power [uW]"
    proto = _row(chosen.prototype)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    ax.scatter(c["actuator_mass_kg"][feas] * 1e6, c[perf_name][feas] * scale, s=4, c="0.75", label="feasible designs")
    fr = take(result.designs, result.front).columns
    ax.plot(fr["actuator_mass_kg"] * 1e6, fr[perf_name] * scale, "o-", ms=3, c="C0", label="Pareto front")
    ax.plot([proto["actuator_mass_kg"] * 1e6], [proto[perf_name] * scale], "r*", ms=14, label=chosen.baseline_name)
    if chosen.status == "ok":
        b = _row(chosen.best)
        ax.plot([b["actuator_mass_kg"] * 1e6], [b[perf_name] * scale], "D", c="C2", ms=8, label="best.toml")
    if math.isfinite(space.constraints.actuator_mass_kg_max):
        ax.axvline(space.constraints.actuator_mass_kg_max * 1e6, ls="--", c="0.4", lw=1, label="mass budget")
    ax.set_xlabel("actuator mass (magnet + coil) [mg]")
    ax.set_ylabel(label)
    ax.set_title(f"{space.target.amplitude_m * 1e6:g} um at {space.target.frequency_Hz:g} Hz")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "pareto.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    if len(space.map_variables) == 2:
        xn, yn = space.map_variables
        grid, xs, ys, binned = eta_map(result.designs, space)
        fig, ax = plt.subplots(figsize=(6.4, 4.4))
        im = ax.imshow(grid, origin="lower", aspect="auto", cmap="viridis")

        def ticks(n_cells, values, name):
            pos = np.unique(np.linspace(0, n_cells - 1, min(n_cells, MAP_TICKS)).round().astype(int))
            first = pos * len(values) // n_cells         # the first level of each tick's cell
            return pos, [f"{values[k] * 1e6:g}" if name.endswith("_m") else f"{values[k]:g}" for k in first]

        ax.set_xticks(*ticks(grid.shape[1], xs, xn))
        ax.set_yticks(*ticks(grid.shape[0], ys, yn))
        ax.set_xlabel(xn.replace("_m", " [um]") if xn.endswith("_m") else xn)
        ax.set_ylabel(yn.replace("_m", " [um]") if yn.endswith("_m") else yn)
        fig.colorbar(im, ax=ax, label="best feasible eta_e [%] " + ("per cell of levels " if binned else "")
                     + "(blank: none feasible)")
        fig.tight_layout()
        paths.append(out / "eta_map.png")
        fig.savefig(paths[-1], dpi=120)
        plt.close(fig)

    s = np.linspace(-3e-3, 3e-3, 601)
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    a_t = space.target.amplitude_m
    for row, name, col in ((proto, chosen.baseline_name, "C3"),
                           (_row(chosen.best) if chosen.status == "ok" else None, "best.toml", "C2")):
        if row is None:
            continue
        ax.plot(s * 1e3, _kem_curve(row, space, s) * 1e3, c=col, label=name)
        r0 = float(row["rest_offset_m"])
        ax.axvspan((r0 - a_t) * 1e3, (r0 + a_t) * 1e3, color=col, alpha=0.15)
    ax.set_xlabel("s = magnet centre - coil centre [mm] (bands: rest +- stroke)")
    ax.set_ylabel("k_em [mN/A]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "kem.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


_LABELS = {
    "magnet_diameter_m": ("magnet diameter", 1e3, "mm"), "magnet_height_m": ("magnet height", 1e3, "mm"),
    "polarization_T": ("polarization", 1.0, "T"), "coil_inner_radius_m": ("coil inner radius", 1e3, "mm"),
    "coil_gap_m": ("gap to the magnet", 1e6, "um"), "wire_radius_m": ("wire radius", 1e6, "um"),
    "turns_per_layer": ("turns per layer", 1, ""), "layers": ("layers", 1, ""), "turns": ("turns", 1, ""),
    "rest_offset_m": ("rest offset", 1e3, "mm"),
}


def explain_changes(best: dict, proto: dict, space: DesignSpace) -> list[str]:
    """Sentences: each changed variable, then why eta_e moved (k_em, R_b, mass split, material)."""
    out = []
    for key, (name, sc, unit) in _LABELS.items():
        b, p = best[key], proto[key]
        if not np.isclose(float(b), float(p), rtol=1e-12, atol=0.0):
            out.append(f"{name}: {float(p) * sc:.4g} -> {float(b) * sc:.4g} {unit}".rstrip())
    if best["material"] != proto["material"]:
        mb, mp = space.materials[best["material"]], space.materials[proto["material"]]
        g = conductance_per_mass(mb) / conductance_per_mass(mp)
        out.append(f"wire: {proto['material']} -> {best['material']}: resistivity x{mb.resistivity_ohm_m / mp.resistivity_ohm_m:.2f}, "
                   f"density x{mb.density_kg_per_m3 / mp.density_kg_per_m3:.2f}, so {g:.2f} x the conductance per unit "
                   f"coil mass (1/(resistivity x density)): the same coil mass buys a {g:.2f} x lower R_b")
    rk = abs(best["kem_rest_N_per_A"] / proto["kem_rest_N_per_A"])
    rr = best["resistance_ohm"] / proto["resistance_ohm"]
    bb = best["kem_rest_N_per_A"] ** 2 / best["resistance_ohm"]
    bp = proto["kem_rest_N_per_A"] ** 2 / proto["resistance_ohm"]
    out.append(f"motor constant beta = k_em^2/R_b: {bp * 1e3:.4g} -> {bb * 1e3:.4g} mN s/m (x{bb / bp:.2f}; k_em x{rk:.2f}, "
               f"R_b x{rr:.2f}) against R_m = {space.target.mechanical_damping_N_s_per_m * 1e3:.4g} mN s/m, so eta_e = "
               f"beta/(beta+R_m): {proto['eta_e']:.2%} -> {best['eta_e']:.2%}")
    out.append(f"mass split: magnet {proto['magnet_mass_kg'] * 1e6:.2f} -> {best['magnet_mass_kg'] * 1e6:.2f} mg, coil "
               f"{proto['coil_mass_kg'] * 1e6:.2f} -> {best['coil_mass_kg'] * 1e6:.2f} mg (actuator "
               f"{proto['actuator_mass_kg'] * 1e6:.2f} -> {best['actuator_mass_kg'] * 1e6:.2f} mg); the links follow "
               f"the moving mass: k {proto['stiffness_N_per_m']:.4g} -> {best['stiffness_N_per_m']:.4g} N/m keeps "
               f"f1 = {space.target.frequency_Hz:g} Hz")
    return out


def write_html(result: SearchResult, chosen: Chosen, space: DesignSpace, out_dir, figures, recheck=None) -> Path:
    """design.html (jinja2 template ``fwnav/design/data/design.html.j2``)."""
    import jinja2

    text = resources.files("fwnav.design").joinpath("data", "design.html.j2").read_text(encoding="utf-8")
    env = jinja2.Environment(autoescape=True, undefined=jinja2.StrictUndefined)
    proto = _row(chosen.prototype)
    best = _row(chosen.best) if chosen.status == "ok" else None
    declared = chosen.declared_resistance_ohm
    keys = ("kem_rest_N_per_A", "resistance_ohm", "turns", "wire_radius_m", "material", "magnet_mass_kg", "coil_mass_kg",
            "actuator_mass_kg", "moving_mass_kg", "stiffness_N_per_m", "rest_offset_m", "eta_e", "current_rms_A",
            "voltage_rms_V", "input_power_W", "current_density_A_per_m2", "kem_stroke_fraction", "feasible", "reason")
    rows = [(k, _fmt(proto[k]), _fmt(best[k]) if best else "") for k in keys]
    html = env.from_string(text).render(
        space=space, result=result, best=best, proto=proto, rows=rows,
        changes=explain_changes(best, proto, space) if best else [],
        figures=[Path(p).name for p in figures], recheck=recheck,
        n_feasible=int(result.designs.columns["feasible"].sum()), chosen=chosen,
        baseline=chosen.baseline_name, declared_ohm=declared, declared_eta=None if declared is None else float(
            electrical_efficiency(proto["kem_rest_N_per_A"], declared, space.target.mechanical_damping_N_s_per_m)),
    )
    path = Path(out_dir) / "design.html"
    path.write_text(html, encoding="utf-8")
    return path


def _fmt(v) -> str:
    if isinstance(v, (str, bool, np.bool_)):
        return str(v) if v != "" else "-"
    if isinstance(v, (int, np.integer)):
        return str(int(v))
    return "" if math.isnan(float(v)) else f"{float(v):.5g}"
