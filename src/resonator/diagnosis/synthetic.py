"""Validated API + its CSV edge: seeded generator of measured data sets with hidden effects (the
diagnosis tests; also used by scripts/make_example_data.py and the benchmarks), including a strong
regime: high-Q beams with a strong cubic spring under base acceleration, no device file
(:func:`make_strong_case`), and the
clamped-beam regime of issue 19 with zero dropouts and its truth (:func:`make_beam_case`).

The "truth" is the full resonator model (:class:`resonator.model.Model`) with one effect of the
vocabulary (or none, or two) at a random magnitude in the detectable range; the data are what a
bench would record of it, with 1-3 % noise:

* frequency sweeps — steady state of the slow sweep by harmonic balance with many harmonics
  (H = 9, 128 samples: converged to ~1e-7, far finer than the fits' H = 3, so the test is not
  an inverse crime of the fit discretization), up and down, random grids and levels;
* ring-down — free decay integrated in the time domain (:func:`resonator.simulate.simulate`);
* static curve — the restoring force k z + k2 z² + k_nl z³ at 10 µm-like steps both directions;
* time series — a driven sine record from :func:`resonator.simulate.simulate`.

Every CSV follows the measured-data schema exactly and starts with a ``#`` header saying it is
synthetic. A device TOML (paper prototype geometry, nominal mechanics) is written next to them.

Magnitudes are set by a dimensionless strength at the largest amplitude (``_strength``), so
"detectable" and "below the noise" mean the same thing for every effect.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from emfield import get_table, paper_prototype
from resonator.csvwriter import write_csv
from resonator.hb import sweep_packed
from resonator.model import Model

LABEL_EFFECT = {
    "cubic_stiffness:hardening": "cubic_stiffness",
    "cubic_stiffness:softening": "cubic_stiffness",
    "quadratic_stiffness": "quadratic_stiffness",
    "quadratic_damping": "quadratic_damping",
    "coulomb_friction": "coulomb_friction",
    "coupling_variation": "coupling_variation",
}
GEN_HARMONICS = 9
GEN_SAMPLES = 128


def _device_text(rest_offset_m: float) -> str:
    """The synthetic cases' device: the built-in paper prototype (one home for its numbers) with the
    magnet at ``rest_offset_m`` and the linear mechanics of Table 2."""
    from importlib import resources

    text = resources.files("emfield").joinpath("data", "paper_prototype.toml").read_text(encoding="utf-8")
    text = "\n".join(line for line in text.splitlines() if not line.lstrip().startswith("#"))
    text = re.sub(r"^cubic_stiffness_N_per_m3 = .*$", "cubic_stiffness_N_per_m3 = 0.0", text, flags=re.M)
    text = re.sub(r"^rest_offset_m = .*$", f"rest_offset_m = {rest_offset_m!r}", text, flags=re.M)
    return "# synthetic test device: the paper prototype geometry with nominal mechanics\n" + text + "\n"


@dataclass
class Case:
    """One generated data set: files, device, the truth and what the diagnosis must say."""

    seed: int
    labels: tuple[str, ...]
    expected: tuple[str, ...]
    files: list[Path]
    device: Path | None
    noise_rel: float
    kinds: tuple[str, ...]
    truth: dict = field(default_factory=dict)
    truth_model: Model | None = None

    def describe(self) -> str:
        return (f"seed={self.seed} effects={list(self.labels)} expected={list(self.expected)} "
                f"noise={self.noise_rel:.3f} kinds={list(self.kinds)} truth={self.truth}")


def _table():
    return get_table(paper_prototype())


def truth_model(rng, labels, weak=False, rest_offset_m=None, amp_target_m=None, strengths=None,
                level_ratio=8.0):
    """The true model and its largest amplitude (m); friction is sized at the lowest level
    (amplitude/level_ratio) so that the lowest drive still moves the magnet. Mass, stiffness and
    (by default) the rest offset scatter around the paper prototype's."""
    proto = paper_prototype().mechanics
    if rest_offset_m is None:
        rest_offset_m = proto.rest_offset_m
    m = proto.mass_kg * rng.uniform(0.9, 1.1)
    k = proto.stiffness_N_per_m * rng.uniform(0.8, 1.2)
    q = rng.uniform(10.0, 25.0)
    R = math.sqrt(k * m) / q
    w0 = math.sqrt(k / m)
    amp = amp_target_m if amp_target_m is not None else rng.uniform(150e-6, 280e-6)
    if weak and "coupling_variation" in labels:
        # the coupling is geometric (on or off): its effect ∝ A², so weak = 10x smaller amplitudes
        amp *= 0.1
    table = _table()
    kem_rest = float(table.kem_at(np.array([rest_offset_m]))[0])
    over = {}
    coupling = "constant"
    s = strengths or {}
    for lab in labels:
        eff = LABEL_EFFECT[lab]
        scale = 0.01 if weak else 1.0
        if lab.startswith("cubic"):
            sign = 1.0 if lab.endswith("hardening") else -1.0
            eps = s.get(lab, rng.uniform(0.12, 0.35) if sign > 0 else rng.uniform(0.08, 0.2)) * scale
            over["cubic_stiffness_N_per_m3"] = sign * eps * k * 4.0 / (3.0 * amp ** 2)
        elif eff == "quadratic_stiffness":
            # k2 shows to first order in the DC offset: "below the noise" needs a smaller factor
            gam = s.get(lab, rng.uniform(0.25, 0.45)) * (0.005 if weak else 1.0)
            over["quadratic_stiffness_N_per_m2"] = rng.choice([-1.0, 1.0]) * gam * k / amp
        elif eff == "quadratic_damping":
            eta = s.get(lab, rng.uniform(0.4, 1.0)) * scale
            over["quadratic_damping_N_s2_per_m2"] = eta * R * 3 * math.pi / (8 * w0 * amp)
        elif eff == "coulomb_friction":
            # equivalent viscous damping 4Fc/(π ω A) at the lowest level, relative to R
            eta = s.get(lab, rng.uniform(0.2, 0.45)) * scale
            over["coulomb_force_N"] = eta * math.pi * R * w0 * (amp / level_ratio) / 4.0
        elif eff == "coupling_variation":
            coupling = "table"
    model = Model(mass_kg=m, stiffness_N_per_m=k, damping_N_s_per_m=R, coupling=coupling,
                  kem_rest_N_per_A=kem_rest, rest_offset_m=rest_offset_m,
                  table=table if coupling == "table" else None, **over)
    return model, amp


