"""The report's trade-off section (msdem/report/fit_transfer.py) from a fit.json-like dict."""

import json

import numpy as np

from msdem.report.fit_transfer import KEYS, fit_transfer_section


def test_section_table_figure_and_verdict(tmp_path):
    calc = {k: 1.0 for k in KEYS}
    fit = {"heldout_comparison": {
        "paper": {"target_rms_rel": 0.0335, "heldout_score": 2.59, "calc": calc},
        "Si(C)": {"target_rms_rel": 0.20, "heldout_score": 0.21, "calc": calc},
        "cand00": {"target_rms_rel": 1e-15, "heldout_score": 0.32, "calc": calc},
        "start7": {"target_rms_rel": 0.0, "heldout_score": 4.07, "walk_start": True}},
        "manifold": {"walks": [{"start": 7, "score_start": 4.07, "score": 0.32, "steps": 53, "evaluations": 80,
                                "wall_s": 90.0, "loss": 1e-28, "family_dimension": 4}]}}
    text = fit_transfer_section(fit, tmp_path)
    assert (tmp_path / "fit_transfer.png").stat().st_size > 1000
    assert "| cand00 | 1e-13 | 0.320 |" in text and "start7 |" not in text
    assert "above the best published set (Si(C), 0.210, which misses the targets by 20.0 % RMS)" in text
    assert fit_transfer_section({}, tmp_path) == ""


def test_section_with_the_front(tmp_path):
    calc = {k: 1.0 for k in KEYS}
    comp = {"Si(C)": {"target_rms_rel": 0.17, "heldout_score": 0.222, "calc": calc},
            "cand01": {"target_rms_rel": 1e-15, "heldout_score": 0.342, "calc": calc}}
    front = [{"weight": None, "target_rms_rel": 0.0, "heldout_score": 0.342, "calc": calc},
             {"weight": 10.0, "target_rms_rel": 0.05, "heldout_score": 0.25, "calc": calc},
             {"weight": 1.0, "target_rms_rel": 0.10, "heldout_score": 0.20, "calc": calc}]
    pareto = {"start": {"candidate": "cand01", "heldout_score": 0.342, "walk_recorded_score": 0.342},
              "front": front, "published": {"Si(C)": comp["Si(C)"]},
              "crossing": {"Si(C)": {"reached": True, "point": 2, "target_rms_rel": 0.0764,
                                     "point_target_rms_rel": 0.10, "point_score": 0.20}},
              "score_at_published_rms": {"Si(C)": 0.20},
              "checks": {"failures": [], "independent_max_abs_diff": {"E_vac": 1e-9}}}
    text = fit_transfer_section({"heldout_comparison": comp}, tmp_path, pareto)
    assert "| front 1 | 10 | 5 | 0.250 |" in text and "| front 0 | ∞ | 0 | 0.342 |" in text
    assert "reaches Si(C)'s held-out score 0.222 at target RMS 7.64 %" in text
    assert "the front scores 0.200" in text and "+0.120 from Si(C)'s 0.222" in text
    assert (tmp_path / "fit_transfer.png").stat().st_size > 1000


