"""Validated API: the paper's Sections IV–V reproduced as functions returning result dataclasses.

* :func:`fig8` — linear model, amplitude vs frequency for several currents: the resonance stays at
  f1 = sqrt(k/m)/2π = 267 Hz (Table 2 used values) whatever the amplitude.
* :func:`fig10` — linear vs Duffing (k_nl = 126e6 N/m³) at large amplitude, up and down sweeps: the
  resonance moves up, the sweeps jump and differ (hysteresis).
* :func:`section5` — the efficiency numbers at 60 mA rms (P_a, U_rms, P_u, η_t, Joule and mechanical
  shares), ours next to the paper's, the paper's own arithmetic, and the reading of its
  "P_u = P_I + P_C" (rms / amplitude / reactive power, at which frequency) that its numbers imply.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from scipy.optimize import brentq

from emfield.errors import InputError
from emfield.units import format_number
from resonator.model import Model
from resonator.power import PowerLedger, power_ledger
from resonator.steady import SweepResult, sweep

__all__ = [
    "PAPER_SECTION5", "PAPER_RESONANCE_HZ", "PAPER_TABLE2", "PAPER_MEAN_MASS_KG", "PAPER_CUBIC_STIFFNESS_N_PER_M3", "FIG8_CURRENTS_RMS_A",
    "FIG10_CURRENT_RMS_A", "paper_model", "fig8", "fig10", "section5", "Fig8Result", "Fig10Result",
    "Section5Result", "Section5Row",
]

PAPER_RESONANCE_HZ = 267.0
# Paper, Table 2: (theoretical range or None, measured range, used value) in SI units.
PAPER_TABLE2: dict[str, tuple[tuple[float, float] | None, tuple[float, float], float]] = {
    "stiffness_N_per_m": ((17.0, 37.8), (18.7, 19.6), 19.1),
    "mass_kg": ((6.16e-6, 7.04e-6), (5.97e-6, 6.85e-6), 6.78e-6),
    "damping_N_s_per_m": (None, (0.00045, 0.001), 0.00085),
}
PAPER_MEAN_MASS_KG = 6.29e-6  # Section III.B.2: mean of the 13 weighed samples
PAPER_CUBIC_STIFFNESS_N_PER_M3 = 126e6
FIG8_CURRENTS_RMS_A = (0.01, 0.02, 0.04, 0.06, 0.08)
FIG10_CURRENT_RMS_A = 0.08
F_START_HZ = 200.0
F_STOP_HZ = 350.0
DEFAULT_POINTS = 301
# Section V as printed: 60 mA rms, P_a = 288 uW, U_rms = 4.8 mV, P_u = 4.6 uW, eta_t = 1.4 %,
# Joule 98 % of the losses (Fig. 11a), mechanical damping 27 % (Fig. 11b).
PAPER_SECTION5 = {
    "current_rms_A": 0.060,
    "P_a_W": 288e-6,
    "U_rms_V": 4.8e-3,
    "P_u_W": 4.6e-6,
    "eta_t": 0.014,
    "joule_share": 0.98,
    "mechanical_share": 0.27,
}
SCAN_POINTS = 61
SCAN_READINGS = ("rms", "amplitude", "reactive")


def paper_model(device=None, table=None, coupling: str = "constant", **overrides) -> Model:
    """The paper's linear model of a device (default: the built-in prototype, Table 2 values).

    Parameters
    ----------
    device : emfield.Device, optional
        Device (default :func:`emfield.paper_prototype`).
    table : emfield.KemTable, optional
        k_em table (default: from the cache, built once).
    coupling : {'constant', 'table'}
        The paper's constant k_em at rest, or k_em(rest + z) from the table.
    **overrides
        Model fields, e.g. ``cubic_stiffness_N_per_m3=126e6``.
    """
    if device is None:
        from emfield import paper_prototype

        device = paper_prototype()
    return Model.from_device(device, table=table, coupling=coupling, **overrides)


def _refined_peak_Hz(f: np.ndarray, a: np.ndarray) -> float:
    """Peak frequency by a parabola through the largest sample and its neighbours, Hz."""
    j = int(np.argmax(a))
    if j == 0 or j == len(a) - 1:
        return float(f[j])
    y0, y1, y2 = a[j - 1], a[j], a[j + 1]
    den = y0 - 2 * y1 + y2
    shift = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    return float(f[j] + shift * (f[j + 1] - f[j - 1]) / 2.0)


@dataclass(frozen=True, eq=False)
class Fig8Result:
    """Fig. 8 analog: linear amplitude–frequency curves for several currents.

    Attributes
    ----------
    sweep : SweepResult
        The sweeps (up direction).
    natural_frequency_Hz : float
        sqrt(k/m)/2π from Table 2, Hz.
    peak_frequency_Hz : ndarray
        Displacement peak per current (parabolic refinement), Hz.
    peak_spread_Hz : float
        max − min of the peak frequencies (0 for a linear model up to the grid refinement), Hz.
    paper_resonance_Hz : float
        267 Hz.
    status, message : str
    """

    sweep: SweepResult
    natural_frequency_Hz: float
    peak_frequency_Hz: np.ndarray
    peak_spread_Hz: float
    paper_resonance_Hz: float
    status: str
    message: str

    def plot(self, path=None):
        """The figure (matplotlib Figure); written to ``path`` only when one is given."""
        from resonator.plotting import plot_sweep

        return plot_sweep(self.sweep, path, title=f"Fig. 8 analog: linear model, resonance "
                                                   f"{self.natural_frequency_Hz:.1f} Hz for every current")

    def to_dict(self) -> dict:
        return {"natural_frequency_Hz": self.natural_frequency_Hz,
                "peak_frequency_Hz": self.peak_frequency_Hz.tolist(),
                "currents_rms_A": self.sweep.current_rms_A.tolist(),
                "peak_amplitude_m": self.sweep.amplitude_m.max(axis=(1, 2)).tolist(),
                "peak_spread_Hz": self.peak_spread_Hz, "paper_resonance_Hz": self.paper_resonance_Hz,
                "message": self.message}


def fig8(model: Model | None = None, currents_rms_A=FIG8_CURRENTS_RMS_A, f_start_Hz: float = F_START_HZ,
         f_stop_Hz: float = F_STOP_HZ, points: int = DEFAULT_POINTS, method: str = "time") -> Fig8Result:
    """Fig. 8 analog (linear model; any cubic term of ``model`` is removed).

    Parameters
    ----------
    model : Model, optional
        Default :func:`paper_model` (constant coupling).
    currents_rms_A : sequence of float
        Drive levels, A rms.
    f_start_Hz, f_stop_Hz : float
        Frequency band, Hz.
    points : int
        Number of frequencies.
    method : {'time', 'hb'}
        Steady-state engine.
    """
    model = (model or paper_model()).replace(cubic_stiffness_N_per_m3=0.0)
    f = np.linspace(f_start_Hz, f_stop_Hz, int(points))
    res = sweep(model, f, currents_rms_A, "up", method=method)
    peaks = np.array([_refined_peak_Hz(res.frequency_Hz, res.amplitude_m[a, 0]) for a in range(len(res.current_rms_A))])
    spread = float(peaks.max() - peaks.min())
    f1 = model.natural_frequency_Hz
    msg = (f"linear model: f1 = sqrt(k/m)/2pi = {f1:.2f} Hz (paper 267 Hz); displacement peaks at "
           f"{peaks.mean():.2f} Hz (damped peak f1 sqrt(1 - 1/(2Q^2)) = "
           f"{f1 * math.sqrt(max(0.0, 1 - 0.5 / model.quality_factor ** 2)):.2f} Hz) for all "
           f"{len(peaks)} currents (spread {spread:.3f} Hz): independent of amplitude")
    return Fig8Result(res, f1, peaks, spread, PAPER_RESONANCE_HZ, res.status, msg)


@dataclass(frozen=True, eq=False)
class Fig10Result:
    """Fig. 10 analog: linear vs Duffing sweeps at large amplitude.

    Attributes
    ----------
    linear, duffing : SweepResult
        Up and down sweeps of both models.
    jumps : list of Jump
        Jumps of the Duffing sweeps.
    up_jump_Hz, down_jump_Hz : float or None
        Frequency where the up sweep falls / the down sweep rises (mid-point of the jump), Hz; None
        when that sweep does not jump (a linear or weakly non-linear device).
    peak_shift_Hz : float
        Up-sweep peak frequency of the Duffing model minus that of the linear model, Hz.
    hysteresis : float
        max |A_up − A_down| / max A of the Duffing model.
    status, message : str
    """

    linear: SweepResult
    duffing: SweepResult
    jumps: list
    up_jump_Hz: float | None
    down_jump_Hz: float | None
    peak_shift_Hz: float
    hysteresis: float
    status: str
    message: str

    def plot(self, path=None):
        """The figure (matplotlib Figure); written to ``path`` only when one is given."""
        from resonator.plotting import plot_sweep

        return plot_sweep(self.duffing, path, title="Fig. 10 analog: linear (thin) vs k_nl = 126e6 N/m^3",
                          others=[("linear ", self.linear)])

    def to_dict(self) -> dict:
        return {"current_rms_A": self.duffing.current_rms_A.tolist(), "up_jump_Hz": self.up_jump_Hz,
                "down_jump_Hz": self.down_jump_Hz, "peak_shift_Hz": self.peak_shift_Hz,
                "hysteresis": self.hysteresis, "message": self.message,
                "linear_peak_m": float(self.linear.amplitude_m.max()),
                "duffing_peak_m": float(self.duffing.amplitude_m.max())}


def fig10(model: Model | None = None, current_rms_A: float = FIG10_CURRENT_RMS_A,
          cubic_stiffness_N_per_m3: float = PAPER_CUBIC_STIFFNESS_N_PER_M3, f_start_Hz: float = F_START_HZ,
          f_stop_Hz: float = F_STOP_HZ, points: int = DEFAULT_POINTS, method: str = "time") -> Fig10Result:
    """Fig. 10 analog: up and down sweeps of the linear and the Duffing model at one large current.

    Parameters
    ----------
    model : Model, optional
        Base model (default :func:`paper_model`); its cubic term is replaced.
    current_rms_A : float
        Drive level, A rms (default 80 mA).
    cubic_stiffness_N_per_m3 : float
        k_nl of the non-linear model, N/m³ (paper: 126e6).
    f_start_Hz, f_stop_Hz, points, method
        Frequency grid and engine as in :func:`fig8`.
    """
    base = model or paper_model()
    f = np.linspace(f_start_Hz, f_stop_Hz, int(points))
    lin = sweep(base.replace(cubic_stiffness_N_per_m3=0.0), f, [current_rms_A], "both", method=method)
    duf = sweep(base.replace(cubic_stiffness_N_per_m3=cubic_stiffness_N_per_m3), f, [current_rms_A], "both", method=method)
    jumps = duf.jumps()
    up = [0.5 * (j.frequency_from_Hz + j.frequency_to_Hz) for j in jumps if j.sweep == "up"]
    down = [0.5 * (j.frequency_from_Hz + j.frequency_to_Hz) for j in jumps if j.sweep == "down"]
    shift = float(duf.peak_frequency_Hz()[0, 0] - lin.peak_frequency_Hz()[0, 0])
    hyst = float(duf.hysteresis()[0])
    up_words = f"the up sweep jumps down at {up[0]:.1f} Hz" if up else "the up sweep does not jump"
    down_words = f"the down sweep jumps up at {down[0]:.1f} Hz" if down else "the down sweep does not jump"
    msg = (f"at {current_rms_A * 1e3:.3g} mA rms the Duffing resonance moves up by {shift:.1f} Hz; {up_words}, "
           f"{down_words}; linear peak {lin.amplitude_m.max() * 1e6:.1f} µm vs Duffing "
           f"{duf.amplitude_m.max() * 1e6:.1f} µm")
    status = "ok" if lin.status == duf.status == "ok" else "not_converged"
    return Fig10Result(lin, duf, jumps, up[0] if up else None, down[0] if down else None, shift, hyst, status, msg)


@dataclass(frozen=True)
class Section5Row:
    """One compared quantity: the paper's value, ours, the definition and why they differ."""

    quantity: str
    unit: str
    paper: float
    ours: float
    definition: str
    note: str


