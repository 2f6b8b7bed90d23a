"""PySCF nonlinear references (msdem/targets/nonlinear_dft.py): the extraction of the relaxed third-order
constants, the equation of state and the curves on models with known answers (the Tersoff set's exact
constants, a linear law), the record's k-check and its reproduction from the SCF cache, and the committed
record (config/reference/silicon_nonlinear_pyscf.json). The SCFs themselves are the slow path, run by
`msdem nonlinear-references`."""

import json
import os
from pathlib import Path

import numpy as np
import pytest

from msdem.nonlinear import (TOEC_KEYS, _PrimitiveCellEngine, elastic_constants_fast, uniaxial_modulus,
                             uniaxial_strain_stress)
from msdem.properties import equilibrium_lattice_constant
from msdem.targets import nonlinear_dft as nd
from msdem.tersoff import PAPER_TABLE2
from msdem.units import EV_PER_A3_TO_GPA

RECORD = Path("config/reference/silicon_nonlinear_pyscf.json")
SETTING = {"xc": "lda,vwn", "basis": "gth-dzvp", "pseudo": "gth-pade", "ecut": 40, "conv_tol": 1e-9}


class TersoffPoint:
    """point(a, F, u, label) of the paper's Tersoff set: cell energy (eV) and Cauchy stress (GPa) from the
    numba kernel, the model whose relaxed constants msdem.nonlinear knows exactly."""

    def __init__(self, *args, n_k=6, k_error=0.0):
        self.a0 = equilibrium_lattice_constant(PAPER_TABLE2)
        self.engine = _PrimitiveCellEngine(PAPER_TABLE2, self.a0, skin_A=0.6)
        self.n_k, self.k_error, self.used, self.n_scf, self.cpu_s, self.labels = n_k, k_error, {}, 0, 0.0, []

    def __call__(self, a_A, f, u_A, label):
        cell, pos = nd.strained_geometry(a_A, f, u_A)
        e, _, virial = self.engine.compute(pos, cell)
        sigma = virial / abs(np.linalg.det(cell)) * EV_PER_A3_TO_GPA
        # a model "k-mesh error": a stress that grows with the strain's square, 1/n² on the n-mesh
        eta = 0.5 * (np.asarray(f).T @ np.asarray(f) - np.eye(3))
        sigma = sigma + self.k_error / self.n_k**2 * np.trace(eta) ** 2 * np.eye(3)
        self.labels.append(label)
        self.used[label] = {"label": label, "wall_s": 1.0, "cpu_s": 1.0}
        return {"energy_eV": float(e), "stress_GPa": sigma, "key": label}


class LinearLaw:
    """S = C2 η exactly (energy ½ V0 ηC2η + ½ k|u|², no coupling to the sublattice): every third-order
    constant is zero."""

    c2 = np.array([[160, 64, 64, 0, 0, 0], [64, 160, 64, 0, 0, 0], [64, 64, 160, 0, 0, 0],
                   [0, 0, 0, 80, 0, 0], [0, 0, 0, 0, 80, 0], [0, 0, 0, 0, 0, 80]], float)

    def __call__(self, a_A, f, u_A, label):
        f = np.asarray(f)
        eta = 0.5 * (f.T @ f - np.eye(3))
        v = np.array([eta[0, 0], eta[1, 1], eta[2, 2], 2 * eta[1, 2], 2 * eta[0, 2], 2 * eta[0, 1]])
        s = self.c2 @ v
        s_t = np.array([[s[0], s[5], s[4]], [s[5], s[1], s[3]], [s[4], s[3], s[2]]])
        j = np.linalg.det(f)
        e = 0.5 * v @ s * (a_A**3 / 4) / EV_PER_A3_TO_GPA + 7.0 * np.dot(u_A, u_A)
        return {"energy_eV": float(e), "stress_GPa": f @ s_t @ f.T / j}


def test_third_order_extraction_recovers_the_tersoff_sets_relaxed_constants():
    """The DFT extraction, fed the Tersoff set's stress and energy, returns its relaxed constants (exact
    path: msdem.nonlinear.elastic_constants_fast, held to JAX by tests/properties). At the record's steps
    0.01/0.02 the Richardson value is within 1.5 GPa; the unrelaxed shear route (no path term in C456)
    and the larger step alone are measurably off, so the test can fail."""
    point = TersoffPoint()
    exact = elastic_constants_fast(PAPER_TABLE2, point.a0)
    res = nd.third_order_constants(point, point.a0, steps=[0.01, 0.02], shift_A=0.02)
    for k in (*TOEC_KEYS, "C11", "C12", "C44"):
        assert res["values"][k] == pytest.approx(exact[k], abs=1.5), k
    # the step change is the O(h²) truncation: Richardson removes most of it
    worst_h2 = max(abs(res["per_step"]["0.02"][k] - exact[k]) for k in TOEC_KEYS)
    worst_r = max(abs(res["values"][k] - exact[k]) for k in TOEC_KEYS)
    assert worst_r < worst_h2
    assert abs(res["reference_pressure_GPa"]) < 1e-6
    # Γ: the first-order Kleinman shift, u_x = Γ η4, against msdem.nonlinear's relaxation path
    from msdem.nonlinear import relaxation_path

    assert res["gamma_A"] == pytest.approx(relaxation_path(point.engine, point.a0)[0, 3], rel=2e-3)


def test_linear_law_gives_zero_third_order_constants():
    res = nd.third_order_constants(LinearLaw(), 5.43, steps=[0.01, 0.02], shift_A=0.02)
    for k in TOEC_KEYS:
        assert abs(res["values"][k]) < 1e-8, k
    assert res["values"]["C11"] == pytest.approx(160, abs=1e-8)
    assert res["values"]["C44"] == pytest.approx(80, abs=1e-8) and res["gamma_A"] == 0.0


def test_steps_must_be_h_and_2h():
    from msdem.errors import InputError

    with pytest.raises(InputError, match="nonlinear_references.steps"):
        nd.third_order_constants(LinearLaw(), 5.43, steps=[0.01, 0.03], shift_A=0.02)


