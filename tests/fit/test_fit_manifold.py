"""Second fit stage: the held-out error and its AD gradient (against central differences and the
numba/LAMMPS-checked transferability functions), and the walk along the exact-fit family (targets
held to round-off, held-out score lowered)."""

import dataclasses

import numpy as np
import pytest

from msdem.fit.heldout import HELDOUT_KEYS, HeldOut
from msdem.fit.loss import LossFunction
from msdem.fit.run import fit_settings, loss_spec
from msdem.properties import equilibrium_lattice_constant
from msdem.stability.transferability import load_reference
from msdem.targets import tabulated_targets
from msdem.tersoff import PAPER_TABLE2

TARGETS = tabulated_targets("config/reference/silicon.yaml")["values"]
REF = load_reference("config/reference/silicon_transferability.yaml")
# the exact fit of tests/fit/test_fit.py, rounded to 4-6 digits (the walk retracts it onto the family first); an
# m = 3 fit, walked with m = 3 held (the fit's default holds m = 1)
M3 = {"fit": {"fixed": {"m": 3.0}}}
NEAR_EXACT = dataclasses.replace(PAPER_TABLE2, A=1885.9, B=343.46, lam1=2.5919, lam2=1.6778, lam3=1.6271,
                                 beta=0.095045, n=3.8655, gamma=1.0, c=67.670, d=3.3419, costheta0=-0.17630)


def test_heldout_values_match_the_screen_and_gradients_match_differences():
    from msdem.stability.transferability import transferability

    a0 = equilibrium_lattice_constant(PAPER_TABLE2)
    ho = HeldOut(REF, a0)
    h, g, calc, state = ho.evaluate(PAPER_TABLE2)
    rec = transferability(PAPER_TABLE2, name="paper")  # numba relaxations, vacancy checked against LAMMPS
    table = {row["key"]: row["calc"] for row in rec["table"]}
    for k, v in calc.items():
        assert v == pytest.approx(table[k], abs=2e-6), k  # same relaxations; Brent/L-BFGS tolerances
    for name, idx in (("lam2", 8), ("costheta0", 5)):
        x = getattr(PAPER_TABLE2, name)
        d = 1e-5 * max(abs(x), 0.1)
        hp = ho.evaluate(dataclasses.replace(PAPER_TABLE2, **{name: x + d}), state)[0]
        hm = ho.evaluate(dataclasses.replace(PAPER_TABLE2, **{name: x - d}), state)[0]
        # envelope theorem: relaxed geometries held; differences re-relax. 1e-7 relative observed on Si(C)
        assert g[idx] == pytest.approx((hp - hm) / (2 * d), rel=1e-4), name


def test_walk_keeps_the_targets_and_lowers_the_heldout_error():
    from msdem.fit.manifold import manifold_descent

    loss = LossFunction(**loss_spec(TARGETS, fit_settings(M3)))
    ho = HeldOut(REF, loss.a_star)
    res = manifold_descent(loss, ho, loss.u_of_params(NEAR_EXACT), max_iter=2, step0=0.05)
    assert res["family_dimension"] == 4  # 10 variables, rank-6 Jacobian of the targets
    assert len(res["path"]) == 3 and res["path"][-1]["score"] < res["path"][0]["score"]
    assert res["score"] == min(q["screen_score"] for q in res["path"])  # the best point by the screen's view
    rep = loss.report(res["u"])
    assert res["max_residual"] < 1e-12 and rep["rms_rel_error"] < 1e-10  # the seven targets held exactly
    # the walk's held-out values are the screen's at its end point (no branch carried along the path)
    fresh = ho.evaluate(loss.params_of_u(res["u"]))[2]
    for k, v in fresh.items():
        assert res["calc"][k] == pytest.approx(v, abs=1e-6), k


def test_screen_view_relaxes_beta_tin_as_the_screen_does_whatever_the_walk_carried():
    """A state whose β-tin sits at c/a 0.78, on the slide towards diamond (where both default walks had
    carried theirs, to the bound 0.80): the warm-started evaluation follows the slide, `screen_view`
    gives the screen's β-tin (the interior minimum, c/a 0.523 for the paper's set) and the walk's
    ranking uses that."""
    from msdem.stability.transferability import beta_tin, transferability

    ho = HeldOut(REF, equilibrium_lattice_constant(PAPER_TABLE2))
    _, _, calc, state = ho.evaluate(PAPER_TABLE2)
    bt = beta_tin(PAPER_TABLE2)
    assert 0.50 < bt["c_over_a"] < 0.55 and not bt["at_bound"]
    calc_slid = ho.evaluate(PAPER_TABLE2, {**state, "beta_tin": (bt["V_A3"], 0.78)})[2]
    assert calc_slid["dE_beta_tin"] < calc["dE_beta_tin"] - 0.5  # the slide: E/atom falls from c/a 0.58 on
    screen = ho.screen_view(PAPER_TABLE2, calc_slid)
    table = {row["key"]: row["calc"] for row in transferability(PAPER_TABLE2, name="paper")["table"]}
    assert screen["dE_beta_tin"] == pytest.approx(table["dE_beta_tin"], abs=2e-6)
    assert screen["dE_beta_tin"] == pytest.approx(calc["dE_beta_tin"], abs=1e-9)
    assert {k: v for k, v in screen.items() if k != "dE_beta_tin"} == {k: v for k, v in calc_slid.items()
                                                                          if k != "dE_beta_tin"}


