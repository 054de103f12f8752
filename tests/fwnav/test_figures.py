"""fwnav._figures: the label check made before saving, and every reproduce figure passes it."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pytest

from fwnav import _figures as F


def test_axis_check_rejects_a_label_without_unit_or_a_missing_label():
    with F.styled():
        fig, axes = F.new_figure()
        ax = axes[0, 0]
        ax.plot([0, 1], [0, 1])
        ax.set_xlabel("frequency")
        ax.set_ylabel("amplitude [µm]")
    with pytest.raises(ValueError, match="no unit"):
        F.axis_records(fig, "bad")
    ax.set_xlabel("")
    with pytest.raises(ValueError, match="no x label"):
        F.axis_records(fig, "bad")
    ax.set_xlabel("frequency [Hz]")
    assert F.axis_records(fig, "good")[0].xlabel == "frequency [Hz]"


def test_categorical_axis_needs_a_label_but_no_unit():
    fig = F.plot_power_bars({"source": 3e-4, "R_b": 2.7e-4, "mass": 1e-16})
    rec = F.axis_records(fig, "bars")[0]
    assert rec.y_categorical and rec.ylabel == "Bond Graph element" and rec.xlabel.endswith("[µW]")


def test_shared_x_of_an_upper_panel_needs_no_label():
    t = np.linspace(0, 1e-3, 50)
    fig = F.plot_power_cycle(t, {"a": np.sin(t), "b": np.cos(t)}, {"top": ["a"], "bottom": ["b"]})
    recs = F.axis_records(fig, "cycle")
    assert recs[0].xlabel == "" and recs[1].xlabel.endswith("[ms]")


def test_every_reproduce_figure_saves_a_labelled_png(tmp_path):
    s = np.linspace(-3e-3, 3e-3, 101)
    f = np.linspace(200.0, 350.0, 31)
    amp = 1e-4 / (1 + ((f - 267.0) / 10.0) ** 2)
    figures = {
        "kem": F.plot_kem(s, {"per turn": np.sin(s * 1e3), "sliding": 1.1 * np.sin(s * 1e3)}, "per turn", 5.5e-4),
        "sweeps": F.plot_amplitude_sweeps(f, [amp, 2 * amp], ["10 mA", "20 mA"], marker_Hz=267.0),
        "duffing": F.plot_duffing_sweeps(
            [{"frequency_Hz": f, "amplitude_m": amp, "label": "up"},
             {"frequency_Hz": f, "amplitude_m": amp, "label": "down", "style": "--"}],
            [{"frequency_Hz": 300.0, "from_m": 2e-4, "to_m": 5e-5, "label": "jump"}]),
    }
    for name, fig in figures.items():
        rec = F.save_figure(fig, tmp_path, name, f"caption {name}")
        path = tmp_path / rec.file
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        pixels = mpimg.imread(path)
        assert pixels.shape[0] == rec.height_px and pixels.shape[1] == rec.width_px
        for ax in rec.axes:
            for label, cat in ((ax.xlabel, ax.x_categorical), (ax.ylabel, ax.y_categorical)):
                assert cat or not label or F.UNIT_PATTERN.search(label)
        assert rec.to_dict()["axes"]
