"""Third-order elasticity, B′ and uniaxial-strain curves (msdem.nonlinear) against LAMMPS.

The reference: LAMMPS `pair_style tersoff` on the 8-atom cubic cell deformed by F (FᵀF = I + 2η),
atoms relaxed by CG at fixed cell (`minimize 0.0 1e-10`, lammps_runner.lammps_relaxed_stress), the
Cauchy stress mapped to the second Piola–Kirchhoff S = J F⁻¹ σ F⁻ᵀ and differentiated twice in the
Voigt strain by central differences, Richardson-extrapolated from steps 0.02 and 0.01 (the remaining
truncation error is O(h⁴): ~0.05 GPa here), so C_ijk = ∂²S_i/∂v_j∂v_k. Four published sets.
"""

import numpy as np
import pytest

from conftest import SETS
from msdem import nonlinear as nl
from msdem.crystal import diamond_cell
from msdem.lammps_runner import lammps_relaxed_stress, potentials_dir
from msdem.properties import equilibrium_lattice_constant
from msdem.tersoff import TersoffParams

PUBLISHED = {"paper_table2": SETS["paper_table2"], "Si_C": SETS["Si_C"], "lammps_Si": SETS["lammps_Si"],
             "Erhart_Albe": TersoffParams.from_lammps(potentials_dir() / "SiC_Erhart-Albe.tersoff", "Si")}


def lammps_pk2_voigt(params, a0, v):
    """Relaxed second Piola–Kirchhoff stress (GPa, Voigt) of the 8-atom cell at Voigt strain v (LAMMPS)."""
    f = nl.stretch_of_strain(nl.strain_tensor(np.asarray(v, float)))
    pos, cell = diamond_cell(a0, 1, deformation=f)
    _, sigma = lammps_relaxed_stress(params, pos, cell, ftol_eV_A=1e-10)
    finv = np.linalg.inv(f)
    s = np.linalg.det(f) * finv @ sigma @ finv.T
    return np.array([s[0, 0], s[1, 1], s[2, 2], s[1, 2], s[0, 2], s[0, 1]])


def lammps_third_order(params, steps=(0.02, 0.01)):
    """The six relaxed constants from LAMMPS stresses, Richardson over two steps."""
    a0 = equilibrium_lattice_constant(params)
    e = np.eye(6)

    def at(h):
        s = lambda v: lammps_pk2_voigt(params, a0, v)  # noqa: E731
        s0 = s(np.zeros(6))

        def diag(i, k):  # ∂²S_i/∂v_k²
            return (s(h * e[k])[i] - 2 * s0[i] + s(-h * e[k])[i]) / h**2

        def mixed(i, j, k):  # ∂²S_i/∂v_j∂v_k
            pp, pm, mp, mm = (s(h * (a * e[j] + b * e[k]))[i] for a, b in ((1, 1), (1, -1), (-1, 1), (-1, -1)))
            return (pp - pm - mp + mm) / (4 * h * h)

        return {"C111": diag(0, 0), "C112": diag(1, 0), "C123": mixed(0, 1, 2), "C144": diag(0, 3),
                "C155": diag(0, 4), "C456": mixed(3, 4, 5)}

    coarse, fine = at(steps[0]), at(steps[1])
    return {k: (4 * fine[k] - coarse[k]) / 3 for k in coarse}, {k: fine[k] - coarse[k] for k in coarse}


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_third_order_constants_match_lammps(name):
    params = PUBLISHED[name]
    ours = nl.elastic_constants(params, relaxed=True)
    ref, step_change = lammps_third_order(params)
    for key in nl.TOEC_KEYS:
        assert abs(ours[key] - ref[key]) < 1.0, (name, key, ours[key], ref[key], step_change[key])
    # the unrelaxed shear constants are a different (wrong) model: the comparison sees it
    unrelaxed = nl.elastic_constants(params, relaxed=False)
    assert max(abs(unrelaxed[k] - ref[k]) for k in ("C144", "C155", "C456")) > 20.0
    # the normal-strain constants need no internal relaxation (no sublattice force by symmetry)
    for key in ("C111", "C112", "C123"):
        assert abs(unrelaxed[key] - ours[key]) < 1e-6 * abs(ours[key])


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_fast_path_matches_the_exact_derivatives(name):
    """The fit's fast path (differences of the exact numba stress along the relaxation path) against the
    exact JAX derivatives: its O(h²) truncation at h = 2e-4 is ~1e-4 GPa (step-halving changes the
    constants by less than 1e-3 GPa), so 0.01 GPa; the unrelaxed shear constants (Γ = 0) fail it."""
    params = PUBLISHED[name]
    exact = nl.elastic_constants(params, relaxed=True)
    fast = nl.elastic_constants_fast(params, exact["a0"])
    for key in ("C11", "C12", "C44", *nl.TOEC_KEYS):
        assert abs(fast[key] - exact[key]) < 0.01, (name, key, fast[key], exact[key])
    props = nl.nonlinear_properties(params)
    assert fast["B_prime"] == pytest.approx(props["B_prime"], abs=1e-4)
    assert fast["beta_100"] == pytest.approx(props["beta_100"], abs=1e-4)
    wrong = nl.elastic_constants_fast(params, exact["a0"], relaxed=False)
    assert max(abs(wrong[k] - exact[k]) for k in ("C144", "C155", "C456")) > 20.0


