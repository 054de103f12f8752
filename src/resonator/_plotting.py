"""Edge: figures of the resonator results (matplotlib imported lazily, Agg canvas, no pyplot state).

Every axis carries a label with its unit in square brackets. Each function returns the PNG path.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["plot_simulation", "plot_sweep", "plot_ledger"]

DPI = 110
SIZE_IN = (7.6, 4.4)
COLORS = ("#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#000000")


def _figure(nrows: int = 1, height_scale: float = 1.0):
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(SIZE_IN[0], SIZE_IN[1] * height_scale), dpi=DPI)
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, axes


def _save(fig, path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, format="png")
    return path


def plot_simulation(res, path) -> Path:
    """Displacement, current and voltage of a :class:`~resonator.simulate.SimulationResult`."""
    fig, (a0, a1, a2) = _figure(3, 1.6)
    t_ms = res.time_s * 1e3
    a0.plot(t_ms, res.displacement_m * 1e6, color=COLORS[0])
    a0.set_ylabel("displacement z [um]")
    a1.plot(t_ms, res.current_A * 1e3, color=COLORS[1])
    a1.set_ylabel("current i [mA]")
    a2.plot(t_ms, res.voltage_V * 1e3, color=COLORS[2])
    a2.set_ylabel("voltage U [mV]")
    a2.set_xlabel("time [ms]")
    a0.set_title(f"transient ({res.method}, {res.drive_mode} drive)")
    for a in (a0, a1, a2):
        a.grid(alpha=0.3)
    return _save(fig, path)


def plot_sweep(res, path, title: str | None = None, others=()) -> Path:
    """Amplitude vs frequency of a SweepResult (up solid, down dashed); ``others`` = (label, SweepResult)."""
    fig, (ax,) = _figure()
    series = [("", res)] + list(others)
    ci = 0
    for label, r in series:
        for a, level in enumerate(r.current_rms_A):
            color = COLORS[ci % len(COLORS)]
            ci += 1
            for d, name in enumerate(r.directions):
                ls = "-" if name == "up" else "--"
                lab = f"{label}{level * 1e3:.3g} mA rms, {name}".strip()
                ax.plot(r.frequency_Hz, r.amplitude_m[a, d] * 1e6, ls, color=color, label=lab, lw=1.4)
            for j in r.jumps():
                if j.current_rms_A == level:
                    ax.annotate("", xy=(j.frequency_to_Hz, j.amplitude_to_m * 1e6),
                                xytext=(j.frequency_from_Hz, j.amplitude_from_m * 1e6),
                                arrowprops=dict(arrowstyle="->", color=color, lw=0.8))
    ax.set_xlabel("frequency [Hz]")
    ax.set_ylabel("amplitude (half peak-to-peak) [um]")
    ax.set_title(title or f"steady-state sweep ({res.method})")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    return _save(fig, path)


def plot_ledger(led, path) -> Path:
    """Instantaneous element powers over the recorded window, electrical and mechanical panels."""
    fig, (a0, a1) = _figure(2, 1.4)
    t_ms = (led.time_s - led.time_s[0]) * 1e3
    for c, name in zip(COLORS, ("source", "R_b", "L", "MGY")):
        a0.plot(t_ms, led.power_W[name] * 1e6, color=c, label=name)
    for c, name in zip(COLORS, ("MGY", "mass", "spring_k", "spring_knl", "spring_k2", "R_eq", "c2")):
        if np.any(led.power_W[name] != 0.0):
            a1.plot(t_ms, led.power_W[name] * 1e6, color=c, label=name)
    a0.set_ylabel("electrical power [uW]")
    a1.set_ylabel("mechanical power [uW]")
    a1.set_xlabel("time [ms]")
    a0.set_title(f"Bond Graph power flow, {led.current_rms_A * 1e3:.3g} mA rms at {led.frequency_Hz:.5g} Hz")
    for a in (a0, a1):
        a.grid(alpha=0.3)
        a.legend(fontsize=7, ncol=4)
    return _save(fig, path)