def test_second_piola_kirchhoff_of_a_rotated_stretch_is_the_stretchs():
    """S is objective: F and QF give the same S for σ rotated with Q."""
    rng = np.random.default_rng(0)
    f = np.eye(3) + 0.05 * rng.standard_normal((3, 3))
    sig = rng.standard_normal((3, 3))
    sig = sig + sig.T
    q, _ = np.linalg.qr(rng.standard_normal((3, 3)))
    assert np.allclose(nd.second_piola_kirchhoff(f, sig), nd.second_piola_kirchhoff(q @ f, q @ sig @ q.T))


@pytest.mark.parametrize("direction", ["100", "111", "110"])
def test_uniaxial_curves_match_the_exact_relaxed_tersoff_curve(direction):
    """The relaxed curve (a parabola in the symmetry-allowed shift, stress interpolated) against
    msdem.nonlinear.uniaxial_strain_stress (Newton on the exact JAX Hessian) for the same set: within
    0.03 GPa (the parabola's error in the shift at ±10 %; a sixth of the record's 0.2 GPa k-tolerance)."""
    point = TersoffPoint()
    strains = [-0.1, -0.05, 0.05, 0.1]
    res = nd.third_order_constants(point, point.a0, steps=[0.01, 0.02], shift_A=0.02)
    curve = nd.uniaxial_curve(point, point.a0, direction, strains, gamma_A=res["gamma_A"], shift_A=0.02)
    exact = uniaxial_strain_stress(PAPER_TABLE2, [float(c) for c in direction], strains)
    assert np.allclose(curve["sigma_nn_GPa"], exact, atol=0.03)
    if direction != "100":  # unrelaxed, the [111] and [110] curves differ by more than the tolerance
        unrelaxed = uniaxial_strain_stress(PAPER_TABLE2, [float(c) for c in direction], strains, relax=False)
        assert np.max(np.abs(unrelaxed - exact)) > 0.2


@pytest.mark.parametrize("direction", ["100", "111"])
def test_a_curve_follows_its_records_constants_at_small_strain_and_wrong_curves_do_not(direction):
    """curve_against_constants: the relaxed curve of the Tersoff set at ±2.5 % agrees with the third-order model of
    the constants extracted from the same point function (the fourth-order remainder and the parabola's error, a
    few 0.01 GPa) within the record's 0.1 GPa; the unrelaxed [111] curve, the linear law M ε and the opposite
    nonlinearity (M ε minus the third-order part) fail it."""
    point = TersoffPoint()
    toec = nd.third_order_constants(point, point.a0, steps=[0.01, 0.02], shift_A=0.02)
    rec_toec = {"second_order_GPa": {k: toec["values"][k] for k in ("C11", "C12", "C44")},
                "values_GPa": {k: toec["values"][k] for k in TOEC_KEYS}}
    strains = [-0.05, -0.025, 0.025, 0.05]
    curve = nd.uniaxial_curve(point, point.a0, direction, strains, gamma_A=toec["gamma_A"], shift_A=0.02)
    ok = nd.curve_against_constants(rec_toec, direction, curve, tol_GPa=0.1)
    assert ok["ok"] and sorted(ok["points"]) == ["+0.0250", "-0.0250"]
    assert max(abs(r["difference_GPa"]) for r in ok["points"].values()) < 0.05
    c2 = rec_toec["second_order_GPa"]
    m = uniaxial_modulus(c2["C11"], c2["C12"], c2["C44"], [float(c) for c in direction])
    linear = {"strain": strains, "sigma_nn_GPa": [m * e for e in strains]}
    opposite = {"strain": strains, "sigma_nn_GPa": [2 * m * e - s for e, s in zip(strains, curve["sigma_nn_GPa"])]}
    wrong = [linear, opposite]
    if direction == "111":
        wrong.append({"strain": strains, "sigma_nn_GPa": list(uniaxial_strain_stress(
            PAPER_TABLE2, [1.0, 1.0, 1.0], strains, relax=False))})
    for bad in wrong:
        assert not nd.curve_against_constants(rec_toec, direction, bad, tol_GPa=0.1)["ok"]


def test_a_broken_symmetry_point_is_named_and_not_scored(tmp_path):
    """The Tersoff model's [111] curve keeps the strained crystal's symmetry (σ = P·σ·Pᵀ for the cube operations
    that fix n: spread at rounding); a point whose SCF broke it (σ_yy moved by 0.3 GPa, as a second-order SCF did at
    [111] −5 %) is named by the record (`asymmetric_strains`) and left out of the scored curve (`_record_curve`)."""
    from msdem.nonlinear import _record_curve

    class Broken(TersoffPoint):
        def __call__(self, a_A, f, u_A, label):
            out = super().__call__(a_A, f, u_A, label)
            if "eps=-0.0500" in label:
                out["stress_GPa"] = out["stress_GPa"] + np.diag([0.0, 0.3, 0.0])
            return out

    strains = [-0.05, 0.05]
    for point, bad in ((TersoffPoint(), []), (Broken(), [-0.05])):
        res = nd.third_order_constants(point, point.a0, steps=[0.01, 0.02], shift_A=0.02)
        curve = nd.uniaxial_curve(point, point.a0, "111", strains, gamma_A=res["gamma_A"], shift_A=0.02)
        spread = dict(zip(curve["strain"], curve["symmetry_spread_GPa"]))
        assert spread[0.05] < 1e-9 and (spread[-0.05] > 0.2) == bool(bad)
        rec = {"main": curve, "asymmetric_strains": [e for e, v in spread.items() if v > nd.SYMMETRY_TOL_GPA]}
        assert rec["asymmetric_strains"] == bad
        scored = _record_curve(rec)
        assert scored["strain"] == [e for e in strains if e not in bad] and scored["asymmetric_strains"] == bad


