"""The one number formatter: engineering prefixes, the noise floor of ratios, σ counts to 2 digits (issue 20 item 6)."""

import math

import pytest

from emfield.units import format_number, format_quantity, format_ratio, format_sigma, parse_number, scale_for


@pytest.mark.parametrize("value,unit,text", [
    (6.3751e-05, "m", "63.8 µm"),          # sweep: "peak 6.3751e-05 m"
    (92379.360e-6, "W", "92.4 mW"),        # efficiency: "P_a = 92379.360 uW"
    (14488.10e-6, "Ω", "14.5 mΩ"),         # efficiency: "omega·L = 14488.10 uOhm"
    (3.686e4 * 1e-6, "W", "36.9 mW"),      # design: "3.686e+04 uW"
    (999.96e-6, "m", "1.00 mm"),           # rounding carries into the next prefix
    (110e-6, "kg", "110 mg"),              # kg is prefixed as grams
    (-0.0907, "N/A", "−90.7 mN/A"),
    (2.5, "m", "2.50 m"),                  # no kilometres of stroke: the largest length prefix is none
    (3.8e6, "N/m³", "3.80×10⁶ N/m³"),      # a unit without prefixes keeps its value
    (0.0, "W", "0 W"),
])
def test_format_quantity_picks_the_prefix_of_the_magnitude(value, unit, text):
    assert format_quantity(value, unit) == text
    factor, shown = scale_for(value, unit)
    assert parse_number(text.split(" ")[0]) * factor == pytest.approx(value, rel=5e-3, abs=1e-300)


def test_ratios_hide_round_off_and_sigma_counts_keep_two_digits():
    assert format_ratio(-2.6e-10) == "0 %"            # |eta_m| < 1e-9 is the integrator's noise
    assert format_ratio(0.399106) == "39.9 %"
    assert format_sigma(412045.5) == "4.1×10⁵"        # not "412045.5 σ"
    assert format_sigma(0.00012345) == "1.2×10⁻⁴"
    assert format_sigma(4.03) == "4.0" and format_sigma(241.9) == "240"
    assert format_quantity(float("nan"), "W") == "n/a"
    with pytest.raises(ValueError):
        format_number(math.inf)
