"""The layout of the resonator kernels' arrays and the one status enum of every solver.

Plain constants (no numba): the packed parameter array ``p``, the drive array, the state vector
of the integrators, the sweep outputs, the acceleration kinds, and the status codes with their one
message table (as scipy keeps ``MESSAGES`` beside ``OdeResult.status``). The kernels
(:mod:`resonator.force_kernels`, the integrators, the sweep loops, the harmonic balance in
:mod:`resonator._hb`) and the diagnosis read the same names from here.

The model equation these entries parameterise, and the meaning of the drive ``u``, are written
once, in :mod:`resonator.force_kernels`.

Parameter array ``p`` (the layout of docs/architecture.md; this module owns the constants):

====  ============  ==============================================================================
idx   name          meaning
====  ============  ==============================================================================
0     P_MASS        m, kg
1     P_DAMP        R_eq, N·s/m
2     P_K           k, N/m
3     P_KNL         k_nl (cubic stiffness), N/m^3
4     P_K2          k2 (quadratic stiffness), N/m^2
5     P_C2          c2 (quadratic damping, force c2·v·|v|), N·s^2/m^2
6     P_FC          Coulomb friction force Fc, N
7     P_VSMOOTH     friction smoothing speed v_s, m/s (force Fc·tanh(v/v_s))
8     P_COUPLING    0 = constant gain P_KEM0, 1 = table k_em(P_ZREST + z)
9     P_KEM0        constant gain (k_em at rest for current drive, N/A; 1 for force; m for base accel.)
10    P_ZREST       rest offset s_rest, m (table coordinate at z = 0)
11    P_RB          coil resistance R_b, ohm
12    P_L           coil inductance L, H
13    P_TAB_N       number of table points n (0 when no table)
14    P_TAB_Z0      table start z0, m
15    P_TAB_DZ      table step dz, m
16..  P_TAB         kem[0..n-1] (N/A) then dkem[0..n-1] (N/(A·m))
====  ============  ==============================================================================

Coulomb friction is smoothed as ``Fc·tanh(v/v_s)``: exact ``Fc·sign(v)`` for ``|v| >> v_s``; below
``v_s`` it acts as a viscous damper ``Fc/v_s`` (no stick phase). The ledger counts its power
``Fc·tanh(v/v_s)·v >= 0`` as dissipation, so the smoothing never creates energy.
"""

from __future__ import annotations

__all__ = [
    "P_MASS", "P_DAMP", "P_K", "P_KNL", "P_K2", "P_C2", "P_FC", "P_VSMOOTH",
    "P_COUPLING", "P_KEM0", "P_ZREST", "P_RB", "P_L", "P_TAB_N", "P_TAB_Z0", "P_TAB_DZ",
    "P_TAB", "P_FIXED_SIZE", "COUPLING_CONSTANT", "COUPLING_TABLE", "D_MULTISINE", "D_SAMPLED", "MODE_CURRENT", "MODE_VOLTAGE",
    "MODE_VOLTAGE_ALGEBRAIC", "Y_Z", "Y_V", "Y_I", "Q_SOURCE", "Q_JOULE", "Q_DAMP", "Q_C2",
    "Q_FC", "Q_MGY", "N_STATE", "N_PHYS", "S_AMPLITUDE", "S_OFFSET", "S_P_SOURCE", "S_P_JOULE",
    "S_P_MGY", "S_P_DAMP", "S_P_C2", "S_P_FC", "S_CYCLES", "S_ERROR", "S_STATUS", "S_STEPS",
    "N_SCALARS", "ACCEL_CONST", "ACCEL_CONST_FC", "ACCEL_TABLE", "ACCEL_TABLE_FC", "ST_OK", "ST_LEFT_TABLE", "ST_ESCAPED",
    "ST_NONFINITE", "ST_STEP_UNDERFLOW", "ST_MAX_STEPS", "ST_NOT_CONVERGED", "ST_MAX_POINTS", "ST_UNSTABLE", "STATUS_NAMES", "MESSAGES",
]

# --- parameter indices (docs/architecture.md) -------------------------------------------------
P_MASS = 0
P_DAMP = 1
P_K = 2
P_KNL = 3
P_K2 = 4
P_C2 = 5
P_FC = 6
P_VSMOOTH = 7
P_COUPLING = 8
P_KEM0 = 9
P_ZREST = 10
P_RB = 11
P_L = 12
P_TAB_N = 13
P_TAB_Z0 = 14
P_TAB_DZ = 15
P_TAB = 16  # first table value; kem occupies [P_TAB, P_TAB+n), dkem [P_TAB+n, P_TAB+2n)
P_FIXED_SIZE = 16  # length of p without table data

COUPLING_CONSTANT = 0.0
COUPLING_TABLE = 1.0


# --- drives ------------------------------------------------------------------------------------
# Packed drive array ``d`` (built by resonator.drive):
#   multisine:  [D_MULTISINE, n, offset, A_0, omega_0, phi_0, ..., A_{n-1}, omega_{n-1}, phi_{n-1}]
#               u(t) = offset + sum_c A_c sin(omega_c t + phi_c)   (A peak, omega rad/s, phi rad)
#   sampled:    [D_SAMPLED, n, t0, dt, u_0, ..., u_{n-1}]  linear between samples, end values held
D_MULTISINE = 0.0
D_SAMPLED = 1.0


# --- time-domain state ------------------------------------------------------------------------
# Drive modes: current source (Sf, the paper's), voltage source (Se) with the current as a state
# (L > 0) or algebraic (L = 0).
MODE_CURRENT = 0
MODE_VOLTAGE = 1
MODE_VOLTAGE_ALGEBRAIC = 2