def _run(tmp_path, k_error, parts=("toec", "eos", "100"), fine_n_k=None, **kw):
    def runner(setting, n_k, cache_dir, conv_tol_grad):
        return TersoffPoint(n_k=n_k, k_error=k_error)

    a0 = equilibrium_lattice_constant(PAPER_TABLE2)
    kw = {"strains": {"100": [-0.05, 0.05]}, "check_strains": {"100": [0.05]}, "runner": runner, **kw}
    return nd.nonlinear_references(SETTING, tmp_path, tmp_path / "r.json", n_k=6, conv_tol_grad=1e-6,
                                   steps=[0.01, 0.02], shift_A=0.02, n_volumes=5, max_volume_strain=0.06,
                                   a_guess_A=a0 * 1.002, bulk_guess_GPa=100.0, p_tol_GPa=1e-4, parts=parts,
                                   k_tol_GPa=10.0, k_tol_B_prime=0.1, k_tol_curve_GPa=0.2, fine_n_k=fine_n_k, **kw)


def test_record_k_check_passes_and_fails_on_the_model(tmp_path):
    """The k-check compares the n-mesh with the (n − 2)-mesh at the same geometries: a model whose error is
    (k_error/n²)·tr(η)² in the stress changes C111 by k_error·2·(1/36 − 1/16) and fails at a large error."""
    ok = _run(tmp_path, 0.0)
    sv = ok["stress_validation"]["energy_difference"]
    assert abs(sv["analytic_minus_corrected_difference_GPa"]) < 2e-3  # the Tersoff stress is its energy's derivative
    assert ok["k_converged"] and ok["done"] == ["reference", "toec_h2", "stress_energy_check", "toec_k_check", "toec",
                                                 "stress_validation", "eos", "uniaxial_100"]
    a0 = equilibrium_lattice_constant(PAPER_TABLE2)
    assert ok["reference"]["a0_A"] == pytest.approx(a0, abs=1e-5)
    assert ok["eos"]["main"]["pressure_fit"]["a0_A"] == pytest.approx(a0, abs=2e-4)
    exact = elastic_constants_fast(PAPER_TABLE2, a0)
    for k in TOEC_KEYS:
        assert ok["toec"]["values_GPa"][k] == pytest.approx(exact[k], abs=2.0)
    assert ok["toec"]["B_prime_identity"] == pytest.approx(exact["B_prime"], abs=0.02)
    assert ok["B_prime"]["pressure_fit"] == pytest.approx(exact["B_prime"], abs=0.1)
    bad = _run(tmp_path, 2000.0)
    expected = 2000.0 * 2 * (1 / 36 - 1 / 16)  # ∂²(tr η)²/∂η1² = 2
    assert bad["toec"]["k_change_GPa"]["C111"] == pytest.approx(expected, abs=0.5)
    assert not bad["k_ok_toec"] and not bad["k_converged"]


def test_the_finer_mesh_decides_the_toec_k_check(tmp_path):
    """With kmesh_fine = 8 the constants at h2 are also computed on the 8-mesh at the same a*: their change
    from the 6-mesh (the model's k_error·2·(1/64 − 1/36) in C111) is the check, so an error that fails
    6 against 4 (−10.4 GPa) passes 8 against 6 (−7.3), and a larger one fails both."""
    rec = _run(tmp_path, 300.0, parts=("toec",), fine_n_k=8)
    assert rec["done"][-1] == "toec_k_check_fine" and "eos" not in rec["done"]
    assert rec["toec"]["k_change_GPa"]["C111"] == pytest.approx(300.0 * 2 * (1 / 36 - 1 / 16), abs=0.1)
    assert rec["toec"]["k_change_fine_GPa"]["C111"] == pytest.approx(300.0 * 2 * (1 / 64 - 1 / 36), abs=0.1)
    assert rec["k_ok_toec"] and rec["settings"]["kmesh_fine"] == [8, 8, 8]
    assert rec["cost"]["k8"]["scf_used"] == 10  # the reference, the shift, 8 strains at h2
    bad = _run(tmp_path, 600.0, parts=("toec",), fine_n_k=8)
    assert not bad["k_ok_toec"] and not bad["k_converged"]
    from msdem.errors import InputError

    with pytest.raises(InputError, match="kmesh_fine: 6: expected above kmesh"):
        _run(tmp_path, 0.0, parts=("toec",), fine_n_k=6)


def test_the_constants_can_have_their_own_meshes(tmp_path):
    """toec_n_k = 8, toec_fine_n_k = 10 beside the curves' 6 (check 4, fine 8): the constants come from the 8-mesh
    (the model's k error in C111, k_error·2/n², at n = 8), checked against 6 and decided by 10; the reference a*
    and the curves stay on 6, and the [111] curve, whose 4-mesh has no constants now, starts from that mesh's own
    Γ: its values are those of the run with every part on 6, to the bit. Each mesh is one point function."""
    kw = dict(parts=("toec", "100", "111"), strains={"100": [0.05], "111": [-0.05, 0.05]},
              check_strains={"100": [0.05], "111": [0.05]}, fine_n_k=8)
    made = []

    def runner(setting, n_k, cache_dir, conv_tol_grad):
        made.append(n_k)
        return TersoffPoint(n_k=n_k, k_error=300.0)

    rec = _run(tmp_path, 300.0, toec_n_k=8, toec_fine_n_k=10, **{**kw, "runner": runner})
    same = _run(tmp_path, 300.0, **kw)
    exact = elastic_constants_fast(PAPER_TABLE2, rec["reference"]["a0_A"])["C111"]
    assert rec["toec"]["values_GPa"]["C111"] == pytest.approx(exact + 300.0 * 2 / 64, abs=1.0)
    assert rec["toec"]["k_change_GPa"]["C111"] == pytest.approx(300.0 * 2 * (1 / 64 - 1 / 36), abs=0.1)
    assert rec["toec"]["k_change_fine_GPa"]["C111"] == pytest.approx(300.0 * 2 * (1 / 100 - 1 / 64), abs=0.1)
    assert rec["settings"]["toec_kmesh"] == [8] * 3 and rec["settings"]["toec_kmesh_fine"] == [10] * 3
    assert rec["settings"]["kmesh"] == [6] * 3 and "toec_kmesh" not in same["settings"]
    assert rec["reference"] == same["reference"]
    for d in ("100", "111"):
        assert json.dumps(rec[f"uniaxial_{d}"], sort_keys=True) == json.dumps(same[f"uniaxial_{d}"], sort_keys=True)
    assert sorted(made) == [4, 6, 8, 10]  # one point function per mesh
    assert rec["cost"]["k10"]["scf_used"] == 10  # the reference, the shift, 8 strains at h2
    assert rec["cost"]["k4"]["scf_used"] == same["cost"]["k4"]["scf_used"] - 8  # no constants there: Γ's 2 SCFs kept
    from msdem.errors import InputError

    with pytest.raises(InputError, match="toec_kmesh_fine: 8: expected above the constants' mesh"):
        _run(tmp_path, 0.0, toec_n_k=8, **kw)