@dataclass(frozen=True, eq=False)
class Section5Result:
    """Section V / Fig. 11 analog.

    Attributes
    ----------
    rows : tuple of Section5Row
        The comparison table (ours at the linear resonance, constant coupling).
    ledger : PowerLedger
        Our ledger at the resonance.
    ledger_table : PowerLedger or None
        Same with k_em(rest + z) from the table (None when the model has no table).
    arithmetic : dict
        The paper's numbers against each other (implied R_b, η_t from P_u/P_a and from η_e·η_m, ...).
    reading_frequencies : dict
        Per reading of P_u (rms, amplitude, reactive): the frequencies where our mechanical share equals
        the paper's 27 %, and there P_u, η_t, the Joule share and the k_em that gives P_u = 4.6 µW.
    best_reading : dict
        The reading and frequency that reproduce the paper's numbers best.
    explanation : tuple of str
        One sentence per difference.
    status, message : str
    """

    rows: tuple
    ledger: PowerLedger
    ledger_table: Any
    arithmetic: dict
    reading_frequencies: dict
    best_reading: dict
    explanation: tuple
    status: str
    message: str
    model: Any = field(repr=False, default=None)

    def table(self) -> str:
        out = [f"{'quantity':<34}{'paper':>12}{'ours':>12}  unit"]
        for r in self.rows:
            out.append(f"{r.quantity:<34}{r.paper:12.4g}{r.ours:12.4g}  {r.unit}")
        out.append("")
        out.extend(self.explanation)
        return "\n".join(out)

    def to_dict(self) -> dict:
        return {"rows": [r.__dict__ for r in self.rows], "arithmetic": self.arithmetic,
                "reading_frequencies": self.reading_frequencies, "best_reading": self.best_reading,
                "explanation": list(self.explanation), "ledger": self.ledger.to_dict(),
                "ledger_table": self.ledger_table.to_dict() if self.ledger_table is not None else None,
                "message": self.message}