def _levels(model: Model, amp_max, n_levels, ratio):
    """Currents (A rms) whose linear resonant amplitude spans amp_max/ratio .. amp_max."""
    w0 = math.sqrt(model.stiffness_N_per_m / model.mass_kg)
    i_max = amp_max * model.damping_N_s_per_m * w0 / abs(model.kem_rest_N_per_A) / math.sqrt(2)
    rel = np.geomspace(1.0 / ratio, 1.0, n_levels)
    return [float(f"{i_max * r:.4g}") for r in rel]


def _grid(rng, f0, n, hard):
    lo = f0 * rng.uniform(0.65, 0.8)
    hi = f0 * (rng.uniform(1.25, 1.4) + (0.25 if hard else 0.0))
    if rng.uniform() < 0.5:
        f = np.linspace(lo, hi, n)
    else:
        f = np.sort(rng.uniform(lo, hi, n))
        f = np.unique(np.round(f, 2))
    return f


def _write_csv(path: Path, columns: dict, comment: str) -> Path:
    """A data file: the synthetic-data comment, then the columns (numbers to 9 significant digits)."""
    formats = {name: "%s" if np.asarray(col).dtype.kind in "OUS" else "%.9g" for name, col in columns.items()}
    return write_csv(path, columns, formats, comments=(f"SYNTHETIC data (generated, not measured): {comment}",))


def _columns(header: list[str], rows) -> dict:
    """Rows of values (in ``header`` order) as columns."""
    return {name: np.array(col) for name, col in zip(header, zip(*rows) if rows else [()] * len(header))}


def make_case(seed: int, labels=(), outdir: Path | str = ".", kinds=("sweeps",), weak=False,
              n_levels=None, points=None, noise_rel=None, phase=None, offset=None, layout=None,
              with_device=True, amp_target_m=None, strengths=None, comment="hidden-effect test case") -> Case:
    """Write one data set into ``outdir`` and describe it.

    Parameters
    ----------
    seed : int
        Seed of every random choice.
    labels : tuple of str
        Hidden effects (vocabulary labels); () = none.
    kinds : tuple of str
        Subset of 'sweeps', 'ringdown', 'static', 'timeseries' ('sweeps' always written).
    weak : bool
        Effects far below the noise (the diagnosis must report nothing).
    """
    rng = np.random.default_rng(seed)
    out = Path(outdir)
    out.mkdir(parents=True, exist_ok=True)
    labels = tuple(labels)
    rest = paper_prototype().mechanics.rest_offset_m
    if "coupling_variation" in labels:
        rest = float(rng.uniform(0.3e-3, 0.5e-3))
    ratio = float(rng.uniform(5.0, 10.0))
    model, amp = truth_model(rng, labels, weak=weak, rest_offset_m=rest, amp_target_m=amp_target_m,
                             strengths=strengths, level_ratio=ratio)
    noise = float(noise_rel if noise_rel is not None else rng.uniform(0.01, 0.03))
    n_levels = int(n_levels if n_levels is not None else rng.integers(3, 6))
    npts = int(points if points is not None else rng.integers(24, 36))
    currents = _levels(model, amp, n_levels, ratio)
    f0 = model.natural_frequency_Hz
    hard = any(lab.endswith("hardening") for lab in labels)
    phase = bool(rng.uniform() < 0.5) if phase is None else phase
    offset = bool(rng.uniform() < 0.5) if offset is None else offset
    layout = layout or rng.choice(["one_file", "per_level", "per_direction"])
    p = model.pack()
    rows = []
    for i_rms in currents:
        fgrid = _grid(rng, f0, npts, hard)
        for d in ("up", "down"):
            fs = fgrid if d == "up" else fgrid[::-1]
            r = sweep_packed(p, i_rms * math.sqrt(2), fs, d, harmonics=GEN_HARMONICS, samples=GEN_SAMPLES)
            if r.status != "ok":
                raise RuntimeError(f"generator: {r.message}")
            a = r.amplitude_m * (1 + noise * rng.standard_normal(fs.size))
            ph = r.phase_rad + noise * rng.standard_normal(fs.size)
            off = r.offset_m + 0.2 * noise * r.amplitude_m * rng.standard_normal(fs.size)
            for j in range(fs.size):
                rows.append((i_rms, d, fs[j], a[j], ph[j], off[j]))
    header = ["frequency_Hz", "current_rms_A", "amplitude_m", "sweep"]
    if phase:
        header.append("phase_rad")
    if offset:
        header.append("offset_m")
    order = list(rng.permutation(len(header))) if rng.uniform() < 0.3 else list(range(len(header)))
    header = [header[i] for i in order]

    def row_of(r):
        vals = {"frequency_Hz": r[2], "current_rms_A": r[0], "amplitude_m": r[3], "sweep": r[1],
                "phase_rad": r[4], "offset_m": r[5]}
        return [vals[h] for h in header]

    files = []
    if layout == "one_file":
        files.append(_write_csv(out / "sweeps.csv", _columns(header, [row_of(r) for r in rows]), comment))
    elif layout == "per_level":
        for i, c in enumerate(currents):
            files.append(_write_csv(out / f"sweep_{i}.csv", _columns(header, [row_of(r) for r in rows if r[0] == c]),
                                    comment))
    else:
        for d in ("up", "down"):
            files.append(_write_csv(out / f"sweeps_{d}.csv", _columns(header, [row_of(r) for r in rows if r[1] == d]),
                                    comment))
    kinds = tuple(kinds)
    if "ringdown" in kinds:
        files.append(_ringdown(rng, model, amp, noise, out / "ringdown.csv", comment))
    if "static" in kinds:
        files.append(_static(rng, model, amp, noise, out / "static.csv", comment))
    if "timeseries" in kinds:
        files.append(_timeseries(rng, model, currents[-1], noise, out / "timeseries.csv", comment))
    device = None
    if with_device:
        device = out / "device.toml"
        device.write_text(_device_text(rest))
    expected = () if weak else labels
    truth = {k: v for k, v in (("k_nl", model.cubic_stiffness_N_per_m3), ("k2", model.quadratic_stiffness_N_per_m2),
                               ("c2", model.quadratic_damping_N_s2_per_m2), ("Fc", model.coulomb_force_N))
             if v}
    if model.coupling == "table":
        truth["rest_offset_m"] = rest
    return Case(seed, labels, tuple(sorted(expected)), files, device, noise, kinds, truth, model)