def test_the_finer_meshs_relaxed_curve_starts_from_the_main_meshs_shifts(tmp_path):
    """On the finer mesh each [111] check strain's parabola is centred on the main mesh's relaxed shift (three SCFs,
    no recentring), where the mesh's own extrapolation would start elsewhere."""
    made = {}

    def runner(setting, n_k, cache_dir, conv_tol_grad):
        made[n_k] = TersoffPoint(n_k=n_k, k_error=300.0)
        return made[n_k]

    rec = _run(tmp_path, 300.0, parts=("toec", "111"), fine_n_k=8, runner=runner,
               strains={"111": [-0.1, -0.05, 0.05, 0.1]}, check_strains={"111": [-0.1, 0.1]})
    main, fine = rec["uniaxial_111"]["main"], rec["uniaxial_111"]["fine"]
    assert fine["n_points"] == [3, 3]
    for e in (-0.1, 0.1):
        t_main = float(np.dot(main["u_A"][main["strain"].index(e)], np.ones(3) / np.sqrt(3.0)))
        assert f"uniaxial 111 eps={e:+.4f} t={t_main:+.5f}" in made[8].labels


def test_a_smeared_curve_records_the_occupations_entropy_at_its_relaxed_points():
    """A point function that returns the occupations' entropy (a smeared StressRunner): the curve keeps S at each
    strain, interpolated to the relaxed shift as the stress is (exact for S quadratic in the shift); an
    insulating one (no entropy) records none."""
    class Smeared(TersoffPoint):
        def __call__(self, a_A, f, u_A, label):
            t = float(np.dot(u_A, np.ones(3) / np.sqrt(3.0)))
            return {**super().__call__(a_A, f, u_A, label), "entropy": 1e-3 + 2.0 * t * t}

    point = Smeared()
    toec = nd.third_order_constants(point, point.a0, steps=[0.01, 0.02], shift_A=0.02)
    c = nd.uniaxial_curve(point, point.a0, "111", [-0.05, 0.05], gamma_A=toec["gamma_A"], shift_A=0.02)
    t = [float(np.dot(u, np.ones(3) / np.sqrt(3.0))) for u in c["u_A"]]
    assert c["entropy_kB"] == pytest.approx([1e-3 + 2.0 * x * x for x in t], rel=1e-9)
    assert "entropy_kB" not in nd.uniaxial_curve(TersoffPoint(), point.a0, "111", [0.05], gamma_A=toec["gamma_A"],
                                                shift_A=0.02)


def test_the_finer_mesh_decides_the_curves_k_check(tmp_path):
    """With kmesh_fine = 8 the [100] curve is also computed on the 8-mesh at its check strains: the model's
    error k_error·(tr η)²/n² changes σ_xx at +5 % by k_error·(tr η)²·(1/36 − 1/16) from 6 to 4 (−0.365 GPa at
    4000: fails the 0.2 GPa tolerance) and by k_error·(tr η)²·(1/64 − 1/36) from 8 to 6 (−0.128: passes),
    which decides; twice the error fails both."""
    tr2 = (0.05 + 0.05**2 / 2) ** 2
    rec = _run(tmp_path, 4000.0, parts=("100",), fine_n_k=8)
    u = rec["uniaxial_100"]
    assert u["k_change_GPa"]["+0.0500"] == pytest.approx(4000.0 * tr2 * (1 / 36 - 1 / 16), abs=1e-9)
    assert u["k_change_fine_GPa"]["+0.0500"] == pytest.approx(4000.0 * tr2 * (1 / 64 - 1 / 36), abs=1e-9)
    assert rec["k_ok_uniaxial_100"] and rec["done"][-2:] == ["uniaxial_100", "uniaxial_100_k_check_fine"]
    assert rec["cost"]["k8"]["scf_used"] == 1 and not rec["left"]
    bad = _run(tmp_path, 8000.0, parts=("100",), fine_n_k=8)
    assert not bad["k_ok_uniaxial_100"] and not bad["k_converged"]