def _paper_arithmetic() -> dict:
    p = PAPER_SECTION5
    i = p["current_rms_A"]
    eta_e = 1.0 - p["joule_share"]
    eta_m = 1.0 - p["mechanical_share"]
    return {
        "R_b_from_P_a_ohm": p["P_a_W"] / i ** 2,
        "R_b_from_U_rms_ohm": p["U_rms_V"] / i,
        "P_a_from_U_I_W": p["U_rms_V"] * i,
        "eta_t_from_P_u_over_P_a": p["P_u_W"] / p["P_a_W"],
        "eta_e_from_joule_share": eta_e,
        "eta_m_from_mechanical_share": eta_m,
        "eta_t_from_eta_e_eta_m": eta_e * eta_m,
        "P_m_implied_W": eta_e * p["P_a_W"],
        "P_u_from_eta_e_eta_m_W": eta_e * eta_m * p["P_a_W"],
        "P_Req_implied_W": p["P_u_W"] * p["mechanical_share"] / eta_m,
        "text": (f"P_a = U_rms I_rms = {p['U_rms_V'] * 1e3:g} mV × {i * 1e3:g} mA = {p['U_rms_V'] * i * 1e6:.0f} µW "
                 f"= R_b I² with R_b = {p['P_a_W'] / i ** 2 * 1e3:.0f} mΩ (and U_rms/I_rms = "
                 f"{p['U_rms_V'] / i * 1e3:.0f} mΩ): the paper's voltage is the resistive drop alone, the back-EMF "
                 f"is not visible in it. P_u/P_a = {p['P_u_W'] / p['P_a_W']:.2%} while η_e η_m = "
                 f"(1 - 0.98)(1 - 0.27) = {eta_e * eta_m:.2%}: the printed 1.4 % is the product of the shares, "
                 f"the printed 4.6 µW would give 1.6 %."),
    }