def test_heldout_score_weights_entries_as_the_transferability_score():
    """sqrt(H) = sqrt(Σ (w r)² / Σ w²), the transferability score's rule (weighted RMS of r = (calc − ref)/ref
    divided by the RMS of w), also for weights other than 1 (an earlier H used Σ w r² / Σ w)."""
    ws = (2.0, 0.5, 1.0, 3.0, 1.0, 0.25, 1.5)
    weights = {k: ws[i % len(ws)] if r["weight"] > 0 else 0.0 for i, (k, r) in enumerate(REF.items())}
    ref = {k: {**r, "weight": weights[k]} for k, r in REF.items()}
    ho = HeldOut(ref, 5.43)
    calc = {k: r["value"] * (1.0 + 0.01 * (i + 1)) for i, (k, r) in enumerate(ho.ref.items())}
    rel = {k: 0.01 * (i + 1) for i, k in enumerate(ho.ref)}
    num = sum((weights[k] * rel[k]) ** 2 for k in ho.ref)
    den = sum(weights[k] ** 2 for k in ho.ref)
    assert ho.score(calc) == pytest.approx(np.sqrt(num / den), rel=1e-12)
    assert abs(ho.score(calc) - np.sqrt(sum(weights[k] * rel[k] ** 2 for k in ho.ref) / sum(weights[k] for k in ho.ref))) > 1e-4


NONLINEAR_REFERENCE = "config/reference/silicon_nonlinear_experiment.yaml"
# the set `snakemake --cores 2 all` selected before the nonlinear score (issue 29's "selected set today",
# β₁₀₀ = −1.32): an exact fit whose [100] nonlinearity has the wrong sign
SELECTED_BEFORE = dataclasses.replace(PAPER_TABLE2, A=19992.38267569468, B=32.122200855312975, lam1=4.374547202025277,
                                      lam2=0.9941267491685903, lam3=1.4341701846256254, beta=0.0012300750417861732,
                                      n=2.108566420700558, gamma=1.0, c=8.591529482005281, d=0.30173178397541955,
                                      costheta0=-0.21290605887598016)


def test_nonlinear_entries_join_the_heldout_error_with_their_gradient():
    """With the nonlinear reference, the six relaxed third-order constants, B′ and the DFT record's curve points
    enter H with absolute scales; their part of dH/dp (central differences of the fast path) matches
    differences of H. The curve points are σ_nn − M ε of the exact JAX path (a second code)."""
    from msdem.nonlinear import (DIRECTIONS, elastic_constants, elastic_constants_fast, load_nonlinear_reference,
                                 uniaxial_modulus, uniaxial_strain_stress)

    nl_ref = load_nonlinear_reference(NONLINEAR_REFERENCE)["entries"]
    assert any("direction" in r for r in nl_ref.values())
    a0 = equilibrium_lattice_constant(PAPER_TABLE2)
    plain, with_nl = HeldOut(REF, a0), HeldOut(REF, a0, nonlinear=nl_ref)
    h0, g0, calc0, state = plain.evaluate(PAPER_TABLE2)
    h, g, calc, state_nl = with_nl.evaluate(PAPER_TABLE2)
    c3 = elastic_constants_fast(PAPER_TABLE2, a0)
    exact = elastic_constants(PAPER_TABLE2, relaxed=True)
    for k, r in nl_ref.items():
        if "direction" in r:
            n = DIRECTIONS[r["direction"]]
            sig = uniaxial_strain_stress(PAPER_TABLE2, n, [r["strain"]])[0]
            m = uniaxial_modulus(exact["C11"], exact["C12"], exact["C44"], n)
            assert calc[k] == pytest.approx(sig - m * r["strain"], abs=2e-5), k  # fast moduli: 2e-4 GPa × |ε| ≤ 0.08
        else:
            assert calc[k] == pytest.approx(c3[k], abs=1e-9)
    # H is the weighted mean over all entries (Σ w²: the polytypes' 7, the constants' 7, one per curve): the
    # polytype part keeps its share
    n_poly, n_all = len(plain.entries), sum(r["weight"] ** 2 for r in with_nl.entries.values())
    assert n_all == pytest.approx(n_poly + 7 + len({r["direction"] for r in nl_ref.values() if "direction" in r}))
    part = sum((r["weight"] * (calc[k] - r["value"]) / r["scale"]) ** 2 for k, r in nl_ref.items()) / n_all
    assert h == pytest.approx(h0 * n_poly / n_all + part, rel=1e-12)
    assert with_nl.polytype_score(calc) == pytest.approx(np.sqrt(h0), rel=1e-12)
    for name, idx in (("lam2", 8), ("n", 6), ("costheta0", 5)):
        x = getattr(PAPER_TABLE2, name)
        # Richardson of the central differences at d and 2d (O(d⁴)): with the [111] curve the plain O(d²) one is off
        # by 4.6e-4 of lam2's at d = 3e-4 and 5.2e-3 at 1e-3 (measured); the round-off (~4e-7 GPa) allows 1e-4
        d = 1e-4 * max(abs(x), 0.1)

        def central(step):
            hp = with_nl.evaluate(dataclasses.replace(PAPER_TABLE2, **{name: x + step}), state_nl)[0]
            hm = with_nl.evaluate(dataclasses.replace(PAPER_TABLE2, **{name: x - step}), state_nl)[0]
            return (hp - hm) / (2 * step)

        assert g[idx] == pytest.approx((4 * central(d) - central(2 * d)) / 3, rel=1e-4), name
        assert abs(g[idx] - g0[idx] * n_poly / n_all) > 1e-3 * abs(g[idx])  # the nonlinear part is not nil