def _ringdown(rng, model: Model, amp, noise, path, comment) -> Path:
    from resonator.drive import CurrentSine
    from resonator.simulate import simulate

    f0 = model.natural_frequency_Hz
    q = model.quality_factor
    dur = min(3.0 * q / (math.pi * f0), 80.0 / f0)
    fs = f0 * rng.uniform(20, 30)
    z0 = amp * rng.uniform(0.7, 1.0)
    res = simulate(model, CurrentSine(0.0, f0), dur, method="dopri5", rtol=1e-9, sample_interval_s=1.0 / fs,
                   initial_displacement_m=z0)
    t = res.time_s
    z = res.displacement_m + noise * 0.1 * z0 * rng.standard_normal(t.size)
    return _write_csv(path, {"time_s": t, "displacement_m": z}, comment)


def _static(rng, model: Model, amp, noise, path, comment) -> Path:
    zmax = amp * rng.uniform(0.8, 1.2)
    z = np.concatenate([np.linspace(0, zmax, 10), np.linspace(zmax, -zmax, 20)[1:], np.linspace(-zmax, 0, 10)[1:]])
    k, k2, k3 = model.stiffness_N_per_m, model.quadratic_stiffness_N_per_m2, model.cubic_stiffness_N_per_m3
    f = k * z + k2 * z ** 2 + k3 * z ** 3
    fn = f + noise * 0.3 * k * zmax * rng.standard_normal(z.size)
    return _write_csv(path, {"displacement_m": z, "force_N": fn}, comment)


def _timeseries(rng, model: Model, i_rms, noise, path, comment) -> Path:
    from resonator.drive import CurrentSine
    from resonator.simulate import simulate

    f0 = model.natural_frequency_Hz
    f = f0 * rng.uniform(0.9, 1.1)
    fs = 20 * f
    res = simulate(model, CurrentSine(i_rms, f), 60.0 / f, sample_interval_s=1.0 / fs)
    t = res.time_s
    z = res.displacement_m + noise * 0.05 * np.max(np.abs(res.displacement_m)) * rng.standard_normal(t.size)
    return _write_csv(path, {"time_s": t, "current_A": res.current_A, "displacement_m": z}, comment)


# ---------------------------------------------------------------------------------------------
# strong regime: high-Q, strongly non-linear beams under base acceleration, no device file


@dataclass
class StrongCase:
    """One strong-regime data set (see :func:`make_strong_case`)."""

    seed: int
    label: str
    path: Path
    quality_factor: float
    natural_frequency_Hz: float
    backbone_shift: float
    up_branch_ratio: float
    points_per_sweep: int
    truth_model: Model

    def describe(self) -> str:
        return (f"seed={self.seed} {self.label} f0={self.natural_frequency_Hz:.4g} Hz Q={self.quality_factor:.0f} "
                f"shift={self.backbone_shift:.0%} up/low-branch={self.up_branch_ratio:.1f} "
                f"points={self.points_per_sweep}")