def _reading_scan(model: Model, current_rms_A: float, f_lo: float, f_hi: float) -> dict:
    """Where our mechanical share ⟨P_Req⟩/(⟨P_Req⟩ + P_u) equals the paper's 27 %, per reading of P_u."""
    target = PAPER_SECTION5["mechanical_share"]
    freqs = np.linspace(f_lo, f_hi, SCAN_POINTS)
    ledgers = [power_ledger(model, current_rms_A, float(f), cycles=1) for f in freqs]
    out = {}
    for name in SCAN_READINGS:
        share = np.array([lg.readings[name]["mechanical_share"] for lg in ledgers]) - target
        roots = []
        for j in range(len(freqs) - 1):
            if share[j] == 0.0 or share[j] * share[j + 1] < 0.0:
                def g(f, name=name):
                    return power_ledger(model, current_rms_A, f, cycles=1).readings[name]["mechanical_share"] - target
                fr = float(brentq(g, freqs[j], freqs[j + 1], xtol=1e-6))
                lg = power_ledger(model, current_rms_A, fr, cycles=1)
                rd = lg.readings[name]
                pu = abs(rd["P_u_W"])
                kem = abs(model.kem_rest_N_per_A) * math.sqrt(PAPER_SECTION5["P_u_W"] / pu) if pu > 0 else 0.0
                roots.append({"frequency_Hz": fr, "P_u_W": pu, "eta_t": abs(rd["eta_t"]),
                              "joule_share": lg.joule_share, "P_a_W": lg.power_source_W,
                              "U_rms_V": lg.voltage_rms_V, "amplitude_m": lg.amplitude_m,
                              "kem_for_paper_P_u_N_per_A": kem})
        out[name] = {"text": ledgers[0].readings[name]["text"], "solutions": roots}
    return out