def test_paper_set_values_and_the_bulk_modulus_derivative():
    """The paper's Table 2 set: Table 1's C11, C12, C44 (GPa); B′ from the equation of state equals the
    third-order identity B′ = −(C111 + 6 C112 + 2 C123)/(9B) (independent paths: E(V) and C_ijk)."""
    out = nl.nonlinear_properties(SETS["paper_table2"])
    assert abs(out["C11"] - 165.6) < 0.1 and abs(out["C12"] - 63.4) < 0.1 and abs(out["C44"] - 78.1) < 0.1
    identity = -(out["C111"] + 6 * out["C112"] + 2 * out["C123"]) / (9 * out["B"])
    assert abs(identity - out["B_prime"]) < 1e-9 * out["B_prime"]
    assert abs(out["B"] - (out["C11"] + 2 * out["C12"]) / 3) < 1e-9 * out["B"]
    assert out["beta_100"] == pytest.approx(-(3 * out["C11"] + out["C111"]) / out["C11"])


@pytest.mark.parametrize("direction", ["100", "110", "111"])
def test_uniaxial_strain_curve_matches_lammps(direction):
    """σ_nn under F = I + ε n⊗n at ±8 %, sublattice relaxed (LAMMPS CG on the 8-atom cell)."""
    params = SETS["paper_table2"]
    a0 = equilibrium_lattice_constant(params)
    n = np.asarray(nl.DIRECTIONS[direction]) / np.linalg.norm(nl.DIRECTIONS[direction])
    strains = np.array([-0.08, 0.08])
    ours = nl.uniaxial_strain_stress(params, n, strains)
    for eps, s in zip(strains, ours):
        pos, cell = diamond_cell(a0, 1, deformation=np.eye(3) + eps * np.outer(n, n))
        _, sigma = lammps_relaxed_stress(params, pos, cell, ftol_eV_A=1e-10)
        assert abs(s - n @ sigma @ n) < 1e-4, (direction, eps, s, n @ sigma @ n)


def test_third_order_model_is_the_small_strain_limit_of_the_curve():
    """The exact curve and the third-order model agree to O(ε³): their difference shrinks ~8× when ε halves,
    while a linear law (C3 = 0) leaves an O(ε²) error that only shrinks ~4×."""
    params = SETS["paper_table2"]
    c = nl.elastic_constants(params, relaxed=True)
    for d in nl.DIRECTIONS.values():
        exact = nl.uniaxial_strain_stress(params, d, [0.02, 0.01])
        cubic = nl.third_order_uniaxial_stress(c["C2"], c["C3"], d, [0.02, 0.01])
        linear = nl.third_order_uniaxial_stress(c["C2"], 0 * c["C3"], d, [0.02, 0.01])
        ratio3 = abs(exact[0] - cubic[0]) / abs(exact[1] - cubic[1])
        ratio2 = abs(exact[0] - linear[0]) / abs(exact[1] - linear[1])
        assert 6.0 < ratio3 < 10.0 and 3.0 < ratio2 < 5.0, (d, ratio3, ratio2)