def test_a_smeared_curve_runs_on_its_own_setting_and_the_rest_stays_insulating(tmp_path):
    """curve_smearing_Ha {"111": σ}: every point of the [111] curve (main, check and fine meshes) comes from
    point functions made with the setting plus smearing_Ha = σ, every other point from the insulating setting;
    the record names the curve's occupations and costs the smeared meshes apart. A negative σ is refused."""
    from msdem.errors import InputError

    made = []

    def runner(setting, n_k, cache_dir, conv_tol_grad):
        point = TersoffPoint(n_k=n_k)
        made.append((setting.get("smearing_Ha"), n_k, point))
        return point

    a0 = equilibrium_lattice_constant(PAPER_TABLE2)
    kw = dict(n_k=6, conv_tol_grad=1e-6, steps=[0.01, 0.02], shift_A=0.02, n_volumes=5, max_volume_strain=0.06,
              a_guess_A=a0 * 1.002, bulk_guess_GPa=100.0, p_tol_GPa=1e-4,
              strains={"100": [0.05], "111": [-0.05, 0.05]}, parts=("toec", "100", "111"),
              check_strains={"100": [0.05], "111": [0.05]}, k_tol_GPa=10.0, k_tol_B_prime=0.1, k_tol_curve_GPa=0.2,
              fine_n_k=8, runner=runner)
    rec = nd.nonlinear_references(SETTING, tmp_path, tmp_path / "r.json", curve_smearing_Ha={"111": 0.002}, **kw)
    smeared = [(n, p) for s, n, p in made if s == 0.002 and n != 3]  # 3³: the smearing's own validation
    assert sorted(n for n, _ in smeared) == [4, 6, 8]
    assert all(lab.startswith("uniaxial 111") for _, p in smeared for lab in p.labels) and all(p.labels for _, p in smeared)
    assert not any(lab.startswith("uniaxial 111") for s, _, p in made if s is None for lab in p.labels)
    assert rec["settings"]["curve_occupations"] == {"111": "Fermi–Dirac smearing, σ = 0.002 Ha (the Mermin free "
                                                            "energy and its analytic stress)"}
    assert rec["cost"]["smeared_0.002_Ha"]["scf_used"] == sum(len(p.used) for _, p in smeared)
    assert rec["done"][-2:] == ["uniaxial_111_k_check_fine", "toec_k_check_fine"]  # the costliest SCFs last
    assert "smearing_validation" in rec["done"]
    # the model's stress is its energy's derivative and unchanged by "smearing": the validation passes
    sv = rec["stress_validation"]["smearing"]["0.002"]
    assert sv["ok"] and sv["gapped"]["difference_GPa"] == 0.0 and abs(sv["closed"]["difference_GPa"]) < 1e-4  # Richardson: 3e-7

    class Offset(TersoffPoint):  # a "smeared" stress that is not its energy's derivative: 0.1 GPa off
        def __call__(self, a_A, f, u_A, label):
            out = super().__call__(a_A, f, u_A, label)
            return {**out, "stress_GPa": out["stress_GPa"] + 0.1 * np.eye(3)}

    def offset_runner(setting, n_k, cache_dir, conv_tol_grad):
        return Offset(n_k=n_k) if setting.get("smearing_Ha") else TersoffPoint(n_k=n_k)

    bad = nd.nonlinear_references(SETTING, tmp_path, tmp_path / "r3.json", curve_smearing_Ha={"111": 0.002},
                                  **{**kw, "runner": offset_runner, "parts": ("toec", "111"), "fine_n_k": None})
    sv = bad["stress_validation"]["smearing"]["0.002"]
    assert not sv["ok"] and sv["gapped"]["difference_GPa"] == pytest.approx(0.1)
    assert sv["closed"]["difference_GPa"] == pytest.approx(0.1, abs=0.01)
    with pytest.raises(InputError, match="curve_smearing_Ha"):
        nd.nonlinear_references(SETTING, tmp_path, tmp_path / "r2.json", curve_smearing_Ha={"111": -1.0}, **kw)


def test_a_rerun_reproduces_the_record_from_the_stress_runners_cache(tmp_path, monkeypatch):
    """StressRunner with the SCF replaced by the Tersoff model: the second run computes nothing and writes
    the same record (every value but the run's own wall time)."""
    model = TersoffPoint()
    calls = []

    def fake_scf(self, cell_A, pos_A, label, full_mesh=False):  # the IBZ and full-mesh SCFs alike
        calls.append(label)
        e, _, virial = model.engine.compute(np.asarray(pos_A), np.asarray(cell_A))
        return {"label": label, "energy_eV": float(e),
                "stress_GPa": (virial / abs(np.linalg.det(cell_A)) * EV_PER_A3_TO_GPA).tolist(),
                "wall_s": 2.0, "cpu_s": 1.5, "cell_A": np.asarray(cell_A).tolist(), "positions_A": np.asarray(pos_A).tolist()}

    monkeypatch.setattr(nd.StressRunner, "_scf", fake_scf)
    kw = dict(n_k=4, conv_tol_grad=1e-6, steps=[0.01, 0.02], shift_A=0.02, n_volumes=5, max_volume_strain=0.06,
              a_guess_A=model.a0, bulk_guess_GPa=100.0, p_tol_GPa=1e-4, strains={"100": [0.05]}, parts=("toec", "eos", "100"),
              check_strains={"100": [0.05]}, k_tol_GPa=10.0, k_tol_B_prime=0.1, k_tol_curve_GPa=0.2)
    first = nd.nonlinear_references(SETTING, tmp_path / "cache", tmp_path / "a.json", **kw)
    n_first = len(calls)
    assert n_first == first["cost"]["scf_computed_this_run"] == first["cost"]["scf_used"]
    second = nd.nonlinear_references(SETTING, tmp_path / "cache", tmp_path / "b.json", **kw)
    assert len(calls) == n_first and second["cost"]["scf_computed_this_run"] == 0
    for rec in (first, second):
        rec["cost"].pop("wall_s_this_run")
        for mesh in ("k4", "k2", "validation_k3"):
            rec["cost"][mesh].pop("scf_computed_this_run")
            rec["cost"][mesh].pop("cpu_s_this_run")
        rec["cost"].pop("scf_computed_this_run")
        rec["cost"].pop("cpu_s_this_run")
    assert json.dumps(first, sort_keys=True) == json.dumps(second, sort_keys=True)
    assert first["cost"]["scf_used_cpu_s"] == pytest.approx(1.5 * n_first)