def make_strong_case(seed: int, label: str, outdir: Path | str = ".", *, quality_factor: float | None = None,
                     shift: float | None = None, n_levels: int = 6, points: int | None = None,
                     noise_rel: float = 0.01, dropout_fraction: float = 0.01) -> StrongCase:
    """Write a sweep file of a high-Q beam with a strong cubic spring, driven by base acceleration.

    Parameters
    ----------
    seed : int
        Seed of every random choice.
    label : str
        'cubic_stiffness:hardening' or 'cubic_stiffness:softening'.
    outdir : path
        Folder of the ``sweeps.csv`` written.
    quality_factor : float or None
        Q (default log-uniform in 100–1000).
    shift : float or None
        Backbone shift at the largest up-branch amplitude, relative to f0 (default 20–70 %
        hardening, 15–25 % softening: a softer cubic spring escapes its potential well).
    n_levels : int
        Base-acceleration levels (geometric, amplitude ratio 4 from the lowest to the largest).
    points : int or None
        Points per sweep (default 150–300), one grid per file, up and down.
    noise_rel : float
        Relative amplitude noise (Gaussian, per point).
    dropout_fraction : float
        Fraction of rows whose amplitude reads 0 (a lost lock; the reader flags them).
    """
    rng = np.random.default_rng(seed)
    hard = label.endswith("hardening")
    q = float(quality_factor if quality_factor is not None else math.exp(rng.uniform(math.log(100), math.log(1000))))
    s = float(shift if shift is not None else (rng.uniform(0.2, 0.7) if hard else rng.uniform(0.15, 0.25)))
    f0 = float(rng.uniform(100.0, 220.0))
    a_top = float(rng.uniform(0.4e-3, 1.5e-3))              # largest amplitude on the resonant branch, m
    m = float(rng.uniform(0.5e-3, 5e-3))                    # a beam's modal mass, kg (not identifiable)
    # the beam and the base acceleration of the damping-limited peak at a_top (A = a·m/(R·ω_pk))
    model, a_base_top = _beam_model(q, s, hard, f0, m, a_top)
    ratio_bb = (1.0 + s) if hard else (1.0 - s)
    levels = [float(f"{a_base_top * r:.4g}") for r in np.geomspace(0.25, 1.0, n_levels)]
    npts = int(points if points is not None else rng.integers(150, 301))
    lo = f0 * (0.85 if hard else ratio_bb * 0.85)
    hi = f0 * ((ratio_bb * 1.12) if hard else 1.15)
    fgrid = np.linspace(lo, hi, npts)
    p = model.pack()
    rows = []
    top_ratio = 0.0
    for ab in levels:
        amps = {}
        for d in ("up", "down"):
            fs = fgrid if d == "up" else fgrid[::-1]
            r = sweep_packed(p, ab, fs, d, harmonics=GEN_HARMONICS, samples=GEN_SAMPLES)
            if r.status != "ok":
                raise RuntimeError(f"generator: {r.message}")
            amps[d] = r.amplitude_m
            a = r.amplitude_m * (1 + noise_rel * rng.standard_normal(fs.size))
            drop = rng.uniform(size=fs.size) < dropout_fraction
            a[drop] = 0.0
            rows += [(fs[j], ab, a[j], d) for j in range(fs.size)]
        ride = amps["up"] if hard else amps["down"]
        other = amps["down"][::-1] if hard else amps["up"][::-1]
        top_ratio = float(np.max(ride) / np.max(other))
    Path(outdir).mkdir(parents=True, exist_ok=True)
    columns = _columns(["frequency_Hz", "base_acceleration_peak_m_s2", "amplitude_m", "sweep"], rows)
    path = _write_csv(Path(outdir) / "sweeps.csv", columns,
                      f"strong-regime test case seed {seed}: {label}, Q {q:.0f}, backbone shift {s:.0%}")
    return StrongCase(seed, label, path, q, f0, s, top_ratio, npts, model)


# ---------------------------------------------------------------------------------------------
# the clamped-beam regime of issue 19: Q 190-570, the riding sweep far above the lower branch,
# 5 levels, 180-200 points over 0.8-1.75 f0, 1-2 % noise, 1-2 % zero dropouts, no device file

BEAM_Q_RANGE = (190.0, 570.0)
BEAM_RATIO_RANGE = (6.0, 10.0)       # riding-branch maximum / lower-branch maximum, top level
BEAM_POINTS_RANGE = (180, 200)       # points per sweep (one grid per case)
BEAM_NOISE_RANGE = (0.01, 0.02)      # relative (multiplicative) amplitude noise, per point
BEAM_DROPOUT_RANGE = (0.01, 0.02)    # fraction of the rows of each sweep that read 0
BEAM_LEVELS = 5
BEAM_BAND = {"hardening": (0.8, 1.75), "softening": (0.6, 1.2)}      # grid, in units of f0
# backbone shift at the top amplitude; a softer spring escapes its well beyond ~20 %
BEAM_SHIFT_RANGE = {"hardening": (0.1, 0.6), "softening": (0.05, 0.18)}
BEAM_MAX_DRAWS = 40
# time-domain sweeps: settled to 1e-4 (the noise is 1-2 %), 32 RK4 steps a period (amplitudes within
# 0.2 % of the harmonic balance on the same branch, steep flanks included), ~4x faster than the defaults
BEAM_TIME_OPTIONS = {"tol": 1e-4, "steps_per_period": 32}


@dataclass
class BeamSweep:
    """One generated sweep in measurement order (the reader's arrays have the same order).

    ``jump`` is the index of the first point after the jump of the sweep (None without one);
    ``clean_amplitude_m`` is the response before noise and dropouts, ``dropouts`` the indices set to 0.
    """

    drive_m_s2: float
    direction: str
    frequency_Hz: np.ndarray = field(repr=False)
    clean_amplitude_m: np.ndarray = field(repr=False)
    amplitude_m: np.ndarray = field(repr=False)
    dropouts: np.ndarray = field(repr=False)
    jump: int | None