def test_comparison_with_experiment_and_the_command(tmp_path):
    """`msdem nonlinear`: the JSON quotes each set's constants and its distance from experiment; the paper's
    set has 5 of 6 experimental signs (C144: −130 against +12) and β₁₀₀ > 0; a set with every constant's
    sign flipped (the opposite nonlinearity) has none and a negative β₁₀₀."""
    import json
    import subprocess

    from msdem.config import load_yaml
    from msdem.properties_cli import EXPERIMENT

    exp = load_yaml(EXPERIMENT)
    out = tmp_path / "nl.json"
    proc = subprocess.run(["msdem", "nonlinear", "config/potentials/paper_table2.tersoff",
                           "--output", str(out)], capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (row,) = json.loads(out.read_text())
    v = row["vs_experiment"]
    assert v["signs_agree"] == 5 and v["deviation_GPa"]["C144"] == pytest.approx(row["C144"] - 12.0)
    assert v["beta_100"] > 0 and v["beta_100_experiment"] == pytest.approx(1.98, abs=0.01)
    assert v["rms_GPa"] == pytest.approx(np.sqrt(np.mean([(row[k] - exp["constants_GPa"][k]) ** 2
                                                          for k in nl.TOEC_KEYS])))
    flipped = {**row, **{k: -row[k] for k in nl.TOEC_KEYS}}
    flipped["beta_100"] = nl.beta_100(row["C11"], flipped["C111"])
    w = nl.compare_with_experiment(flipped, exp)
    assert w["signs_agree"] == 1 and w["beta_100"] < 0  # only C144 (+130 vs +12) keeps experiment's sign


def test_third_order_uniaxial_stress_model_is_the_small_strain_limit_of_lammps():
    """[100] uniaxial stress (y, z free: the crystal-tension scenes' path, LAMMPS fix box/relax y z): the
    third-order model of the set's own exact constants against LAMMPS at ±1 %: the fourth-order remainder
    (measured 1.4-1.8e-4 GPa at ±1 %, 0.9-1.6e-3 at ±2 %: it scales as ε³) within 1e-3 GPa; the second-order
    model (C3 = 0) misses by ~½ C111' ε² (0.019-0.021 GPa at ±1 %)."""
    from msdem.scenes.lammps_reference import lammps_crystal_curve

    params = SETS["paper_table2"]
    c = nl.elastic_constants(params, relaxed=True)
    strains = np.array([-0.01, 0.01])
    ref = lammps_crystal_curve(params, [1, 0, 0], strains, a_A=c["a0"])
    lmp = dict(zip(ref["strain"], ref["stress_xx_GPa"]))
    lat = dict(zip(ref["strain"], ref["lateral_strain"]))
    ours, lateral = nl.third_order_uniaxial_stress_100(c["C2"], c["C3"], strains)
    linear, _ = nl.third_order_uniaxial_stress_100(c["C2"], 0.0 * c["C3"], strains)
    for e, s, t, s2 in zip(strains, ours, lateral, linear):
        assert abs(s - lmp[e]) < 1e-3, (e, s, lmp[e])
        assert abs(t - lat[e]) < 1e-5, (e, t, lat[e])
        assert abs(s2 - lmp[e]) > 0.01, (e, s2, lmp[e])


@pytest.mark.parametrize("name", sorted(PUBLISHED))
def test_fast_uniaxial_curve_matches_the_exact_path(name):
    """The held-out score's curve (numba Newton, FD Hessian) equals the exact JAX curve (AD Hessian) to
    1e-6 GPa along the three directions and a low-symmetry one, ±10 %, and its slope at 0 is the
    uniaxial modulus of the relaxed C11, C12, C44."""
    params = PUBLISHED[name]
    c = nl.elastic_constants(params, relaxed=True)
    strains = [-0.1, -0.05, 0.05, 0.1]
    for d in (*nl.DIRECTIONS.values(), (1.0, 2.0, 3.0)):
        fast = nl.uniaxial_strain_stress_fast(params, c["a0"], d, strains)
        exact = nl.uniaxial_strain_stress(params, d, strains)
        assert np.max(np.abs(fast - exact)) < 1e-6, (d, fast - exact)
        h = 1e-5
        slope = np.diff(nl.uniaxial_strain_stress_fast(params, c["a0"], d, [-h, h]))[0] / (2 * h)
        assert slope == pytest.approx(nl.uniaxial_modulus(c["C11"], c["C12"], c["C44"], d), rel=1e-6)


def test_curve_entries_of_the_reference(tmp_path):
    """The score's curve entries: the DFT record's σ_nn − M ε at |ε| <= max_strain, a curve weighing as one
    entry; a direction the record lacks is named, not scored. The scale tells the record's own nonlinearity
    from none: the record's third-order model lies within a scale of each [100] point up to 5 %, while the
    linear law (a nonlinear part of 0) misses the 7.5 % point by more than a scale."""
    import json
    from pathlib import Path

    import yaml

    path = "config/reference/silicon_nonlinear_experiment.yaml"
    ref = nl.load_nonlinear_reference(path)
    rec = json.loads(open("config/reference/silicon_nonlinear_pyscf.json").read())
    pts = {k: r for k, r in ref["entries"].items() if r.get("direction") == "100"}
    main = dict(zip(rec["uniaxial_100"]["main"]["strain"], rec["uniaxial_100"]["main"]["sigma_nn_GPa"]))
    c11 = rec["toec"]["second_order_GPa"]["C11"]
    assert sorted(r["strain"] for r in pts.values()) == sorted(e for e in main if abs(e) <= 0.08)
    assert sum(r["weight"] ** 2 for r in pts.values()) == pytest.approx(1.0)
    for k, r in pts.items():
        assert k == nl.curve_key("100", r["strain"])
        assert r["value"] == pytest.approx(main[r["strain"]] - c11 * r["strain"], abs=1e-12)
    assert ("111" in ref["curves_missing"]) == ("uniaxial_111" not in rec)
    dft = ref["dft"]
    s2 = dft["second_order_GPa"]
    cc2 = np.zeros((6, 6))
    cc2[:3, :3] = s2["C12"]
    cc2[[0, 1, 2], [0, 1, 2]] = s2["C11"]
    cc2[[3, 4, 5], [3, 4, 5]] = s2["C44"]
    c3 = nl.cubic_third_order_voigt(*(dft["constants_GPa"][k] for k in nl.TOEC_KEYS))
    for r in pts.values():
        model = nl.third_order_uniaxial_stress(cc2, c3, (1, 0, 0), [r["strain"]])[0] - s2["C11"] * r["strain"]
        if abs(r["strain"]) <= 0.05:
            assert abs(model - r["value"]) < r["scale"], (r["strain"], model, r["value"])
    worst = max(pts.values(), key=lambda r: abs(r["value"]))
    assert abs(0.0 - worst["value"]) > worst["scale"]
    data = yaml.safe_load(open(path))
    data["score"]["curves"]["directions"] = ["001"]
    data["dft_record"] = str(Path(path).resolve().parent / data["dft_record"])
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    from msdem.errors import InputError

    with pytest.raises(InputError, match=r"score.curves.directions: \['001'\]"):
        nl.load_nonlinear_reference(bad)


def test_written_out_small_solves_match_lapack():
    """The kernels' 3x3 elimination (`_solve3`, partial pivoting) and cofactor inverse (`inverse3`) that
    replaced np.linalg in numba code: equal to LAPACK's to round-off, on matrices that need row swaps
    (a zero leading pivot) and on near-singular, badly scaled ones; without the pivoting the first fails."""
    from msdem.nonlinear_kernels import _solve3, _solve_sym3
    from msdem.tersoff.kernel import inverse3

    rng = np.random.default_rng(3)
    swap = np.array([[0.0, 2.0, 1.0], [1.0, 0.0, 3.0], [4.0, 1.0, 0.0]])  # a11 = 0: no solution without a swap
    mats = [swap, np.diag([1e-6, 1.0, 1e6]) @ rng.normal(size=(3, 3))] + [rng.normal(size=(3, 3)) for _ in range(20)]
    for a in mats:
        b = rng.normal(size=(3, 6))
        x = np.empty((3, 6))
        _solve3(a, b, x)
        np.testing.assert_allclose(x, np.linalg.solve(a, b), rtol=1e-9, atol=1e-12 * np.abs(x).max())
        np.testing.assert_allclose(inverse3(a), np.linalg.inv(a), rtol=1e-9, atol=1e-12 * np.abs(np.linalg.inv(a)).max())
        _solve_sym3(a, b, x)
        np.testing.assert_allclose(x, np.linalg.solve(0.5 * (a + a.T), b), rtol=1e-8,
                                   atol=1e-10 * np.abs(x).max())