def test_screen_rejects_the_wrong_nonlinearity():
    """The screen with the nonlinear reference: β₁₀₀ <= 0 fails its hard check (the set selected before
    the nonlinear score, β₁₀₀ = −1.32), the paper's set (β₁₀₀ = +2.63) passes it; a constant against both
    the reference's DFT record and experiment fails the toec_signs check (the paper's C144 = −130 against
    DFT +24 and experiment +12; the set before: C123 = +366 against −56 and −64), one against experiment
    alone is a warning. The table and the score carry the entries."""
    from msdem.nonlinear import load_nonlinear_reference, nonlinear_verdict
    from msdem.stability.transferability import transferability

    wrong = transferability(SELECTED_BEFORE, name="before", nonlinear_reference=NONLINEAR_REFERENCE)
    assert not wrong["checks"]["beta_100_positive"]["passed"]
    assert wrong["checks"]["beta_100_positive"]["value"] == pytest.approx(-1.32, abs=0.01)
    assert wrong["status"] == "failed" and any("beta_100_positive" in r for r in wrong["reasons"])
    assert not wrong["checks"]["toec_signs"]["passed"] and "C123" in wrong["checks"]["toec_signs"]["rule"]
    paper = transferability(PAPER_TABLE2, name="paper", nonlinear_reference=NONLINEAR_REFERENCE)
    assert paper["checks"]["beta_100_positive"]["passed"]
    assert not paper["checks"]["toec_signs"]["passed"] and "C144" in paper["checks"]["toec_signs"]["rule"]
    assert paper["status"] == "failed"  # −130 against +24 and +12: more than 60 GPa from each
    off = transferability(PAPER_TABLE2, name="paper", nonlinear_reference=NONLINEAR_REFERENCE, dft_sign_rule=False)
    assert "toec_signs" not in off["checks"] and any(w.startswith("C144") for w in off["warnings"])  # ci.yaml's
    ref = load_nonlinear_reference(NONLINEAR_REFERENCE)
    # C123 = +1: 65 GPa from experiment's −64 (against it), 57 from DFT's −56 (not): experiment alone, a warning
    alone = {**{k: ref["entries"][k]["value"] for k in ("C111", "C112", "C144", "C155", "C456")}, "C123": 1.0,
             "beta_100": 1.0}
    assert nonlinear_verdict(alone, ref)[0].startswith("C123 = 1 GPa has the opposite sign")
    plain = transferability(PAPER_TABLE2, name="paper")
    rows = {r["key"]: r for r in paper["table"]}
    assert rows["C144"]["ref"] == 12 and rows["C144"]["scale"] == 100.0
    assert paper["score"] != plain["score"] and "beta_100_positive" not in plain["checks"]
    flipped = {"beta_100": 1.0, "C111": -825, "C112": -451, "C123": -64, "C144": -47, "C155": -310, "C456": -64}
    assert nonlinear_verdict(flipped, ref) == []  # opposite sign but within 60 GPa of +12
    flipped["C144"] = -49
    assert len(nonlinear_verdict(flipped, ref)) == 1