def _best(readings: dict) -> dict:
    """The (reading, frequency) whose P_u, η_t and Joule share are closest (log ratio) to the paper's."""
    p = PAPER_SECTION5
    best = {}
    score_best = math.inf
    for name, info in readings.items():
        for sol in info["solutions"]:
            score = (math.log(sol["P_u_W"] / p["P_u_W"]) ** 2 + math.log(sol["eta_t"] / p["eta_t"]) ** 2
                     + math.log((1 - sol["joule_share"]) / (1 - p["joule_share"])) ** 2)
            if score < score_best:
                score_best = score
                best = {"reading": name, "score": score, **sol}
    return best


def section5(model: Model | None = None, current_rms_A: float = PAPER_SECTION5["current_rms_A"],
             frequency_Hz: float | None = None, scan: bool = True) -> Section5Result:
    """Section V at 60 mA rms: our ledger next to the paper's numbers, with the reading of P_u.

    Parameters
    ----------
    model : Model, optional
        Default :func:`paper_model` (constant coupling, linear). A model built with a table also gets
        the ledger with coupling='table'.
    current_rms_A : float
        Drive level, A rms.
    frequency_Hz : float, optional
        Operating frequency (default: the displacement peak of the linear model, ~267 Hz).
    scan : bool
        Search the frequencies where each reading of P_u reproduces the paper's 27 % (≈1 s).
    """
    model = model or paper_model()
    if frequency_Hz is None:
        f1 = model.natural_frequency_Hz
        frequency_Hz = f1 * math.sqrt(max(0.0, 1 - 0.5 / model.quality_factor ** 2))
    led = power_ledger(model, current_rms_A, frequency_Hz, tight=True)
    led_tab = None
    if model.table is not None:
        led_tab = power_ledger(model.replace(coupling="table"), current_rms_A, frequency_Hz, tight=True)
    arith = _paper_arithmetic()
    readings = _reading_scan(model, current_rms_A, 0.75 * frequency_Hz, 1.3 * frequency_Hz) if scan else {}
    best = _best(readings) if scan else {}
    p = PAPER_SECTION5
    rd = led.readings
    rows = (
        Section5Row("current I_rms", "A", p["current_rms_A"], led.current_rms_measured_A,
                    "rms of the imposed sinusoidal current", "same drive"),
        Section5Row("frequency", "Hz", PAPER_RESONANCE_HZ, frequency_Hz,
                    "operating frequency (ours: displacement peak of the linear model)",
                    "the paper does not state the frequency of Section V"),
        Section5Row("R_b", "ohm", arith["R_b_from_P_a_ohm"], model.resistance_ohm,
                    "coil resistance (paper: implied by P_a/I^2)", "ours: Table 1 theoretical 75 mΩ"),
        Section5Row("P_a", "W", p["P_a_W"], led.power_source_W, "<U i> active electrical input power",
                    "ours includes the mechanical power drawn through the back-EMF"),
        Section5Row("U_rms", "V", p["U_rms_V"], led.voltage_rms_V, "rms of U = R_b i + L di/dt + k_em z'",
                    "paper's U_rms = R_b I exactly (no back-EMF)"),
        Section5Row("P_m = <F_e z'>", "W", arith["P_m_implied_W"], led.power_mgy_W,
                    "mechanical power out of the gyrator (paper: implied by 1 - 98 %)", "scales with k_em^2"),
        Section5Row("P_u (active <P_I + P_C>)", "W", p["P_u_W"], rd["active"]["P_u_W"],
                    rd["active"]["text"], "0 in steady state: not the paper's quantity"),
        Section5Row("P_u (rms of P_I + P_C)", "W", p["P_u_W"], rd["rms"]["P_u_W"], rd["rms"]["text"], ""),
        Section5Row("P_u (amplitude of P_I + P_C)", "W", p["P_u_W"], rd["amplitude"]["P_u_W"],
                    rd["amplitude"]["text"], ""),
        Section5Row("P_u (reactive of I + C)", "W", p["P_u_W"], rd["reactive"]["P_u_W"], rd["reactive"]["text"],
                    "vanishes at the resonance, where m w^2 = k"),
        Section5Row("eta_e", "1", arith["eta_e_from_joule_share"], led.eta_e, "P_m / P_a", ""),
        Section5Row("eta_t (active)", "1", p["eta_t"], led.eta_t, "eta_e eta_m with eta_m = <P_I + P_C>/P_m",
                    "0: without wings all mechanical power is dissipated in R_eq"),
        Section5Row("eta_t (rms reading)", "1", p["eta_t"], rd["rms"]["eta_t"], "P_u(rms) / P_a", ""),
        Section5Row("Joule share of losses", "1", p["joule_share"], led.joule_share,
                    "<R_b i^2> / all dissipated power", ""),
        Section5Row("mechanical share (active)", "1", p["mechanical_share"], led.mechanical_share,
                    "<R_eq z'^2> / all dissipated power", "complement of the Joule share"),
        Section5Row("mechanical share (rms reading)", "1", p["mechanical_share"], rd["rms"]["mechanical_share"],
                    "<R_eq z'^2> / (<R_eq z'^2> + P_u(rms)), the split of Fig. 11(b)", ""),
    )
    kem = abs(model.kem_rest_N_per_A)
    expl = [
        arith["text"],
        (f"Our k_em at the rest offset {model.rest_offset_m * 1e3:.3g} mm is {kem * 1e3:.3g} mN/A (per-turn Magpylib "
         f"table); at {frequency_Hz:.1f} Hz and {current_rms_A * 1e3:.3g} mA it moves the magnet {led.amplitude_m * 1e6:.0f} um "
         f"and draws P_m = {led.power_mgy_W * 1e6:.1f} µW, {led.power_mgy_W / arith['P_m_implied_W']:.1f}x the "
         f"{arith['P_m_implied_W'] * 1e6:.1f} µW implied by the paper's 98 % Joule share: the paper's simulation had a "
         f"smaller k_em (P_m scales with k_em^2) or ran off resonance."),
        (f"Our R_b = {model.resistance_ohm * 1e3:.0f} mΩ (Table 1) gives R_b I² = {led.power_joule_W * 1e6:.0f} µW; the "
         f"paper's 288 µW needs 80 mΩ (inside the measured 65-93 mΩ)."),
        (f"Our U_rms = {led.voltage_rms_V * 1e3:.2f} mV contains the back-EMF k_em z' (and omega L i, "
         f"omega L/R_b = {2 * math.pi * frequency_Hz * model.inductance_H / max(model.resistance_ohm, 1e-300):.2g}); "
         f"the paper's 4.8 mV is R_b I alone."),
        ("The active power of I and C averages to zero in steady state, so 'P_u = P_I + P_C' must be a non-active "
         "reading: the rms, the amplitude of the instantaneous P_I + P_C, or the reactive power of I and C."),
        (f"In active power the Joule and mechanical shares of all losses add to 100 % (ours {led.joule_share:.1%} + "
         f"{led.mechanical_share:.1%}); the paper's 98 % and 27 % do not, so they are shares of different totals: "
         f"Joule of P_a in Fig. 11(a) (eta_e = 2 %), R_eq of P_m in Fig. 11(b) (eta_m = 73 %)."),
    ]
    if best:
        expl.append(
            f"Best reading: P_u = {best['reading']} at {best['frequency_Hz']:.1f} Hz (where our mechanical share equals "
            f"27 %): there P_u = {best['P_u_W'] * 1e6:.2f} µW, η_t = {best['eta_t']:.2%}, Joule share "
            f"{best['joule_share']:.1%}; with k_em = {best['kem_for_paper_P_u_N_per_A'] * 1e3:.2f} mN/A instead of "
            f"{kem * 1e3:.2f} mN/A it would be exactly the paper's 4.6 µW. At the resonance itself the reactive reading "
            f"is 0 and the shares cannot be 27 %: the paper's Section V numbers imply operation off resonance.")
    if led_tab is not None:
        expl.append(f"With k_em(rest + z) from the table instead of constant: P_m = {led_tab.power_mgy_W * 1e6:.1f} µW, "
                    f"amplitude {led_tab.amplitude_m * 1e6:.0f} um (the coupling varies over the stroke).")
    msg = f"section V at {current_rms_A * 1e3:.3g} mA rms, {frequency_Hz:.2f} Hz; closure {format_number(led.closure_residual, 2)}"
    return Section5Result(rows, led, led_tab, arith, readings, best, tuple(expl), "ok", msg, model)
