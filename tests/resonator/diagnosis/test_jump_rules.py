"""Noise and outlier rules that respect jumps (issue 19, item 4), on sweeps whose upper branch is
about 10× the lower branch's peak, and the clamped-beam generator they are measured on.

The reference response is the first-harmonic Duffing equation in closed form (a cubic in A²,
numpy roots), independent of the project's harmonic balance: x'' + 2ζx' + x + γx³ = F cos Ωτ,
A²[(1 − Ω² + ¾γA²)² + (2ζΩ)²] = F²; a sweep follows the outer (stable) root nearest its last
amplitude and jumps when that root ends at a fold.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from resonator.diagnosis.common._noise import branch_rel_noise, jump_steps, third_difference_sd
from resonator.diagnosis.measured import NEIGHBOUR_AGREEMENT, SPIKE_FACTOR, read_measured_set

ZETA = 1.0 / 1000.0                       # Q = 500
LEVELS_F = np.geomspace(0.5e-3, 2e-3, 5)  # top level: upper branch ~12x the lower branch's peak (checked)


def _outer_roots(w: float, zeta: float, gamma: float, force: float) -> np.ndarray:
    d = 1.0 - w * w
    r = np.roots([(0.75 * gamma) ** 2, 1.5 * gamma * d, d * d + (2 * zeta * w) ** 2, -force ** 2])
    u = np.sort(r[(np.abs(r.imag) <= 1e-9 * np.abs(r).max()) & (r.real > 0)].real)
    return np.sqrt(u[[0, -1]])


def duffing_sweep(omega: np.ndarray, force: float, zeta: float = ZETA, gamma: float = 1.0) -> np.ndarray:
    """Amplitudes along ``omega`` in sweep order (stable branch followed, jump at its fold)."""
    out, prev = [], None
    for w in omega:
        r = _outer_roots(float(w), zeta, gamma, force)
        out.append(r[0] if prev is None else r[int(np.argmin(np.abs(np.log(r / prev))))])
        prev = out[-1]
    return np.array(out)


def _largest_step(a: np.ndarray) -> int:
    return int(np.argmax(np.abs(np.diff(np.log(a)))))


def _beam_sweeps(omega: np.ndarray) -> list[np.ndarray]:
    """Up and down sweeps of the five levels (sweep order)."""
    return [duffing_sweep(om, f) for f in LEVELS_F for om in (omega, omega[::-1])]


@pytest.fixture(scope="module")
def fine_sweeps():
    """The five levels up and down on 190 points over 0.8-1.75 f0 (computed once)."""
    omega = np.linspace(0.8, 1.75, 190)
    return omega, _beam_sweeps(omega)


def test_reference_sweeps_have_an_upper_branch_ten_times_the_lower_peak(fine_sweeps):
    omega, sweeps = fine_sweeps
    up, down = sweeps[-2], sweeps[-1]
    j = _largest_step(down)
    assert up.max() / down[:j + 1].max() > 10.0
    # the first-harmonic backbone at the up sweep's last upper point: Ω² = 1 + ¾γA² within the damping
    k = _largest_step(up)
    assert omega[k] ** 2 == pytest.approx(1.0 + 0.75 * up[k] ** 2, rel=2e-2)


def test_branch_noise_never_differences_across_jumps_or_removed_points():
    """Coarse stepped sweeps (24 points) with 10x jumps, 1.5 % noise, 2 % zero dropouts: the plain pooled
    third differences read the jumps as noise (> 1.5x), the branch rule stays within 1.5x (over seeds
    0-19: plain 1.68-2.31x, branch 0.91-1.58x, what is left being the curvature of the coarse grid)."""
    rng = np.random.default_rng(19)
    omega = np.linspace(0.8, 1.75, 24)
    sigma = 0.015
    clean = _beam_sweeps(omega)
    noisy = [a * (1.0 + sigma * rng.standard_normal(a.size)) for a in clean]
    for a in noisy:
        a[rng.choice(a.size, 1, replace=False)] = 0.0        # lost lock: reads 0
    plain = third_difference_sd([np.log(a[a > 0]) for a in noisy])
    assert plain > 1.5 * sigma                               # the case the plain rule gets wrong
    est = branch_rel_noise(noisy)
    assert sigma / 1.5 < est < 1.5 * sigma


def test_branch_noise_is_exact_on_noise_free_branches_with_gaps():
    """log A quadratic on each branch and a 10x jump between them; every fifth point removed, so
    runs of four remain: each run's one third difference is 0, so the noise is 0 (none crosses a gap
    or the jump), while differencing the usable points across the gaps reads as noise."""
    i = np.arange(60.0)
    la = np.where(i < 32, 0.02 * i + 0.003 * i ** 2, math.log(0.1) + 0.01 * i - 0.002 * i ** 2)
    a = np.exp(la)
    valid = (np.arange(a.size) % 5) != 4
    assert branch_rel_noise([a], [valid]) == pytest.approx(0.0, abs=1e-12)
    assert third_difference_sd([la[valid]]) > 1e-3


def test_jump_steps_are_the_jumps_not_the_steep_flanks(fine_sweeps):
    """On the reference sweeps the up sweeps' 10x jumps are found, and no step of a smooth flank is a
    jump (the down sweeps' jumps up land on a flank as steep as themselves at Q = 500 on this grid)."""
    for n, a in enumerate(fine_sweeps[1]):
        steps = np.flatnonzero(jump_steps(np.log(a), 0.015)).tolist()
        assert steps == [_largest_step(a)] if n % 2 == 0 else steps in ([], [_largest_step(a)])


def _csv(path, sweeps):
    rows = ["frequency_Hz,force_peak_N,amplitude_m,sweep"]
    for f, a, d in sweeps:
        rows += [f"{f[k]:.9g},0.001,{a[k]:.9g},{d}" for k in range(f.size)]
    path.write_text("\n".join(rows) + "\n")
    return path


def test_a_peak_sampled_once_is_no_outlier_but_a_spike_on_a_flank_is(tmp_path):
    """Q = 500 on a 2 %-of-f0 grid: the resonance falls on one point, 9x its neighbours, which agree
    (the plain one-sweep spike rule fires); it is measured by both directions and kept. The same
    factor on a monotone flank is still an outlier."""
    omega = np.arange(0.8, 1.3, 0.02)
    up = duffing_sweep(omega, 3e-4)
    down = duffing_sweep(omega[::-1], 3e-4)
    k = int(np.argmax(up))
    nb = np.array([up[k - 1], up[k + 1]])
    assert up[k] > SPIKE_FACTOR * nb.max() and nb.max() < NEIGHBOUR_AGREEMENT * nb.min()
    f = 200.0 * omega
    m = read_measured_set([_csv(tmp_path / "peak.csv", [(f, up, "up"), (f[::-1], down, "down")])])
    assert all(s.valid.all() for s in m.sweeps)
    # one direction only: still kept (the response rises to it and falls after it)
    m = read_measured_set([_csv(tmp_path / "peak_up.csv", [(f, up, "up")])])
    assert m.sweeps[0].valid.all()
    spiked = up.copy()
    spiked[k - 5] *= 9.0                                    # below resonance: the response only rises there
    m = read_measured_set([_csv(tmp_path / "flank.csv", [(f, spiked, "up")])])
    assert np.flatnonzero(~m.sweeps[0].valid).tolist() == [k - 5]


def test_upper_branch_end_before_a_jump_is_kept_in_one_sweep(tmp_path):
    """An up sweep whose upper branch ends 10x above the lower branch, with a noise spike-like last point:
    B2 < B1 << P >> L1 > L2. The last upper point is never dropped."""
    f = np.linspace(180.0, 230.0, 11)
    a = np.array([1.0, 1.3, 1.7, 2.2, 3.0, 40.0, 4.0, 3.1, 2.5, 2.2, 2.0]) * 1e-6
    m = read_measured_set([_csv(tmp_path / "end.csv", [(f, a, "up")])])
    assert m.sweeps[0].valid.all()


@pytest.mark.parametrize("softening", [False, True], ids=["hardening", "softening"])
def test_beam_generator_regime_noise_and_no_branch_point_dropped(tmp_path, softening):
    """make_beam_case: the issue's regime; the reader removes exactly the dropouts (reported with their
    lines), never a riding-branch point before its jump; the branch noise is within 1.5x of the generator's."""
    from resonator.diagnosis.synthetic import BEAM_LEVELS, make_beam_case

    case = make_beam_case(7, tmp_path, softening=softening)
    t = case.truth
    assert 190.0 <= t["quality_factor"] <= 570.0 and 6.0 <= t["up_branch_ratio"] <= 10.0
    assert 0.01 <= t["noise_rel"] <= 0.02 and 0.01 <= t["dropout_fraction"] <= 0.02
    assert len(case.sweeps) == 2 * BEAM_LEVELS and all(180 <= s.frequency_Hz.size <= 200 for s in case.sweeps)
    m = case.truth_model
    assert t["cubic_over_linear_stiffness_per_m2"] == m.cubic_stiffness_N_per_m3 / m.stiffness_N_per_m
    assert (m.cubic_stiffness_N_per_m3 < 0) == softening
    data = read_measured_set([case.path])
    ride = "down" if softening else "up"
    assert len(data.sweeps) == len(case.sweeps)
    for s, g in zip(data.sweeps, case.sweeps):
        assert (s.drive, s.direction) == (pytest.approx(g.drive_m_s2), g.direction)
        assert np.flatnonzero(~s.valid).tolist() == g.dropouts.tolist()
        lines = ", ".join(str(x) for x in s.lines[g.dropouts])
        assert any(f"as dropouts (lines {lines})" in w for w in data.warnings)
    top = [g for g in case.sweeps if g.direction == ride][-1]
    assert top.jump is not None and top.jump > 10        # the riding branch is long, and it ends in a jump
    est = branch_rel_noise([s.amplitude_m for s in data.sweeps], [s.valid for s in data.sweeps])
    assert t["noise_rel"] / 1.5 < est < 1.5 * t["noise_rel"]


def test_beam_generator_against_the_first_harmonic_closed_form(tmp_path):
    """The generator's noise-free top-level sweeps (harmonic balance, 9 harmonics, jumps integrated in time)
    against the closed-form first-harmonic Duffing response of the same beam: amplitudes within 3 %
    away from the jumps, and the same jump frequency within two grid steps."""
    from resonator.diagnosis.synthetic import make_beam_case

    case = make_beam_case(3, tmp_path)
    m = case.truth_model
    f0 = m.natural_frequency_Hz
    zeta = m.damping_N_s_per_m / (2.0 * math.sqrt(m.stiffness_N_per_m * m.mass_kg))
    gamma = m.cubic_stiffness_N_per_m3 / m.stiffness_N_per_m
    for g in case.sweeps[-2:]:
        force = m.mass_kg * g.drive_m_s2 / m.stiffness_N_per_m      # static deflection of the base force, m
        ref = duffing_sweep(g.frequency_Hz / f0, force, zeta, gamma)
        j_ref = _largest_step(ref) + 1
        assert g.jump is not None and abs(g.jump - j_ref) <= 2
        away = np.abs(np.arange(ref.size) - j_ref) > 2
        np.testing.assert_allclose(g.clean_amplitude_m[away], ref[away], rtol=0.03)


def test_no_one_point_upper_branch_looks_like_a_spike_to_the_two_direction_rule():
    """The premise of the two-direction spike rule near jumps (measured._updown_spikes): on Duffing sweeps
    (Q 125-500, grids of 1-3 % of f0, drives from near-linear to 10x branches), no up-sweep point with
    hysteresis (the down sweep 2x lower there) stands 3x above both its neighbours while they agree: an
    upper branch's last point has its previous point on the branch too, so the rule cannot call it."""
    seen = 0
    for zeta in (0.001, 0.004):
        for h in (0.01, 0.03):
            for force in np.geomspace(2e-4, 2e-3, 6):
                for off in (0.0, 0.5 * h):
                    om = np.arange(0.8 + off, 1.3, h)
                    up = duffing_sweep(om, force, zeta)
                    down = duffing_sweep(om[::-1], force, zeta)[::-1]
                    k = np.arange(1, om.size - 1)
                    nb_hi = np.maximum(up[k - 1], up[k + 1])
                    nb_lo = np.minimum(up[k - 1], up[k + 1])
                    hyst = up[k] > 2.0 * down[k]
                    seen += int(hyst.any())
                    assert not np.any(hyst & (up[k] > SPIKE_FACTOR * nb_hi) & (nb_hi < NEIGHBOUR_AGREEMENT * nb_lo))
    assert seen >= 10                                      # of 48 sweeps (the rest are near-linear or jump past 1.3 f0)


def test_beam_generator_rejects_an_unknown_engine(tmp_path):
    from resonator.diagnosis.synthetic import make_beam_case

    with pytest.raises(ValueError, match="method expected 'hb' or 'time', got 'rk4'"):
        make_beam_case(1, tmp_path, method="rk4")
    assert not any(tmp_path.iterdir())


@pytest.mark.slow
def test_beam_generator_time_domain_sweeps_fall_off_before_the_fold(tmp_path):
    """method='time' (20-40 s on the shared machine): the stepped sweep integrated in time agrees with the harmonic balance
    of the same beam wherever both are on one branch, and its up sweeps leave the upper branch at or
    before the harmonic balance's fold, never after (a real sweep's jump depends on perturbations)."""
    from resonator.diagnosis.synthetic import _beam_sweeps, make_beam_case

    case = make_beam_case(1, tmp_path, method="time")
    assert 6.0 <= case.truth["up_branch_ratio"] <= 10.0 and case.truth["method"] == "time"
    f = case.sweeps[0].frequency_Hz
    hb, _ = _beam_sweeps(case.truth_model, f, [g.drive_m_s2 for g in case.sweeps[::2]], "hb")
    earlier = 0
    for li, g in enumerate(case.sweeps[::2]):
        a_hb = hb[li, 0]
        j_hb = _largest_step(a_hb) + 1
        assert g.jump is not None and g.jump <= j_hb
        earlier += g.jump < j_hb
        same = np.abs(np.log(g.clean_amplitude_m / a_hb)) < math.log(1.5)
        np.testing.assert_allclose(g.clean_amplitude_m[same], a_hb[same], rtol=2e-3)
    assert earlier >= 3


def test_branch_noise_is_none_without_a_run_of_four():
    """10x jumps every three points leave no run of four on one branch: no estimate, rather than the
    jumps read as noise."""
    a = np.tile([1.0, 1.01, 1.02, 10.0, 10.1, 10.2], 8)
    assert branch_rel_noise([a]) is None
    assert branch_rel_noise([np.ones(4)]) is None                 # shorter than min_points
    assert branch_rel_noise([np.ones(20)], [np.arange(20) % 3 != 2]) is None  # runs of two between removed points