@dataclass
class BeamCase:
    """A clamped-beam-regime data set (see :func:`make_beam_case`) and its truth.

    ``truth`` holds ``cubic_over_linear_stiffness_per_m2`` (k_nl/k, 1/m²: what sweeps without a
    device identify), ``noise_rel`` (the generator's relative noise), ``natural_frequency_Hz``,
    ``quality_factor``, ``backbone_shift`` and ``up_branch_ratio`` (riding-branch maximum ÷ lower-branch
    maximum at the top level: the up sweep for hardening, the down sweep for softening).
    """

    seed: int
    label: str
    path: Path
    truth: dict
    sweeps: list[BeamSweep] = field(repr=False)
    truth_model: Model = field(repr=False)

    def describe(self) -> str:
        t = self.truth
        return (f"seed={self.seed} {self.label} f0={t['natural_frequency_Hz']:.4g} Hz Q={t['quality_factor']:.0f} "
                f"shift={t['backbone_shift']:.0%} riding/lower branch={t['up_branch_ratio']:.1f} "
                f"noise={t['noise_rel']:.2%} points={self.sweeps[0].frequency_Hz.size}")


def _beam_model(q: float, shift: float, hard: bool, f0: float, m: float, a_top: float):
    """The beam (base acceleration as the drive: force = m·a, so the 'current' is a_base with
    k_em = m) and the base-acceleration peak that puts the damping-limited peak at ``a_top``."""
    w0 = 2 * math.pi * f0
    k = m * w0 ** 2
    ratio_bb = (1.0 + shift) if hard else (1.0 - shift)
    k3 = (ratio_bb ** 2 - 1.0) * k / (0.75 * a_top ** 2)
    R = math.sqrt(k * m) / q
    model = Model(mass_kg=m, stiffness_N_per_m=k, damping_N_s_per_m=R, cubic_stiffness_N_per_m3=k3,
                  kem_rest_N_per_A=m)
    return model, a_top * R * w0 * ratio_bb / m


def _beam_sweeps(model: Model, f: np.ndarray, drives_m_s2, method: str) -> tuple[np.ndarray, list]:
    """Steady states by :func:`resonator.steady.sweep`: amplitudes [level, direction (up, down),
    sweep order] and the jumps. 'hb': harmonic balance with many harmonics, each branch followed to
    its fold; 'time': the stepped sweep integrated in time with the state carried, which falls off a
    branch where its shrinking basin loses it, before the fold, as a bench's sweep does."""
    from resonator.steady import sweep

    opts = {"harmonics": GEN_HARMONICS} if method == "hb" else BEAM_TIME_OPTIONS
    r = sweep(model, f, np.asarray(drives_m_s2) / math.sqrt(2.0), "both", method=method, **opts)
    if r.status != "ok":
        raise RuntimeError(f"generator: {r.message}")
    amp = np.stack([r.amplitude_m[:, r.directions.index("up")], r.amplitude_m[:, r.directions.index("down")][:, ::-1]],
                   axis=1)
    return amp, r.jumps()


def _jump_index(f_sweep: np.ndarray, jumps, drive_rms: float, direction: str) -> int | None:
    """Index (sweep order) of the first point after the largest jump of one sweep."""
    js = [j for j in jumps if j.sweep == direction and math.isclose(j.current_rms_A, drive_rms, rel_tol=1e-12)]
    if not js:
        return None
    j = max(js, key=lambda x: abs(math.log(x.amplitude_to_m / x.amplitude_from_m)))
    return int(np.flatnonzero(f_sweep == j.frequency_to_Hz)[0])


def _branch_ratio(amp_ride: np.ndarray, amp_other: np.ndarray, j_other: int | None) -> float:
    """Riding sweep's maximum over the other sweep's lower branch maximum (the points before its jump)."""
    lower = amp_other if j_other is None else amp_other[:j_other]
    return float(np.max(amp_ride) / np.max(lower))