def test_nonlinear_table_against_experiment(tmp_path):
    """Every set's relaxed third-order constants beside experiment's (and the DFT record's, which the
    reference names), its RMS deviation and the screen's verdict: a set with β₁₀₀ <= 0 is named as such, one
    with experiment's signs agrees."""
    calc = {k: 1.0 for k in KEYS}
    good = {"C111": -825, "C112": -451, "C123": -64, "C144": 12, "C155": -310, "C456": -64, "B_prime": 4.2,
            "beta_100": 1.98}
    wrong = {"C111": -280, "C112": -849, "C123": 366, "C144": 298, "C155": -579, "C456": -263, "B_prime": 5.21,
             "beta_100": -1.32}
    comp = {"cand00": {"target_rms_rel": 0.0, "heldout_score": 1.2, "polytype_score": 1.0, "curve_score": 0.5,
                       "calc": calc, "nonlinear": good},
            "before": {"target_rms_rel": 0.0, "heldout_score": 0.9, "polytype_score": 0.312, "calc": calc,
                       "nonlinear": wrong}}
    fit = {"heldout_comparison": comp,
           "manifold": {"settings": {"nonlinear_reference": "config/reference/silicon_nonlinear_experiment.yaml"}}}
    text = fit_transfer_section(fit, tmp_path)
    assert "| experiment | -825 | -451 | -64 | 12 | -310 | -64 | 4.20 | 1.98 |" in text
    assert ("| cand00 | -825 | -451 | -64 | 12 | -310 | -64 | 4.20 | 1.98 | 0 | 0.500 | 1.000 | 1.200 | agrees in sign |"
            in text)
    rec = json.loads(open("config/reference/silicon_nonlinear_pyscf.json").read())
    for d in ("100", "111"):  # the record's curve points within ±8 %, each scale hypot(0.32, its largest k change)
        if f"uniaxial_{d}" in rec:
            dk = {**rec[f"uniaxial_{d}"]["k_change_GPa"], **rec[f"uniaxial_{d}"].get("k_change_fine_GPa", {})}
            scale = np.hypot(0.32, max(abs(v) for e, v in dk.items() if abs(float(e)) <= 0.08))
            assert f"[{d}] at ε = -7.5, -5.0, -2.5, +2.5, +5.0, +7.5 %, scale {scale:.2f} GPa" in text
    row = next(line for line in text.splitlines() if line.startswith("| before | -280 |"))
    # the reference names the PySCF record (dft_record): C123 = +366 is against both (the record's, experiment −64)
    c123 = rec["toec"]["values_GPa"]["C123"]
    assert row.endswith("| 0.312 | 0.900 | beta_100 = -1.32 <= 0; C123 = 366 GPa contradicts both DFT and "
                        f"experiment in sign (DFT {c123:.0f}, experiment -64 GPa; more than 60 GPa from each) |"), row
    assert "| 5.21 | -1.32 | 373 |" in row  # B′, β₁₀₀, RMS deviation from experiment (GPa)
    assert "Third-order elasticity" not in fit_transfer_section({"heldout_comparison": comp}, tmp_path)


def test_goals_along_the_front():
    """Issue 29's goals (the nonlinear reference's `goals`) at each front point: a point with experiment's constants,
    β₁₀₀ 1.98 and polytype score 0.30 meets them all and is named; with β₁₀₀ 2.8 (too steep) and 0.5 no point does,
    and the section says so plainly."""
    from msdem.nonlinear import load_nonlinear_reference
    from msdem.report.fit_transfer import front_goal_lines

    ref = load_nonlinear_reference("config/reference/silicon_nonlinear_experiment.yaml")
    exp = {"C111": -825, "C112": -451, "C123": -64, "C144": 12, "C155": -310, "C456": -64, "B_prime": 4.2}
    off = {**exp, "C111": -971, "C144": -47}
    front = [{"target_rms_rel": 0.0, "beta_100": 2.81, "polytype_score": 0.499, "calc": off},
             {"target_rms_rel": 0.05, "beta_100": 1.98, "polytype_score": 0.30, "calc": exp}]
    text = "\n".join(front_goal_lines(front, ref))
    assert "| front 0 | 0 | 2.81 | -47 | 64 | yes | 0.499 | beta, poly missed |" in text
    assert "| front 1 | 5 | 1.98 | 12 | 0 | yes | 0.300 | all |" in text
    assert "- all together: front point 1, at target RMS 5 %" in text
    text = "\n".join(front_goal_lines(front[:1], ref))
    assert "β₁₀₀ in [1.5, 2.5]: no front point" in text and "**no front point** holds every goal" in text
    assert front_goal_lines([{k: v for k, v in front[0].items() if k != "beta_100"}], ref) == []  # a front before β