def test_a_cache_only_run_writes_what_the_cache_holds_and_names_the_first_point_it_lacks(tmp_path, monkeypatch):
    """StressRunner(cache_only=True) serves the cached SCFs and raises CacheMiss (mesh, label, cache file) for a
    point the cache lacks, without running PySCF: the record written so far holds every part before it."""
    model = TersoffPoint()
    calls = []

    def fake_scf(self, cell_A, pos_A, label, full_mesh=False):
        calls.append(label)
        e, _, virial = model.engine.compute(np.asarray(pos_A), np.asarray(cell_A))
        return {"label": label, "energy_eV": float(e), "wall_s": 2.0, "cpu_s": 1.5,
                "stress_GPa": (virial / abs(np.linalg.det(cell_A)) * EV_PER_A3_TO_GPA).tolist()}

    monkeypatch.setattr(nd.StressRunner, "_scf", fake_scf)
    kw = dict(n_k=4, conv_tol_grad=1e-6, steps=[0.01, 0.02], shift_A=0.02, n_volumes=5, max_volume_strain=0.06,
              a_guess_A=model.a0, bulk_guess_GPa=100.0, p_tol_GPa=1e-4, strains={"100": [0.05]},
              parts=("toec", "100"), check_strains={"100": [0.05]}, k_tol_GPa=10.0, k_tol_B_prime=0.1,
              k_tol_curve_GPa=0.2)
    first = nd.nonlinear_references(SETTING, tmp_path / "cache", tmp_path / "a.json", **kw)
    n_first = len(calls)
    cached = lambda s, n, c, g: nd.StressRunner(s, n, c, g, cache_only=True)  # noqa: E731
    again = nd.nonlinear_references(SETTING, tmp_path / "cache", tmp_path / "b.json", runner=cached, **kw)
    assert len(calls) == n_first and again["uniaxial_100"] == first["uniaxial_100"]
    with pytest.raises(nd.CacheMiss, match=r"k4 uniaxial 100 eps=\+0.0750 .* is not in .*nonlinear_k4_"):
        nd.nonlinear_references(SETTING, tmp_path / "cache", tmp_path / "c.json", runner=cached,
                                **{**kw, "strains": {"100": [0.05, 0.075]}})
    assert len(calls) == n_first
    partial = json.loads((tmp_path / "c.json").read_text())
    assert partial["done"][-1] == "stress_validation" and partial["left"] == ["uniaxial_100"]


def _dft_record(tmp_path, constants):
    rec = {"toec": {"values_GPa": constants, "second_order_GPa": {"C11": 157.0, "C12": 60.0, "C44": 76.0}},
           "B_prime": {"value": 4.1}, "k_converged": True,
           "settings": {"xc": "lda,vwn", "basis": "gth-dzvp", "pseudo": "gth-pade", "kmesh": [4, 4, 4]}}
    path = tmp_path / "dft.json"
    path.write_text(json.dumps(rec))
    import yaml

    exp = yaml.safe_load(open("config/reference/silicon_nonlinear_experiment.yaml"))
    exp["dft_record"] = str(path)
    ypath = tmp_path / "ref.yaml"
    ypath.write_text(yaml.safe_dump(exp))
    return ypath


def test_a_dft_record_beside_experiment_turns_a_double_sign_contradiction_into_its_own_reason(tmp_path):
    """With the reference's dft_record, a constant of the opposite sign to both DFT and experiment (beyond
    the 60 GPa tolerance from each) says BOTH_REFERENCES (the screen's rejection); one that only experiment
    contradicts keeps the experiment-only reason (a warning)."""
    from msdem.nonlinear import BOTH_REFERENCES, load_nonlinear_reference, nonlinear_verdict

    dft = {"C111": -700.0, "C112": -420.0, "C123": -50.0, "C144": 80.0, "C155": -290.0, "C456": -60.0}
    ref = load_nonlinear_reference(_dft_record(tmp_path, dft))
    assert ref["dft"]["constants_GPa"] == dft and ref["dft"]["B_prime"] == 4.1
    props = {"beta_100": 2.0, "C111": -800.0, "C112": -450.0, "C123": -60.0, "C144": -100.0, "C155": -300.0,
             "C456": +70.0}
    reasons = nonlinear_verdict(props, ref)
    assert len(reasons) == 2
    assert BOTH_REFERENCES in reasons[0] and reasons[0].startswith("C144")  # -100 against +80 and +12
    assert BOTH_REFERENCES in reasons[1] and reasons[1].startswith("C456")
    props["C144"] = -60.0  # 72 GPa from +12 (experiment contradicts), but within 140 of +80? no: both again
    dft["C144"] = -20.0  # DFT now agrees with the set's sign: experiment alone contradicts it
    ref = load_nonlinear_reference(_dft_record(tmp_path, dft))
    reasons = nonlinear_verdict(props, ref)
    assert [BOTH_REFERENCES in r for r in reasons] == [False, True]
    assert nonlinear_verdict({**props, "C144": 10.0, "C456": -60.0}, ref) == []


def test_a_broken_dft_record_is_one_line_naming_the_file(tmp_path):
    from msdem.errors import InputError
    from msdem.nonlinear import load_nonlinear_reference

    ypath = _dft_record(tmp_path, {"C111": -700.0})
    with pytest.raises(InputError, match="dft.json: not a DFT nonlinear record"):
        load_nonlinear_reference(ypath)


