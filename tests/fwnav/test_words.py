"""The words of the pages: people's labels, Unicode symbols, no claims the numbers contradict."""

from fwnav._words import diagnosis_words, discrepancy_words, effect_words, param_label, slug, unicode_text


def test_labels_for_identifiers():
    assert param_label("stiffness_N_per_m") == ("stiffness", "stiffness k")
    assert param_label("gain")[0] == "force_gain" and "force" in param_label("gain")[1]
    assert param_label("some_new_effect_N")[1] == "some new effect"
    assert effect_words(("cubic_stiffness:hardening", "coulomb_friction")) == \
        "cubic stiffness (hardening) + coulomb friction"
    assert slug("10 mA rms") == "10mA_rms" and slug("P_u (rms of P_I + P_C)") == "P_u_rms_of_P_I_P_C"


def test_unicode_units_and_numbers():
    assert unicode_text("R_b = 75 mOhm, 4.6 uW, eta_e, omega, m(zdot^2) - k(z^2)") == \
        "R_b = 75 mΩ, 4.6 µW, η_e, ω, m(ż²) - k(z²)"
    text = diagnosis_words("grows with amplitude^1.8 (k_nl = 1.27e+08 N/m³)")
    assert "^" not in text and "1.27×10⁸" in text and "e+08" not in text


def test_a_feature_within_the_noise_claims_nothing():
    d = {"significant": False, "sigma": 1.65,
         "text": "the peak amplitude grows super-linearly with the drive, as drive^1.016"}
    words = discrepancy_words(d)
    assert "super-linearly" not in words and "within the noise" in words and "1.6 σ" in words
    d["significant"] = True
    assert "super-linearly" in discrepancy_words(d)


def test_unicode_keeps_comparison_signs_and_marks_means():
    from fwnav._words import unicode_text

    assert unicode_text("hardening (k_nl > 0), mean <zdot^2>") == "hardening (k_nl > 0), mean ⟨ż²⟩"