def make_beam_case(seed: int, outdir: Path | str = ".", *, softening: bool = False, method: str = "hb") -> BeamCase:
    """Write ``sweeps.csv`` of a high-Q clamped beam with a strong cubic spring in the regime of
    issue 19, and return it with its truth.

    Q log-uniform in 190–570; the top level's backbone shift is drawn until the riding sweep's
    maximum (the up sweep for hardening, the down sweep for softening) is 6–10× the other sweep's
    lower-branch maximum (its points before the jump); 5 base-acceleration levels (drive ratio 4
    from the lowest to the top), up and down; one grid of 180–200 points over 0.8–1.75 f0
    (softening: 0.6–1.2 f0); 1–2 % multiplicative Gaussian noise and 1–2 % of each sweep's rows
    reading 0 (lost lock). No device file: the written drive is base acceleration, m/s² peak.

    Parameters
    ----------
    seed : int
        Seed of every random choice.
    outdir : path
        Folder of the ``sweeps.csv`` written (created if needed).
    softening : bool
        A softening spring instead of a hardening one.
    method : {'hb', 'time'}
        Engine of :func:`resonator.steady.sweep`: 'hb' follows each branch to its fold (fast);
        'time' integrates the stepped sweep (tens of seconds): its up sweeps leave the upper branch
        where a bench's would, before the fold, at a place the model's fold does not give. The ratio
        above is that of the sweeps written, whichever engine.
    """
    if method not in ("hb", "time"):
        raise ValueError(f"make_beam_case: method expected 'hb' or 'time', got {method!r}")
    rng = np.random.default_rng(seed)
    kind = "softening" if softening else "hardening"
    hard = not softening
    npts = int(rng.integers(BEAM_POINTS_RANGE[0], BEAM_POINTS_RANGE[1] + 1))
    f0 = float(rng.uniform(100.0, 400.0))
    m = float(rng.uniform(0.5e-3, 5e-3))          # modal mass, kg (not identifiable without a device)
    a_top = float(rng.uniform(0.3e-3, 1.2e-3))    # damping-limited peak of the top level, m
    lo, hi = BEAM_BAND[kind]
    f = np.linspace(lo * f0, hi * f0, npts)
    ride, other = (0, 1) if hard else (1, 0)
    for _ in range(BEAM_MAX_DRAWS):
        q = float(math.exp(rng.uniform(*np.log(BEAM_Q_RANGE))))
        shift = float(rng.uniform(*BEAM_SHIFT_RANGE[kind]))
        model, top = _beam_model(q, shift, hard, f0, m, a_top)
        amp, jumps = _beam_sweeps(model, f, [top], method)
        f_other = f if other == 0 else f[::-1]
        ratio = _branch_ratio(amp[0, ride], amp[0, other],
                              _jump_index(f_other, jumps, top / math.sqrt(2.0), ("up", "down")[other]))
        if BEAM_RATIO_RANGE[0] <= ratio <= BEAM_RATIO_RANGE[1]:
            break
    else:
        raise RuntimeError(f"make_beam_case(seed={seed}): no draw of Q and shift in {BEAM_MAX_DRAWS} reached a "
                           f"riding/lower-branch ratio in {BEAM_RATIO_RANGE}")
    drives = [float(f"{top * r:.6g}") for r in np.geomspace(0.25, 1.0, BEAM_LEVELS)]
    amp, jumps = _beam_sweeps(model, f, drives, method)
    noise = float(rng.uniform(*BEAM_NOISE_RANGE))
    dropout = float(rng.uniform(*BEAM_DROPOUT_RANGE))
    sweeps, rows = [], []
    for li, ab in enumerate(drives):
        for di, d in enumerate(("up", "down")):
            fs = f if d == "up" else f[::-1]
            clean = amp[li, di]
            a = clean * (1.0 + noise * rng.standard_normal(npts))
            drop = np.sort(rng.choice(npts, size=max(1, int(round(dropout * npts))), replace=False))
            a[drop] = 0.0
            sweeps.append(BeamSweep(ab, d, fs, clean, a, drop, _jump_index(fs, jumps, ab / math.sqrt(2.0), d)))
            rows += [(fs[j], ab, a[j], d) for j in range(npts)]
    top_sw = sweeps[-2:]
    ratio = _branch_ratio(top_sw[ride].clean_amplitude_m, top_sw[other].clean_amplitude_m, top_sw[other].jump)
    Path(outdir).mkdir(parents=True, exist_ok=True)
    columns = _columns(["frequency_Hz", "base_acceleration_peak_m_s2", "amplitude_m", "sweep"], rows)
    path = _write_csv(Path(outdir) / "sweeps.csv", columns,
                      f"clamped-beam regime seed {seed}: {kind} cubic spring, Q {q:.0f}, backbone shift {shift:.0%}, "
                      f"steady.sweep method {method}")
    truth = {"cubic_over_linear_stiffness_per_m2": model.cubic_stiffness_N_per_m3 / model.stiffness_N_per_m,
             "method": method,
             "noise_rel": noise, "dropout_fraction": dropout, "natural_frequency_Hz": model.natural_frequency_Hz,
             "quality_factor": q, "backbone_shift": shift, "up_branch_ratio": ratio}
    return BeamCase(seed, f"cubic_stiffness:{kind}", path, truth, sweeps, model)


# ---------------------------------------------------------------------------------------------
# a positioning stage under closed-loop control: motor force in, position out


@dataclass
class StageRecord:
    """One closed-loop stage record (see :func:`make_stage_record`); SI units."""

    seed: int
    time_s: np.ndarray = field(repr=False)
    force_N: np.ndarray = field(repr=False)
    displacement_m: np.ndarray = field(repr=False)
    truth: dict = field(default_factory=dict)
    path: Path | None = None


def _free_mass_step(x, v, force, h, m, c, fc):
    """Exact motion of m x'' + c x' + fc·sign(x') = force over h (constant force, c > 0), with
    sticking: at v = 0 the body stays when |force| <= fc (Coulomb's static law)."""
    tau = m / c
    rem = h
    while rem > 0.0:
        if v == 0.0:
            if abs(force) <= fc:
                return x, 0.0
            s = math.copysign(1.0, force)
        else:
            s = math.copysign(1.0, v)
        v_inf = (force - fc * s) / c
        # time to reach v = 0 when decelerating towards it
        t_zero = tau * math.log((v - v_inf) / (-v_inf)) if v != 0.0 and v_inf * s < 0.0 else math.inf
        tt = min(t_zero, rem)
        e = math.exp(-tt / tau)
        x = x + v_inf * tt + (v - v_inf) * tau * (1.0 - e)
        v = 0.0 if t_zero <= rem else v_inf + (v - v_inf) * e
        rem -= tt
    return x, v


