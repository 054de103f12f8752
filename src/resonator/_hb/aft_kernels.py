"""Harmonic-balance kernels: the trigonometric tables, the sampled signals of a Fourier series, their
Fourier coefficients and Galerkin matrices (alternating frequency-time), and the workspace of a
point solve (every buffer allocated once per sweep)."""

from __future__ import annotations

from collections import namedtuple

import numpy as np
from numba import njit


_LS_MAX = 8             # line-search halvings
_TWO_PI = 2.0 * np.pi


# ----------------------------------------------------------------------------------------------
# tables and signals
# ----------------------------------------------------------------------------------------------
@njit(cache=True)
def trig_tables(n_samples, k_max):
    """cos(kτ_n), sin(kτ_n) for k = 0..k_max on τ_n = 2πn/N; arrays (k_max+1, N)."""
    ct = np.empty((k_max + 1, n_samples))
    st = np.empty((k_max + 1, n_samples))
    for k in range(k_max + 1):
        for j in range(n_samples):
            a = _TWO_PI * ((k * j) % n_samples) / n_samples
            ct[k, j] = np.cos(a)
            st[k, j] = np.sin(a)
    return ct, st


# rows of the sample buffer w.smp (rows of one array, not separate 1-D arrays: a view per
# argument costs reference counting at every call in the point loop)
_Z = 0      # displacement, m
_V = 1      # velocity, m/s
_Q = 2      # internal minus drive force, N
_S = 3      # tangent stiffness, N/m
_C = 4      # tangent damping, N·s/m
_CR = 5     # zero crossings of v (friction means)
_G = 6      # gain g(z)
_GS = 7     # gain slope g'(z)


@njit(cache=True, _nrt=False)
def _signals(x, omega, H, ct, st, a):
    """Displacement (m) and velocity (m/s) of the series x on the N samples, into rows _Z, _V
    of a (harmonic by harmonic: the sample loop is contiguous)."""
    N = ct.shape[1]
    x0 = x[0]
    for j in range(N):
        a[_Z, j] = x0
        a[_V, j] = 0.0
    for k in range(1, H + 1):
        xa = x[2 * k - 1]
        xb = x[2 * k]
        for j in range(N):
            ck = ct[k, j]
            sk = st[k, j]
            a[_Z, j] += xa * ck + xb * sk
            a[_V, j] += k * (xb * ck - xa * sk)
    for j in range(N):
        a[_V, j] *= omega


@njit(cache=True, _nrt=False)
def _fourier(a, row, K, ct, st, C, rc):
    """Plain means C[rc, k] = <w cos kτ>, C[rc+1, k] = <w sin kτ>, k = 0..K, of w = a[row].

    Two harmonics per pass over the samples: four independent sums keep the adder busy (each
    sum still runs over the samples in order, so the means do not depend on the pairing)."""
    N = a.shape[1]
    inv = 1.0 / N
    k = 0
    while k + 1 <= K:
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        s3 = 0.0
        for j in range(N):
            wj = a[row, j]
            s0 += wj * ct[k, j]
            s1 += wj * st[k, j]
            s2 += wj * ct[k + 1, j]
            s3 += wj * st[k + 1, j]
        C[rc, k] = s0 * inv
        C[rc + 1, k] = s1 * inv
        C[rc, k + 1] = s2 * inv
        C[rc + 1, k + 1] = s3 * inv
        k += 2
    if k == K:
        s0 = 0.0
        s1 = 0.0
        for j in range(N):
            wj = a[row, j]
            s0 += wj * ct[k, j]
            s1 += wj * st[k, j]
        C[rc, k] = s0 * inv
        C[rc + 1, k] = s1 * inv


@njit(cache=True, _nrt=False)
def _galerkin(C, rc, bas, M, ig):
    """M[ig]_ij = weight_i <w φ_i φ_j> from the Fourier means C[rc] (cos), C[rc+1] (sin) of w
    (product-to-sum, exact on the grid).

    Basis function i is cos (bas[1, i] = 0) or sin (1) of frequency bas[0, i]/2 (the doubled
    integer frequency, so half-integer harmonics share the code); weight 1 for the constant,
    else 2.
    """
    n = bas.shape[1]
    K = C.shape[1]
    constant = C[rc + 1, 0] == 0.0
    for k in range(1, K):
        if C[rc, k] != 0.0 or C[rc + 1, k] != 0.0:
            constant = False
    if constant:
        # w constant (linear damping): G = w·I (the basis is orthonormal under the weights)
        for i in range(n):
            for j in range(n):
                M[ig, i, j] = 0.0
            M[ig, i, i] = C[rc, 0]
        return
    for i in range(n):
        fi = bas[0, i]
        ki = bas[1, i]
        wi = 0.5 if fi == 0 else 1.0           # weight · ½ of the product-to-sum identities
        for j in range(n):
            fj = bas[0, j]
            kj = bas[1, j]
            sp = (fi + fj) // 2                 # frequency of the sum term
            dm = (fi - fj) // 2                 # signed frequency of the difference term (i − j)
            ad = abs(dm)
            if ki == 0 and kj == 0:
                val = C[rc, ad] + C[rc, sp]
            elif ki == 1 and kj == 1:
                val = C[rc, ad] - C[rc, sp]
            elif ki == 0:                       # cos_i sin_j = ½[sin(j+i) + sin(j−i)]
                val = C[rc + 1, sp] + (C[rc + 1, ad] if dm <= 0 else -C[rc + 1, ad])
            else:                               # sin_i cos_j = ½[sin(i+j) + sin(i−j)]
                val = C[rc + 1, sp] + (C[rc + 1, ad] if dm >= 0 else -C[rc + 1, ad])
            M[ig, i, j] = wi * val