def test_a_record_replays_from_its_own_points(tmp_path, monkeypatch):
    """A record keeps every SCF it rests on (energy, stress, by geometry key); replaying the workflow from
    those points (nonlinear_dft.RecordReplay) writes the same record, value for value."""
    model = TersoffPoint()

    def fake_scf(self, cell_A, pos_A, label, full_mesh=False):  # the IBZ and full-mesh SCFs alike
        e, _, virial = model.engine.compute(np.asarray(pos_A), np.asarray(cell_A))
        return {"label": label, "energy_eV": float(e), "cycles": 3,
                "stress_GPa": (virial / abs(np.linalg.det(cell_A)) * EV_PER_A3_TO_GPA).tolist(),
                "wall_s": 2.0, "cpu_s": 1.5}

    monkeypatch.setattr(nd.StressRunner, "_scf", fake_scf)
    kw = dict(n_k=4, conv_tol_grad=1e-6, steps=[0.01, 0.02], shift_A=0.02, n_volumes=5, max_volume_strain=0.06,
              a_guess_A=model.a0 * 1.001, bulk_guess_GPa=100.0, p_tol_GPa=1e-4, strains={"100": [0.05]},
              parts=("toec", "eos", "100"), check_strains={"100": [0.05]}, k_tol_GPa=10.0, k_tol_B_prime=0.1,
              k_tol_curve_GPa=0.2)
    first = nd.nonlinear_references(SETTING, tmp_path / "cache", tmp_path / "a.json", **kw)
    record = json.loads((tmp_path / "a.json").read_text())
    again = nd.nonlinear_references(SETTING, tmp_path / "none", tmp_path / "b.json",
                                    runner=lambda s, n, c, g: nd.RecordReplay(record, n), **kw)
    for part in ("reference", "toec", "stress_validation", "eos", "uniaxial_100", "B_prime"):
        assert json.dumps(again[part], sort_keys=True) == json.dumps(first[part], sort_keys=True), part
    assert again["cost"]["scf_used"] == first["cost"]["scf_used"]


@pytest.mark.skipif(not RECORD.exists(), reason="no committed DFT nonlinear record")
def test_committed_record_replays_from_its_points_at_the_default_settings(tmp_path):
    """The committed record (`msdem nonlinear-references --config config/dft.yaml`, rule nonlinear_references)
    is at the targets.pyscf setting and the schema's nonlinear_references defaults (so the rule reproduces it
    from the SCF cache), replays value for value from the SCF points it keeps, and its k flags follow from its
    numbers and tolerances."""
    from msdem.config import load_config, schema_default

    rec = json.loads(RECORD.read_text())
    st = rec["settings"]
    pyscf = load_config("config/dft.yaml")["targets"]["pyscf"]
    assert (st["xc"], st["basis"], st["pseudo"], st["ke_cutoff_Ha"], st["conv_tol_Ha"]) == \
        (pyscf["xc"], pyscf["basis"], pyscf["pseudo"], pyscf["ecut"], pyscf["conv_tol"])
    n = "nonlinear_references"
    assert st["kmesh"] == [schema_default(f"{n}.kmesh")] * 3 and st["steps"] == schema_default(f"{n}.steps")
    for key, name in (("shift_A", "shift_A"), ("conv_tol_grad", "conv_tol_grad"), ("a_guess_A", "a_guess_A"),
                      ("p_tol_GPa", "p_tol_GPa"), ("k_tol_GPa", "k_tol_GPa")):
        assert st[key] == schema_default(f"{n}.{name}"), key
    n_k = st["kmesh"][0]
    kw = dict(n_k=n_k, conv_tol_grad=st["conv_tol_grad"], steps=st["steps"], shift_A=st["shift_A"],
              n_volumes=st["n_volumes"], max_volume_strain=st["max_volume_strain"], a_guess_A=st["a_guess_A"],
              bulk_guess_GPa=st["bulk_guess_GPa"], p_tol_GPa=st["p_tol_GPa"], strains=st["strains"],
              parts=("toec", "eos", "100", "111", "110"), check_strains=st["check_strains"], k_tol_GPa=st["k_tol_GPa"],
              k_tol_B_prime=st["k_tol_B_prime"], k_tol_curve_GPa=st["k_tol_curve_GPa"],
              fine_n_k=st.get("kmesh_fine", [None])[0], toec_n_k=st.get("toec_kmesh", [None])[0],
              toec_fine_n_k=st.get("toec_kmesh_fine", [None])[0], curve_smearing_Ha=st.get("curve_smearing_Ha"))
    out = tmp_path / "replay.json"
    try:
        nd.nonlinear_references(SETTING, tmp_path, out, runner=lambda s, k, c, g: nd.RecordReplay(
            rec, k, s.get("smearing_Ha", 0.0)), **kw)
    except KeyError:
        pass  # the first point of a part the record has not reached
    again = json.loads(out.read_text())
    assert again["done"] == rec["done"]
    for part in ("reference", "toec", "eos", "B_prime", "uniaxial_100", "uniaxial_111", "uniaxial_110"):
        if part in rec and part in again:  # what the record holds (a later version may add checks beside)
            kept = {k: v for k, v in again[part].items() if k in rec[part]} if isinstance(rec[part], dict) else again[part]
            assert json.dumps(kept, sort_keys=True) == json.dumps(rec[part], sort_keys=True), part
    if "stress_validation" in rec:
        assert again["stress_validation"]["energy_difference"] == rec["stress_validation"]["energy_difference"]
    deciding = "k_change_fine_GPa" if "k_change_fine_GPa" in rec.get("toec", {}) else "k_change_GPa"
    if deciding in rec.get("toec", {}):
        assert rec["k_ok_toec"] == all(abs(v) <= st["k_tol_GPa"] for v in rec["toec"][deciding].values())
    assert rec["k_converged"] == all(v for k, v in rec.items() if k.startswith("k_ok_"))
    sv = rec.get("stress_validation", {})
    validations = [sv.get("time_reversal_vs_full_mesh", {}).get("points", {}),
                   *(pts for check in sv.get("smearing", {}).values() for pts in check["points"].values())]
    assert rec["cost"]["scf_used"] == sum(len(p) for p in [*rec["points"].values(), *validations])
    for sig, check in sv.get("smearing", {}).items():  # each width's check, replayed from its own points
        again_check = nd.validate_smearing(nd.RecordReplay(rec, check["kmesh"][0]),
                                           nd.RecordReplay(rec, check["kmesh"][0], float(sig)),
                                           rec["reference"]["a0_A"], tol_GPa=check["tol_GPa"])
        assert json.dumps(again_check, sort_keys=True) == json.dumps(check, sort_keys=True)
    assert abs(rec["reference"]["pressure_GPa"]) <= st["p_tol_GPa"]