def make_stage_record(seed: int, *, n_samples: int = 20000, sample_rate_Hz: float = 1000.0,
                      mass_kg: float = 0.5, viscous_N_s_per_m: float = 2.0, coulomb_N: float = 1.5,
                      stiffness_N_per_m: float = 0.0, noise_m: float = 0.5e-6, bandwidth_Hz: float = 20.0,
                      stroke_m: float = 5e-3, outdir: Path | str | None = None) -> StageRecord:
    """A positioning stage tracking a multi-tone reference under digital PD control.

    The motor force is computed from the *measured* (noisy) position at each sample and held
    until the next (zero-order hold); the carriage obeys m x'' + c x' + k x + Fc·sign(x') = F,
    solved exactly over each hold interval: piecewise exponentials with Coulomb sticking (k = 0),
    or the exact discretisation of the linear oscillator (Fc = 0). No RK4, no smoothed sign: the
    diagnosis is not handed its own model.

    Parameters
    ----------
    seed : int
        Seed of the reference tones and of the sensor noise.
    n_samples, sample_rate_Hz : int, float
        Record length and the controller's sample rate, Hz.
    mass_kg, viscous_N_s_per_m, coulomb_N, stiffness_N_per_m : float
        The carriage (Coulomb friction needs stiffness 0; a spring needs no friction).
    noise_m : float
        RMS white position-sensor noise, m (it also enters the force through the loop).
    bandwidth_Hz : float
        Closed-loop bandwidth of the PD controller (damping ratio 0.7), Hz.
    stroke_m : float
        Amplitude of the largest reference tone, m.
    outdir : path or None
        Write ``stage.csv`` (time_s, force_N, displacement_m) there when given.
    """
    if coulomb_N > 0.0 and stiffness_N_per_m != 0.0:
        raise ValueError("make_stage_record: Coulomb friction is solved exactly only without a spring")
    rng = np.random.default_rng(seed)
    dt = 1.0 / sample_rate_Hz
    t = np.arange(n_samples) * dt
    f_ref = np.array([0.37, 0.81, 1.53, 2.9]) * rng.uniform(0.9, 1.1, 4)
    a_ref = stroke_m * np.array([1.0, 0.6, 0.35, 0.2])
    ph = rng.uniform(0.0, 2.0 * math.pi, 4)
    w_ref = 2.0 * math.pi * f_ref
    r = (a_ref[:, None] * np.sin(w_ref[:, None] * t + ph[:, None])).sum(0)
    rd = (a_ref[:, None] * w_ref[:, None] * np.cos(w_ref[:, None] * t + ph[:, None])).sum(0)
    m, c, k, fc = mass_kg, viscous_N_s_per_m, stiffness_N_per_m, coulomb_N
    wc = 2.0 * math.pi * bandwidth_Hz
    kp = m * wc * wc
    kd = 2.0 * 0.7 * m * wc
    a_f = math.exp(-dt * 2.0 * math.pi * 10.0 * bandwidth_Hz)  # first-order filter of the D term
    if fc == 0.0:
        from scipy.linalg import expm

        big = np.zeros((3, 3))
        big[0, 1] = 1.0
        big[1, 0], big[1, 1], big[1, 2] = -k / m, -c / m, 1.0 / m
        phi = expm(big * dt)  # exact zero-order-hold discretisation of the linear carriage
    x, v = float(r[0]), float(rd[0])
    force = np.empty(n_samples)
    y = np.empty(n_samples)
    noise = noise_m * rng.standard_normal(n_samples)
    v_f = v
    for i in range(n_samples):
        y[i] = x + noise[i]
        if i:
            v_f = a_f * v_f + (1.0 - a_f) * (y[i] - y[i - 1]) / dt
        force[i] = kp * (r[i] - y[i]) + kd * (rd[i] - v_f)
        if fc == 0.0:
            x, v = (phi[0, 0] * x + phi[0, 1] * v + phi[0, 2] * force[i],
                    phi[1, 0] * x + phi[1, 1] * v + phi[1, 2] * force[i])
        else:
            x, v = _free_mass_step(x, v, float(force[i]), dt, m, c, fc)
    truth = {"mass_kg": m, "damping_N_s_per_m": c, "stiffness_N_per_m": k, "coulomb_force_N": fc,
             "noise_m": noise_m}
    path = None
    if outdir is not None:
        Path(outdir).mkdir(parents=True, exist_ok=True)
        path = _write_csv(Path(outdir) / "stage.csv", {"time_s": t, "force_N": force, "displacement_m": y},
                          f"closed-loop stage seed {seed}: m {m} kg, c {c} N·s/m, k {k} N/m, Fc {fc} N")
    return StageRecord(seed, t, force, y, truth, path)


# ---------------------------------------------------------------------------------------------
# a hand-shaken magnetic-levitation harvester: base acceleration in, magnet position out


@dataclass
class BaseExcitedRecord:
    """One base-excited record (see :func:`make_base_excited_record`); SI units.

    ``displacement_m`` is the magnet's position relative to the housing (``position`` 'relative')
    or in the room (``position`` 'absolute': relative position plus the housing's displacement).
    """

    seed: int
    position: str
    time_s: np.ndarray = field(repr=False)
    base_acceleration_m_s2: np.ndarray = field(repr=False)
    displacement_m: np.ndarray = field(repr=False)
    relative_displacement_m: np.ndarray = field(repr=False)
    truth: dict = field(default_factory=dict)
    path: Path | None = None


BASE_POSITIONS = ("relative", "absolute")