@njit(cache=True)
def _basis_full(H):
    n = 2 * H + 1
    f2 = np.zeros(n, dtype=np.int64)
    kind = np.zeros(n, dtype=np.int64)
    for k in range(1, H + 1):
        f2[2 * k - 1] = 2 * k
        f2[2 * k] = 2 * k
        kind[2 * k] = 1
    return f2, kind


@njit(cache=True)
def _basis_half(H):
    n = 2 * H
    f2 = np.zeros(n, dtype=np.int64)
    kind = np.zeros(n, dtype=np.int64)
    for k in range(1, H + 1):
        f2[2 * k - 2] = 2 * k - 1
        f2[2 * k - 1] = 2 * k - 1
        kind[2 * k - 1] = 1
    return f2, kind


@njit(cache=True, _nrt=False)
def _assemble(M, igs, igc, bas, omega, m, iJ):
    """M[iJ] = −m ω² K² + G[s] + ω G[c] D (G[s] = M[igs], G[c] = M[igc]; D: d/dτ on the coefficients)."""
    n = bas.shape[1]
    for i in range(n):
        for j in range(n):
            fj = 0.5 * bas[0, j]
            # column j of G[c]·D: d/dτ cos(fτ) = −f sin(fτ); d/dτ sin(fτ) = f cos(fτ)
            if bas[0, j] == 0:
                gd = 0.0
            elif bas[1, j] == 0:
                gd = -fj * M[igc, i, j + 1]
            else:
                gd = fj * M[igc, i, j - 1]
            M[iJ, i, j] = M[igs, i, j] + omega * gd
        fi = 0.5 * bas[0, i]
        M[iJ, i, i] -= m * omega * omega * fi * fi


# ----------------------------------------------------------------------------------------------
# workspace: every buffer of a point solve, allocated once per sweep (no allocation in the loop)
# ----------------------------------------------------------------------------------------------
# Few fields, each a stack of same-shaped buffers: numba passes a namedtuple field by field, so
# every call taking the workspace costs compile time (and reference counting) per field.
HBWork = namedtuple("HBWork", [
    "smp",                  # samples (8, N): z, v, q, s, c, cr, g, gs (rows _Z.._GS)
    "Q",                    # force means (2, H+3): cos, sin of harmonics 0..H+2 (above H: truncation)
    "tm",                   # tangent means (4, 2H+1): stiffness cos/sin, damping cos/sin, 0..2H
    "vec",                  # vectors (6, n): r, rt, drdw, dx, step, xt
    "mat",                  # matrices (5, n, n): G[s], G[c], J, J trial, kept LU
    "math",                 # half-harmonic Hill matrices (3, 2H, 2H): G[s], G[c], LU
    "piv", "pivh", "bh",    # LU pivots (n, 2H), half-harmonic vector (2H)
    "bas", "bash",          # bases (2, n) and (2, 2H): doubled frequency, cos/sin kind
])


@njit(cache=True)
def _new_work(H, N):
    """Workspace for H harmonics on N samples."""
    n = 2 * H + 1
    nh = 2 * H
    bas = np.empty((2, n), dtype=np.int64)
    bash = np.empty((2, nh), dtype=np.int64)
    f2, kind = _basis_full(H)
    f2h, kindh = _basis_half(H)
    for j in range(n):
        bas[0, j] = f2[j]
        bas[1, j] = kind[j]
    for j in range(nh):
        bash[0, j] = f2h[j]
        bash[1, j] = kindh[j]
    return HBWork(np.zeros((8, N)), np.zeros((2, H + 3)), np.zeros((4, n)), np.zeros((6, n)),
                  np.zeros((5, n, n)), np.zeros((3, nh, nh)), np.zeros(n, dtype=np.int64),
                  np.zeros(nh, dtype=np.int64), np.zeros(nh), bas, bash)
