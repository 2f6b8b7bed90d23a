"""The fit: eq. 13 against a hand evaluation, AD gradients (forward = reverse = finite
differences), the β–γ degeneracy, convergence to an exact fit, and bad fit settings."""

import dataclasses

import numpy as np
import pytest

from msdem.errors import InputError
from msdem.fit.loss import LossFunction, local_rank, structural_degeneracies
from msdem.fit.multistart import lbfgsb
from msdem.fit.run import fit_settings, loss_spec
from msdem.properties import diamond_properties
from msdem.targets import tabulated_targets
from msdem.tersoff import PAPER_TABLE2

TARGETS = tabulated_targets("config/reference/silicon.yaml")["values"]


@pytest.fixture(scope="module")
def loss():
    """The loss around the paper's set: its own exponent m = 3 held (the fit's default holds m = 1)."""
    return LossFunction(**loss_spec(TARGETS, fit_settings({"fit": {"fixed": {"m": 3.0}}})))


def test_loss_of_paper_set_matches_hand_evaluation(loss):
    props = diamond_properties(PAPER_TABLE2, TARGETS["a0"])
    terms = [((props[k] - TARGETS[k]) / TARGETS[k]) ** 2 for k in ("Ec", "B", "C_prime", "C11", "C12", "C44_0", "C44")]
    expect = (sum(terms) + props["dE_da"] ** 2) / 8.0
    rep = loss.report(loss.u_of_params(PAPER_TABLE2))
    assert rep["loss"] == pytest.approx(expect, rel=2e-12)  # round-off: 5e-14 relative observed
    assert rep["rms_rel_error"] == pytest.approx(np.sqrt(np.mean(terms)), rel=1e-12)  # 2e-14
    assert 0.030 < rep["rms_rel_error"] < 0.036  # the paper's set misses Table 1's targets by ~3.3 %


def test_gamma_is_folded_into_beta(loss):
    """E depends on β and γ only through βγ: the paper's (β, γ) and (βγ, 1) are the same potential."""
    assert loss.degenerate_dropped == ["gamma"] and "gamma" not in loss.variables
    same = dataclasses.replace(PAPER_TABLE2, beta=PAPER_TABLE2.beta * PAPER_TABLE2.gamma, gamma=1.0)
    a, b = diamond_properties(PAPER_TABLE2), diamond_properties(same)
    assert all(abs(a[k] - b[k]) < 1e-9 for k in a)
    flat = structural_degeneracies(PAPER_TABLE2)
    assert len(flat) == 1 and set(flat[0]["direction"]) == {"beta", "gamma"}
    assert flat[0]["direction"]["beta"] == pytest.approx(-flat[0]["direction"]["gamma"], rel=1e-6)


def test_forward_reverse_and_finite_difference_gradients_agree(loss, rng):
    u = loss.u_of_params(PAPER_TABLE2) + 0.02 * rng.normal(size=len(loss.variables))
    v_f, g_f = loss.value_and_grad_fwd(u)
    v_r, g_r = loss.value_and_grad_rev(u)
    assert float(v_f) == pytest.approx(float(v_r), rel=1e-14)
    assert np.allclose(g_f, g_r, rtol=2e-12, atol=1e-15)  # round-off: 5e-14 relative observed
    h = 1e-6
    fd = np.array([(float(loss.value(u + h * e)) - float(loss.value(u - h * e))) / (2 * h) for e in np.eye(len(u))])
    assert np.allclose(g_f, fd, rtol=1e-8, atol=1e-10)  # central differences: 1.1e-9 relative observed


# an exact fit found by a multistart run (seed 0), rounded to 4-6 digits: a start near its basin
NEAR_EXACT = dataclasses.replace(PAPER_TABLE2, A=1885.9, B=343.46, lam1=2.5919, lam2=1.6778, lam3=1.6271,
                                 beta=0.095045, n=3.8655, gamma=1.0, c=67.670, d=3.3419, costheta0=-0.17630)


def test_lbfgsb_reaches_an_exact_fit_and_properties_agree(loss, tmp_path, rng):
    """From a start ~3 % off an exact-fit basin, L-BFGS-B with the AD gradient matches all seven
    targets to round-off; the written .tersoff gives the same properties through `msdem properties`."""
    u0 = loss.u_of_params(NEAR_EXACT) * (1 + 0.03 * rng.uniform(-1, 1, len(loss.variables)))
    assert float(loss.value(u0)) > 1e-4
    best = lbfgsb(loss, u0, max_iter=2000)
    rep = loss.report(best.x)
    assert rep["loss"] < 1e-20 and rep["rms_rel_error"] < 1e-9
    path = tmp_path / "best.tersoff"
    loss.params_of_u(best.x).write_lammps(path)
    from msdem.tersoff.params import TersoffParams

    props = diamond_properties(TersoffParams.from_lammps(path), TARGETS["a0"])
    for k in ("Ec", "B", "C_prime", "C11", "C12", "C44_0", "C44"):
        assert props[k] == pytest.approx(TARGETS[k], rel=1e-10)  # the fit converged: 6e-12 relative observed
    assert abs(props["a0"] - TARGETS["a0"]) < 1e-11  # ∂E/∂a = 0 at a*: a* is the equilibrium (7e-13 Å)
    from msdem.lammps_runner import lammps_energy_per_atom
    from msdem.properties import finite_difference_properties

    lmp = finite_difference_properties(lammps_energy_per_atom(TersoffParams.from_lammps(path), TARGETS["a0"]),
                                       TARGETS["a0"], step=1e-3)
    for k in ("B", "C_prime", "C11", "C12", "C44_0", "C44"):
        assert abs(lmp[k] - rep["properties"][k]) < 0.01, k  # differences of step 1e-3: 2.8e-3 GPa observed
    assert abs(lmp["Ec"] - rep["properties"]["Ec"]) < 1e-13  # round-off: 9e-16 eV observed
    rank = local_rank(loss, best.x)
    assert rank["family_dimension"] >= 4  # 10 variables, 6 independent targets: a family of exact fits


@pytest.mark.parametrize(
    "fit, expect",
    [
        ({"weights": {"B": -1.0}}, "fit.weights.B: -1.0 is less than the minimum of 0"),  # the schema
        ({"bounds": {"A": [5000.0, 100.0]}}, "fit.bounds.A: lower 5000.0 must be below upper 100.0"),
        ({"fixed": {"A": 3000.0}}, "fit.fixed.A: 'A' is both fixed and in fit.free"),
        ({"free": ["A", "zeta"]}, "fit.free.1: 'zeta' is not one of"),
        ({"bounds": {"zeta": [0.0, 1.0]}}, "fit.bounds: unknown key 'zeta' (expected one of: A, B, beta"),
    ],
)
def test_bad_fit_settings(fit, expect):
    with pytest.raises(InputError) as exc:
        LossFunction(**loss_spec(TARGETS, fit_settings({"fit": fit})))
    assert expect in str(exc.value)


def test_targets_missing_key():
    bad = {k: v for k, v in TARGETS.items() if k != "C44"}
    with pytest.raises(InputError, match="targets: missing key 'C44'"):
        LossFunction(**loss_spec(bad, fit_settings({})))