def make_base_excited_record(seed: int, *, n_samples: int = 200, sample_rate_Hz: float = 60.0,
                             mass_kg: float = 0.01, natural_frequency_Hz: float = 4.0,
                             damping_ratio: float = 0.05, quadratic_stiffness_N_per_m2: float = 150.0,
                             base_acceleration_rms_m_s2: float = 1.5, position_noise_m: float = 0.1e-3,
                             acceleration_noise_m_s2: float = 0.03, acceleration_offset_m_s2: float = 0.05,
                             position: str = "relative", lead_in_s: float = 2.0,
                             outdir: Path | str | None = None) -> BaseExcitedRecord:
    """A magnet levitated in a hand-shaken tube: housing acceleration in, magnet position out.

    The magnet (``mass_kg``) rides on a magnetic spring that is stiffer on one side (the fixed
    magnet below it): restoring force k·x + k2·x² with k = m·(2π·natural_frequency_Hz)², plus
    viscous damping. Its position x relative to the housing obeys

        m·x'' + R·x' + k·x + k2·x² = −m·a_base(t)

    (x and a_base along the same axis). The hand shakes the housing with six tones between 1.5 and
    8 Hz (seeded amplitudes and phases, rms ``base_acceleration_rms_m_s2``), in closed form, so
    that the housing's displacement is its exact double integral. solve_ivp (DOP853, rtol 1e-10)
    integrates x from rest through ``lead_in_s`` of shaking, then the record is sampled: a camera
    position with white noise ``position_noise_m`` (``position`` 'absolute' adds the housing's
    displacement, which starts at a random place and speed) and an accelerometer with white noise
    ``acceleration_noise_m_s2`` and a constant offset ``acceleration_offset_m_s2``.

    Parameters
    ----------
    seed : int
        Seed of the shaking tones, the housing's start and both sensor noises.
    n_samples, sample_rate_Hz : int, float
        Record length and the camera's (and accelerometer's) sample rate, Hz.
    mass_kg, natural_frequency_Hz, damping_ratio, quadratic_stiffness_N_per_m2 : float
        The magnet and its spring (k2 = 0: a symmetric, linear spring).
    base_acceleration_rms_m_s2 : float
        RMS of the true housing acceleration.
    position_noise_m, acceleration_noise_m_s2, acceleration_offset_m_s2 : float
        Sensor imperfections: white noise of the position and of the acceleration, and the
        accelerometer's offset.
    position : {'relative', 'absolute'}
        What the position column holds.
    lead_in_s : float
        Shaking before the first sample (the record starts mid-motion).
    outdir : path or None
        Write ``harvester.csv`` there when given (``# position = ...`` header key, columns
        time_s, base_acceleration_m_s2, displacement_m).
    """
    from scipy.integrate import solve_ivp

    if position not in BASE_POSITIONS:
        raise ValueError(f"make_base_excited_record: position must be one of {BASE_POSITIONS}, got {position!r}")
    rng = np.random.default_rng(seed)
    m, k2 = mass_kg, quadratic_stiffness_N_per_m2
    w0 = 2.0 * math.pi * natural_frequency_Hz
    k = m * w0 ** 2
    c = 2.0 * damping_ratio * m * w0
    f_tone = np.sort(rng.uniform(1.5, 8.0, 6))
    amp = rng.uniform(0.5, 1.0, 6) / np.sqrt(f_tone)        # a hand: more motion at low frequency
    amp *= base_acceleration_rms_m_s2 / math.sqrt(0.5 * float(np.sum(amp ** 2)))
    ph = rng.uniform(0.0, 2.0 * math.pi, 6)
    w = 2.0 * math.pi * f_tone

    def a_base(t):
        return np.sum(amp[:, None] * np.sin(w[:, None] * np.atleast_1d(t)[None, :] + ph[:, None]), axis=0)

    def rhs(t, s):
        return [s[1], -a_base(t)[0] - (c * s[1] + k * s[0] + k2 * s[0] ** 2) / m]

    t = np.arange(n_samples) / sample_rate_Hz
    sol = solve_ivp(rhs, (-lead_in_s, t[-1]), [0.0, 0.0], t_eval=t, method="DOP853", rtol=1e-10, atol=1e-14)
    if not sol.success:
        raise RuntimeError(f"make_base_excited_record: the integration failed ({sol.message})")
    x = sol.y[0]
    y = x + position_noise_m * rng.standard_normal(n_samples)
    z0, v0 = rng.uniform(-0.05, 0.05), rng.uniform(-0.05, 0.05)
    if position == "absolute":
        # the exact double integral of the tones, from a random start place and speed
        y_base = -np.sum((amp / w ** 2)[:, None] * np.sin(w[:, None] * t[None, :] + ph[:, None]), axis=0)
        v_tones0 = -float(np.sum(amp / w * np.cos(ph)))
        y_base += z0 - float(y_base[0]) + (v0 - v_tones0) * t
        y = y + y_base
    acc = a_base(t) + acceleration_offset_m_s2 + acceleration_noise_m_s2 * rng.standard_normal(n_samples)
    truth = {"mass_kg": m, "stiffness_N_per_m": k, "damping_N_s_per_m": c,
             "quadratic_stiffness_N_per_m2": k2, "position_noise_m": position_noise_m,
             "acceleration_noise_m_s2": acceleration_noise_m_s2,
             "acceleration_offset_m_s2": acceleration_offset_m_s2, "largest_displacement_m": float(np.max(np.abs(x)))}
    path = None
    if outdir is not None:
        Path(outdir).mkdir(parents=True, exist_ok=True)
        path = write_csv(Path(outdir) / "harvester.csv",
                         {"time_s": t, "base_acceleration_m_s2": acc, "displacement_m": y},
                         {"time_s": "%.9g", "base_acceleration_m_s2": "%.9g", "displacement_m": "%.9g"},
                         comments=(f"SYNTHETIC data (generated, not measured): hand-shaken levitation harvester "
                                   f"seed {seed}, m {m} kg, f0 {natural_frequency_Hz} Hz, k2 {k2} N/m²",
                                   f"position = {position}"))
    return BaseExcitedRecord(seed, position, t, acc, y, x, truth, path)