def test_walk_record_names_variables_on_their_bounds(tmp_path):
    """`_walk` (one second-stage worker) records the end point's polytype-only score and every variable
    held on its fit.bounds bound (here none: two steps from the near-exact fit), and the report names a
    bound reached as a finding."""
    from msdem.fit.run import _walk
    from msdem.report.fit_transfer import fit_transfer_section

    spec = loss_spec(TARGETS, fit_settings(M3))
    loss = LossFunction(**spec)
    res = _walk(spec, "config/reference/silicon_transferability.yaml", None, loss.u_of_params(NEAR_EXACT), 2)
    assert res["variables_at_bound"] == [] and res["polytype_score"] == pytest.approx(res["score"], rel=1e-12)
    walk = {"start": 18, "score_start": 3.2, "score": 1.2, "steps": 60, "evaluations": 88, "wall_s": 127.0,
            "loss": 1e-30, "family_dimension": 4, "polytype_score_start": 4.17, "polytype_score": 1.0,
            "variables_at_bound": [{"variable": "A", "value": 19992.4, "bound": 20000.0}]}
    text = fit_transfer_section({"heldout_comparison": {"cand00": {"target_rms_rel": 0.0, "heldout_score": 1.2,
                                                                  "calc": {k: 1.0 for k in HELDOUT_KEYS}}},
                                 "manifold": {"walks": [walk]}}, tmp_path)
    assert "(polytypes, surfaces, vacancy alone 4.170 -> 1.000)" in text
    assert "A = 19992.4 on its fit.bounds bound 20000" in text


def test_capped_vacancy_relaxation_refuses_a_runaway():
    """The front's cap (HeldOut.vacancy_max_iter): a vacancy left above 1e-4 eV/Å after that many iterations
    raises (the front rejects the trial point), where the uncapped evaluation relaxes it and scores it."""
    a0 = equilibrium_lattice_constant(PAPER_TABLE2)
    ho = HeldOut(REF, a0)
    h, _, calc, state = ho.evaluate(PAPER_TABLE2)
    ho.vacancy_max_iter = 2
    with pytest.raises(RuntimeError, match="vacancy relaxation"):
        ho.evaluate(PAPER_TABLE2)  # from the perturbed cold start: two iterations are not enough
    ho.vacancy_max_iter = 500
    assert ho.evaluate(PAPER_TABLE2, state)[0] == pytest.approx(h, rel=1e-9)


def test_relaxation_that_leaves_its_start_is_refused():
    """relax_positions(max_shift_A): an iterate farther than the limit from the start raises, a relaxation
    that stays within it gives the unguarded result bit for bit (line-search trials are not iterates)."""
    from msdem.properties import relax_positions

    x0 = np.zeros((3, 3))
    far = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.0, -1.5, 0.5]])  # the minimum, 2 Å from the start

    def well(x):
        d = x - far
        return 0.5 * float(np.sum(d * d)), -d

    free = relax_positions(well, x0, fmax_eV_A=1e-8)
    assert np.allclose(free, far, atol=1e-7)
    with pytest.raises(RuntimeError, match="left its start"):
        relax_positions(well, x0, fmax_eV_A=1e-8, max_shift_A=0.8)
    assert np.array_equal(relax_positions(well, x0, fmax_eV_A=1e-8, max_shift_A=2.5), free)


def test_front_vacancy_guard_refuses_a_far_relaxation_and_keeps_a_near_one():
    """HeldOut.vacancy_max_shift_A (the front's guard): a warm start whose relaxation moves an atom farther than
    the limit raises, one within it scores as unguarded; the cold start (no state) is never guarded."""
    a0 = equilibrium_lattice_constant(PAPER_TABLE2)
    ho = HeldOut(REF, a0)
    h, _, _, state = ho.evaluate(PAPER_TABLE2)
    other = dataclasses.replace(PAPER_TABLE2, lam2=PAPER_TABLE2.lam2 * 1.01)
    h_other = ho.evaluate(other, state)[0]
    moved = float(np.max(np.linalg.norm(ho.evaluate(other, state)[3]["vacancy"] - state["vacancy"], axis=1)))
    assert moved > 1e-3
    ho.vacancy_max_shift_A = 0.5 * moved
    with pytest.raises(RuntimeError, match="left its start"):
        ho.evaluate(other, state)
    ho.vacancy_max_shift_A = 0.8
    assert ho.evaluate(other, state)[0] == h_other
    assert ho.evaluate(PAPER_TABLE2)[0] == pytest.approx(h, rel=1e-9)  # no state: the guard does not apply
