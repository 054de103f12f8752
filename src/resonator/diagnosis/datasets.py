"""Validated API + its data edge: the Silverbox benchmark (Wigren & Schoukens 2013) with its standard split.

Measured third-party data (an electronic Duffing oscillator, ``m y'' + d y' + a y + b y³ = u``):
``V1`` is the generator voltage (the force proxy u), ``V2`` the output voltage (the displacement
proxy y), sampled at fs = 10^7 / 2^14 Hz. The split is the one of ``nonlinear_benchmarks.Silverbox``
(0-based half-open slices of SNLS80mV): train_val = [40650, 105712), test_multisine =
[105712, 127400), test_arrow_full = [100, 40575), test_arrow_no_extrapolation = [100, 32100). For
each test set a model may use the input and the first 50 measured outputs; the score is the rms of
the simulation error on y[50:], in mV.

The data is never copied into the repository: :func:`find_silverbox` looks for it at the path given,
then ``$FWNAV_SILVERBOX``, then ``$FWNAV_SHARED_DATA/silverbox`` (the tests set the latter to
``<repo>/../shared/data`` when it exists).
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from emfield.errors import InputError

__all__ = [
    "SAMPLE_RATE_HZ", "SPLITS", "TEST_SETS", "N_INITIAL", "ENV_VAR", "SHARED_ENV_VAR",
    "SilverboxSet", "SilverboxData", "SilverboxScore",
    "find_silverbox", "load_silverbox", "score_silverbox",
]

SAMPLE_RATE_HZ = 1e7 / 2 ** 14          # 610.3515625 Hz
N_SAMPLES = 131072
MAT_FILE = "SNLS80mV.mat"
CSV_FILE = "SNLS80mV.csv"
ENV_VAR = "FWNAV_SILVERBOX"
# Folder holding several benchmark data sets (silverbox/, frid_magmech/, ...).
SHARED_ENV_VAR = "FWNAV_SHARED_DATA"
SPLITS = {
    "train_val": (40650, 105712),
    "test_multisine": (105712, 127400),
    "test_arrow_full": (100, 40575),
    "test_arrow_no_extrapolation": (100, 32100),
}
TEST_SETS = ("test_multisine", "test_arrow_full", "test_arrow_no_extrapolation")
N_INITIAL = 50                          # measured outputs a model may use to set its state


@dataclass(frozen=True)
class SilverboxSet:
    """One slice of the record.

    Parameters
    ----------
    name : str
        Split name (``train_val``, ``test_multisine`` ...).
    start, stop : int
        0-based half-open sample range in SNLS80mV.
    time_s : ndarray
        Sample times from the slice start, s.
    u_V, y_V : ndarray
        Input V1 and output V2, V (raw, not demeaned).
    """

    name: str
    start: int
    stop: int
    time_s: np.ndarray = field(repr=False)
    u_V: np.ndarray = field(repr=False)
    y_V: np.ndarray = field(repr=False)


@dataclass(frozen=True)
class SilverboxData:
    """The record and its standard split.

    Parameters
    ----------
    path : str
        File that was read.
    sets : dict of str to SilverboxSet
        ``train_val`` and the three test sets.
    sample_rate_Hz : float
        fs, Hz.
    """

    path: str
    sets: dict = field(repr=False)
    sample_rate_Hz: float = SAMPLE_RATE_HZ


@dataclass(frozen=True)
class SilverboxScore:
    """Benchmark score of one model on one test set.

    Parameters
    ----------
    name : str
        Test set.
    rms_error_mV : float
        RMS of simulated minus measured output on y[N_INITIAL:], mV.
    simulated_V : ndarray
        Simulated output, V.
    status, message : str
        Simulation status and one sentence.
    """

    name: str
    rms_error_mV: float
    simulated_V: np.ndarray = field(repr=False)
    status: str
    message: str


def find_silverbox(path: str | os.PathLike | None = None) -> Path:
    """Folder (or file) of the Silverbox data: ``path``, else ``$FWNAV_SILVERBOX``, else
    ``$FWNAV_SHARED_DATA/silverbox``. Raises InputError naming every place tried."""
    tried = []
    shared = os.environ.get(SHARED_ENV_VAR)
    for cand in ([path] if path is not None else []) + [os.environ.get(ENV_VAR)] + [
            Path(shared) / "silverbox" if shared else None]:
        if not cand:
            continue
        p = Path(cand)
        tried.append(str(p))
        if p.is_file() or (p.is_dir() and ((p / MAT_FILE).is_file() or (p / CSV_FILE).is_file())):
            return p
        if path is not None and cand is path:
            raise InputError(f"Silverbox data: {p} is neither {MAT_FILE}/{CSV_FILE} nor a folder "
                             f"containing one")
    raise InputError(f"Silverbox data not found (tried: {', '.join(tried) or 'nothing'}); pass the "
                     f"folder with {MAT_FILE} or set {ENV_VAR}")


def _read_mat(path: Path) -> tuple[np.ndarray, np.ndarray]:
    from scipy.io import loadmat
    try:
        d = loadmat(str(path))
    except Exception as exc:  # scipy raises several unrelated types for a corrupt file
        raise InputError(f"{path}: cannot be read as a MATLAB file ({exc})") from None
    for key in ("V1", "V2"):
        if key not in d:
            raise InputError(f"{path}: variable {key!r} missing (expected V1 input, V2 output)")
    return (np.asarray(d["V1"], dtype=np.float64).ravel(),
            np.asarray(d["V2"], dtype=np.float64).ravel())


def _read_csv(path: Path) -> tuple[np.ndarray, np.ndarray]:
    u, y = [], []
    with open(path, newline="") as fh:
        reader = csv.reader(fh)
        header = next(reader, None)
        if header is None:
            raise InputError(f"{path}: empty file")
        names = [h.strip().strip('"') for h in header]
        if "V1" not in names or "V2" not in names:
            raise InputError(f"{path} line 1: expected columns V1 and V2, got {names}")
        i1, i2 = names.index("V1"), names.index("V2")
        for line, row in enumerate(reader, start=2):
            if not row or all(not c.strip() for c in row):
                continue
            try:
                u.append(float(row[i1]))
                y.append(float(row[i2]))
            except (ValueError, IndexError):
                raise InputError(f"{path} line {line}: expected numbers in columns V1 and V2") from None
    return np.array(u), np.array(y)


def load_silverbox(path: str | os.PathLike | None = None) -> SilverboxData:
    """Read SNLS80mV (the .mat, else the CSV) and cut the standard split.

    Parameters
    ----------
    path : str, path or None
        The folder with SNLS80mV.mat / .csv or one of the files (None: see :func:`find_silverbox`).

    Returns
    -------
    SilverboxData
    """
    p = find_silverbox(path)
    if p.is_dir():
        p = p / MAT_FILE if (p / MAT_FILE).is_file() else p / CSV_FILE
    u, y = _read_mat(p) if p.suffix.lower() == ".mat" else _read_csv(p)
    if u.shape[0] != N_SAMPLES or y.shape[0] != N_SAMPLES:
        raise InputError(f"{p}: expected {N_SAMPLES} samples of V1 and V2, got {u.shape[0]} and "
                         f"{y.shape[0]}")
    if not (np.all(np.isfinite(u)) and np.all(np.isfinite(y))):
        raise InputError(f"{p}: V1/V2 contain non-finite values")
    sets = {}
    for name, (a, b) in SPLITS.items():
        sets[name] = SilverboxSet(name=name, start=a, stop=b,
                                  time_s=np.arange(b - a) / SAMPLE_RATE_HZ,
                                  u_V=u[a:b].copy(), y_V=y[a:b].copy())
    return SilverboxData(path=str(p), sets=sets)


def score_silverbox(fit, data: SilverboxData, names=TEST_SETS) -> dict:
    """Benchmark scores of a fitted time-series model on the test sets.

    Each test simulation starts from a state estimated from the first N_INITIAL measured outputs
    only (a two-parameter least-squares fit of (z0, v0) with the model fixed); the score is the rms
    error on the remaining samples, mV.

    Parameters
    ----------
    fit : resonator.diagnosis.timeseries.TimeSeriesFit
        Model fitted on ``train_val`` (u in V as the force proxy, y in V as the displacement proxy).
    data : SilverboxData
        The loaded record.
    names : sequence of str
        Test sets to score.

    Returns
    -------
    dict of str to SilverboxScore
    """
    from resonator.diagnosis.timeseries import simulate_timeseries
    out = {}
    for name in names:
        if name not in data.sets:
            raise InputError(f"Silverbox: unknown set {name!r}; expected one of {tuple(data.sets)}")
        s = data.sets[name]
        sim = simulate_timeseries(fit, s.time_s, s.u_V, measured_m=s.y_V, n_initial=N_INITIAL)
        out[name] = SilverboxScore(name=name, rms_error_mV=1e3 * float(sim.rms_error_m),
                                   simulated_V=sim.displacement_m, status=sim.status,
                                   message=sim.message)
    return out
