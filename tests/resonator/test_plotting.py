"""resonator.plotting: the one figure set checks every axis label for its unit before it writes."""

from __future__ import annotations

import pytest

from resonator.plotting import new_figure, save, styled


def test_save_refuses_an_axis_without_its_unit(tmp_path):
    with styled():
        fig, axes = new_figure()
    axes[0, 0].plot([0.0, 1.0], [0.0, 1.0])
    axes[0, 0].set_xlabel("time [s]")
    axes[0, 0].set_ylabel("amplitude")
    with pytest.raises(ValueError, match="no unit"):
        save(fig, tmp_path / "f.png")
    assert not (tmp_path / "f.png").exists()
    axes[0, 0].set_ylabel("amplitude [m]")
    assert save(fig, tmp_path / "f.png").stat().st_size > 0