# State vector y: z, v, i, then running integrals (J) of the element powers for the Bond Graph ledger.
Y_Z = 0
Y_V = 1
Y_I = 2          # coil current in voltage mode (state); unused (0) in current/algebraic mode
Q_SOURCE = 3     # ∫ U i dt, the source (Sf or Se)
Q_JOULE = 4      # ∫ R_b i² dt
Q_DAMP = 5       # ∫ R_eq v² dt
Q_C2 = 6         # ∫ c2 |v|³ dt
Q_FC = 7         # ∫ Fc tanh(v/v_s) v dt
Q_MGY = 8        # ∫ k_em v i dt  (gyrator: electrical in = mechanical out)
N_STATE = 9
N_PHYS = 3       # components under error control


# --- steady-state sweep outputs ---------------------------------------------------------------
# Per-point scalar outputs, columns of the ``scalars`` array of the sweep kernels.
S_AMPLITUDE = 0   # half peak-to-peak of z (trigonometric interpolant of the converged cycle), m
S_OFFSET = 1      # mean of z over the cycle, m
S_P_SOURCE = 2    # <U i> = <R_b i²> + <k_em ż i> (the L term averages to 0 over a period), W
S_P_JOULE = 3     # <R_b i²>, W
S_P_MGY = 4       # <k_em ż i>, W
S_P_DAMP = 5      # <R_eq ż²>, W
S_P_C2 = 6        # <c2 |ż|³>, W
S_P_FC = 7        # <Fc tanh(ż/v_s) ż>, W
S_CYCLES = 8      # cycles integrated at this point (transient + the recorded one)
S_ERROR = 9       # estimated distance of the recorded cycle's start from the periodic orbit (relative)
S_STATUS = 10     # ST_OK, ST_NOT_CONVERGED or a divergence code
S_STEPS = 11      # RK4 steps per drive period used at this point (sized from the fastest time scale)
N_SCALARS = 12


# --- accelerations of the 2-state current-driven resonator ------------------------------------
# Four accelerations, selected by an integer ``kind`` fixed for a whole run (a branch the CPU predicts;
# a branch on the float Fc inside the step let LLVM evaluate tanh speculatively at every call, ~2-3x
# slower). A run-time kind compiles each kernel once; a literal kind (numba.literally) compiled every
# caller once per kind, several seconds each on a cold cache, for no measured gain in steps per second.
ACCEL_CONST = 0
ACCEL_CONST_FC = 1
ACCEL_TABLE = 2
ACCEL_TABLE_FC = 3


# --- status codes: one enum for every solver (time-domain integrators and sweeps, harmonic balance)
ST_OK = 0
ST_LEFT_TABLE = 1       # the motion left the k_em table range
ST_ESCAPED = 2          # the motion left the potential well (|z| past the softening escape limit)
ST_NONFINITE = 3        # the integration produced a non-finite state
ST_STEP_UNDERFLOW = 4   # the adaptive step size underflowed
ST_MAX_STEPS = 5        # the step limit was reached (a sweep: unstable at the finest RK4 step tried)
ST_NOT_CONVERGED = 6    # no steady state / periodic solution found
ST_MAX_POINTS = 7       # continuation stopped at its point budget
# the harmonic balance's time-domain fallback went non-finite without crossing an escape bound: a
# numerical blow-up (a spring stiffening too much for the step), not the motion leaving a well
ST_UNSTABLE = 8

# The status of a result as a word (``HBSweep.status``, ``HBResult.status``).
STATUS_NAMES = {
    ST_OK: "ok",
    ST_LEFT_TABLE: "out_of_table",
    ST_ESCAPED: "escaped",
    ST_NONFINITE: "not_converged",
    ST_STEP_UNDERFLOW: "not_converged",
    ST_MAX_STEPS: "not_converged",
    ST_NOT_CONVERGED: "not_converged",
    ST_MAX_POINTS: "max_points",
    ST_UNSTABLE: "not_converged",
}

# The one sentence per failure status of the time-domain solvers (:func:`resonator.simulate.divergence_message`
# fills it in): ``{at}`` is " at t = ... s" for a transient and empty for a sweep point (the caller names
# the frequency), ``{zlo}``, ``{zhi}`` the table range, ``{zlim}`` the escape limit and ``{esc}`` the softening
# escape displacement, m. The harmonic balance words its own (it names the frequency and the harmonics).
MESSAGES = {
    ST_LEFT_TABLE: ("the magnet left the k_em table{at}: the displacement must stay in [{zlo:.4g}, {zhi:.4g}] m "
                    "(table coordinate rest_offset_m + z); reduce the drive or build a wider table "
                    "(fwnav table build --z-range)"),
    ST_ESCAPED: ("the motion diverged{at}: |z| exceeded {zlim:.4g} m, beyond the softening escape displacement "
                 "{esc:.4g} m where the spring force k z + k2 z^2 + k_nl z^3 changes sign; reduce the drive or "
                 "the softening terms"),
    ST_NONFINITE: ("the integration produced a non-finite state{at} (unstable step); use a smaller step or "
                   "method='dopri5'"),
    ST_STEP_UNDERFLOW: "the adaptive step size underflowed{at}; loosen rtol or check the model",
    ST_MAX_STEPS: "the step limit was reached{at}; loosen rtol or shorten the duration",
    ST_NOT_CONVERGED: "the steady state did not converge within the cycle limit",
}