def test_the_committed_scf_cache_holds_the_records_own_points():
    """config/reference/pyscf_cache (rule nonlinear_references' cache, committed so that a fresh clone resumes):
    every point of the committed record is in the cache of its mesh with the same energy, stress and cost, under
    the header the StressRunner of config/dft.yaml's setting writes (else a resumed run would start afresh)."""
    import hashlib

    from msdem.targets.nonlinear_dft import CACHE_FORMAT

    rec = json.loads(open("config/reference/silicon_nonlinear_pyscf.json").read())
    val = rec["stress_validation"]["time_reversal_vs_full_mesh"]
    meshes = {**rec["points"]}
    meshes.setdefault(f"k{val['kmesh'][0]}", {}).update(val["points"])
    for sig, check in rec["stress_validation"].get("smearing", {}).items():  # the smearing's 3³ check, both settings
        n = check["kmesh"][0]
        meshes.setdefault(f"k{n}", {}).update(check["points"]["insulating"])
        meshes.setdefault(f"k{n}_smeared_{float(sig):g}_Ha", {}).update(check["points"]["smeared"])
    files = {}
    for path in sorted(Path("config/reference/pyscf_cache").glob("nonlinear_k*.json")):
        data = json.loads(path.read_text())
        head = data["header"]
        assert head["format"] == CACHE_FORMAT and head["xc"] == rec["settings"]["xc"]
        assert head["ke_cutoff_Ha"] == rec["settings"]["ke_cutoff_Ha"] and head["conv_tol"] == rec["settings"]["conv_tol_Ha"]
        digest = hashlib.sha256(json.dumps(head, sort_keys=True).encode()).hexdigest()[:10]
        assert path.name == f"nonlinear_k{head['kmesh'][0]}_{digest}.json"
        name = f"k{head['kmesh'][0]}"
        if "occupations" in head:  # a smeared setting's own file (curve_smearing_Ha), beside the insulating one
            assert head["occupations"]["smearing"] == "fermi" and head["occupations"]["sigma_Ha"] > 0
            name += f"_smeared_{head['occupations']['sigma_Ha']:g}_Ha"
        assert name not in files, path  # one file per mesh and setting
        files[name] = data["entries"]
    assert set(meshes) <= set(files)
    for mesh, points in meshes.items():
        for key, e in points.items():
            c = files[mesh][key]
            assert (c["energy_eV"], c["stress_GPa"], c["wall_s"], c["cpu_s"]) == (
                e["energy_eV"], e["stress_GPa"], e["wall_s"], e["cpu_s"]), (mesh, key)


def test_the_command_line_cache_only_run_names_the_first_missing_point(tmp_path, capsys):
    """`msdem nonlinear-references --cache-only` on an empty cache runs no SCF: exit 0, one line naming the first
    point (the reference on the main mesh) and the cache file, and no record claimed (an older file of the output's
    name is not this run's)."""
    from msdem.cli import main

    out = tmp_path / "r.json"
    out.write_text(json.dumps({"done": ["reference", "toec"]}))  # stale: older than the run
    os.utime(out, (1.0, 1.0))
    rc = main(["nonlinear-references", "--config", "config/dft.yaml", "--cache", str(tmp_path / "cache"),
               "--output", str(out), "--cache-only"])
    line = capsys.readouterr().out.strip().splitlines()[-1]
    assert rc == 0 and "the first point the cache lacks, k6 reference" in line
    assert "nonlinear_k6_" in line and "holds nothing" in line


def test_a_finer_mesh_check_the_cache_lacks_leaves_the_later_ones(tmp_path):
    """Cache-only: where the [100] curve's finer-mesh points are missing (CacheMiss), the [111] curve's finer
    check and the constants' still run and are recorded; the [100] check stays in `left` and the first miss is
    raised once the record is written. A miss in a main part (the constants) stops the run there."""
    a0 = equilibrium_lattice_constant(PAPER_TABLE2)

    class Missing(TersoffPoint):
        def __call__(self, a_A, f, u_A, label):
            if self.n_k == 8 and label.startswith("uniaxial 100"):
                raise nd.CacheMiss(f"k8 {label}")
            return super().__call__(a_A, f, u_A, label)

    kw = dict(n_k=6, conv_tol_grad=1e-6, steps=[0.01, 0.02], shift_A=0.02, n_volumes=5, max_volume_strain=0.06,
              a_guess_A=a0 * 1.002, bulk_guess_GPa=100.0, p_tol_GPa=1e-4, strains={"100": [0.05], "111": [0.05]},
              parts=("toec", "100", "111"), check_strains={"100": [0.05], "111": [0.05]}, k_tol_GPa=10.0,
              k_tol_B_prime=0.1, k_tol_curve_GPa=0.2, fine_n_k=8, runner=lambda s, n, c, g: Missing(n_k=n))
    with pytest.raises(nd.CacheMiss, match="k8 uniaxial 100"):
        nd.nonlinear_references(SETTING, tmp_path, tmp_path / "r.json", **kw)
    rec = json.loads((tmp_path / "r.json").read_text())
    assert rec["done"][-2:] == ["uniaxial_111_k_check_fine", "toec_k_check_fine"]
    assert rec["left"] == ["uniaxial_100_k_check_fine"] and "fine" not in rec["uniaxial_100"]
    assert "k_change_fine_GPa" in rec["toec"] and "fine" in rec["uniaxial_111"]

    class MissingToec(TersoffPoint):
        def __call__(self, a_A, f, u_A, label):
            if self.n_k == 6 and label.startswith("toec eta23"):
                raise nd.CacheMiss(f"k6 {label}")
            return super().__call__(a_A, f, u_A, label)

    with pytest.raises(nd.CacheMiss, match="k6 toec eta23"):
        nd.nonlinear_references(SETTING, tmp_path, tmp_path / "s.json",
                                **{**kw, "runner": lambda s, n, c, g: MissingToec(n_k=n)})
    assert "uniaxial_100" not in json.loads((tmp_path / "s.json").read_text())["done"]
