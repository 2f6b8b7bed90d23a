"""The trade-off front (msdem/fit/pareto.py): the checks a front must pass (and a wrong one fails),
one level of a real front against its independent recomputation (numba central differences, the
screen's global volume scans, LAMMPS), and the front's crossing of a published set's score."""

import dataclasses

import numpy as np
import pytest

from msdem.fit import pareto as pa

# the exact fit of tests/fit/test_fit.py, rounded (the front retracts it onto the exact-fit family first)
NEAR_EXACT = dict(A=1885.9, B=343.46, lam1=2.5919, lam2=1.6778, lam3=1.6271, beta=0.095045, n=3.8655, gamma=1.0,
                  c=67.670, d=3.3419, costheta0=-0.17630)


def _pt(weight, rms, score, grad=0.0):
    return {"weight": weight, "target_rms_rel": rms, "heldout_score": score, "dE_da_eV_A": grad}


def test_check_front_passes_a_sound_front_and_fails_wrong_ones():
    good = [_pt(np.inf, 1e-15, 0.40), _pt(100.0, 0.01, 0.30), _pt(10.0, 0.035, 0.25), _pt(1.0, 0.09, 0.20)]
    assert pa.check_front(good, 0.40) == []
    # the exact end is not the walked exact fit
    assert any("exact end scores" in f for f in pa.check_front(good, 0.41))
    # a dominated point: more target error and a worse score than the point before
    bad = [*good[:2], _pt(10.0, 0.035, 0.33), good[3]]
    assert any("point 2" in f and "dominated by point 1" in f for f in pa.check_front(bad, 0.40))
    # target RMS falling as the weight falls, a0 not held, a first point off the exact family
    assert any("below the previous" in f for f in pa.check_front([*good[:3], _pt(1.0, 0.02, 0.2)], 0.40))
    assert any("a0 not held" in f for f in pa.check_front([*good[:3], _pt(1.0, 0.09, 0.2, 1e-6)], 0.40))
    assert any("not the exact fit" in f for f in pa.check_front([_pt(np.inf, 1e-3, 0.40), *good[1:]], 0.40))


def test_crossing_and_score_at():
    front = [_pt(np.inf, 0.0, 0.40), _pt(10.0, 0.01, 0.30), _pt(1.0, 0.04, 0.20)]
    x = pa.crossing(front, 0.25)
    assert x["reached"] and x["point"] == 2 and x["target_rms_rel"] == pytest.approx(0.025)
    assert pa.crossing(front, 0.5)["target_rms_rel"] == 0.0
    assert not pa.crossing(front, 0.1)["reached"] and pa.crossing(front, 0.1)["best_score"] == 0.20
    assert pa.score_at(front, 0.02) == 0.30 and pa.score_at(front, 0.04) == 0.20
    assert list(pa.front_weights(3, 100.0, 1.0)) == pytest.approx([100.0, 10.0, 1.0])


@pytest.fixture(scope="module")
def short_front():
    """Two points: the exact start and the weighted sum at w = 1e4 (a few L-BFGS-B iterations), scored on
    the polytypes, surfaces and vacancy (with the nonlinear entries L-BFGS-B stalls here: see
    test_front_with_the_nonlinear_score_is_recomputed_independently)."""
    from msdem.fit.heldout import HeldOut
    from msdem.fit.loss import LossFunction
    from msdem.fit.run import fit_settings, loss_spec
    from msdem.stability.transferability import load_reference
    from msdem.targets import tabulated_targets
    from msdem.tersoff import PAPER_TABLE2

    targets = tabulated_targets("config/reference/silicon.yaml")["values"]
    ref = load_reference("config/reference/silicon_transferability.yaml")
    loss = LossFunction(**loss_spec(targets, fit_settings({"fit": {"fixed": {"m": 3.0}}})))  # NEAR_EXACT's m
    ho = HeldOut(ref, loss.a_star)
    u0 = loss.u_of_params(dataclasses.replace(PAPER_TABLE2, **NEAR_EXACT))
    front = pa.pareto_front(loss, ho, u0, np.array([1.0e4]), max_iter=5)
    return {"front": front, "targets": targets, "ref": ref, "loss": loss, "heldout": ho, "u0": u0}


@pytest.mark.slow  # the shared front's start, and a front scored with the nonlinear entries
def test_front_with_the_nonlinear_score_is_recomputed_independently(short_front):
    """The front's exact end scored with the third-order constants and B′ as the pipeline scores it: each
    nonlinear entry and the score agree with the independent record at the set's own a0. (From this
    near-exact m = 3 start L-BFGS-B stalls at w = 1e2-1e4 with these entries: F = H + w T is so stiff off
    the family that its first steps are rejected; measured, not fixed: the weighted-sum front's limit.)"""
    from msdem.fit.heldout import HeldOut
    from msdem.nonlinear import load_nonlinear_reference

    nonlinear = load_nonlinear_reference("config/reference/silicon_nonlinear_experiment.yaml")["entries"]
    ho = HeldOut(short_front["ref"], short_front["loss"].a_star, nonlinear=nonlinear)
    start = pa.pareto_front(short_front["loss"], ho, short_front["u0"], np.array([]), max_iter=1)[0]
    ind = pa.independent_record(start["params"], short_front["targets"], short_front["ref"], nonlinear=nonlinear)
    d = pa.independent_differences(start, ind)
    curves = {k for k, r in nonlinear.items() if "direction" in r}
    assert curves and set(d) == set(pa.INDEPENDENT_TOL) | curves  # every held-out and nonlinear entry compared
    for k, v in d.items():
        assert v <= pa.independent_tolerance(k), (k, v)
    assert ind["heldout_score"] == pytest.approx(start["heldout_score"], abs=1e-6)
    assert abs(start["polytype_score"] - start["heldout_score"]) > 0.1  # the nonlinear entries count


@pytest.mark.slow  # the shared front: JAX compiles + L-BFGS-B, 62 s under load
def test_constraint_gradients_match_differences(short_front):
    loss = short_front["loss"]
    cons = pa._Constraints(loss)
    u = short_front["front"][1]["u"]
    def central(f, i, h):
        e = np.zeros_like(u)
        e[i] = h
        return (f(u + e) - f(u - e)) / (2 * h)

    for i in (0, 4, 9):
        # central differences of smooth JAX functions, Richardson over h = 1e-6 and 5e-7: the O(h²) term
        # (~3e-10 for ∇ms along costheta0 at the nonlinear-scored front point, whose exact value is 3e-13)
        # cancels; O(h⁴) and round-off ~ 1e-16/h remain
        fd_ms = (4 * central(cons.ms, i, 5e-7) - central(cons.ms, i, 1e-6)) / 3
        fd_g = (4 * central(cons.grad_a, i, 5e-7) - central(cons.grad_a, i, 1e-6)) / 3
        assert cons.ms_grad(u)[i] == pytest.approx(fd_ms, rel=1e-6, abs=1e-12), i
        assert cons.grad_a_grad(u)[i] == pytest.approx(fd_g, rel=1e-6, abs=1e-9), i


@pytest.mark.slow  # the shared front: JAX compiles + L-BFGS-B, 62 s under load
def test_one_point_trades_target_error_for_heldout_improvement(short_front):
    front = short_front["front"]
    start, point = front
    # the exact end: the start itself, retracted onto the family, scored as the walk scores it
    assert start["target_rms_rel"] < 1e-12
    assert start["heldout_score"] == pytest.approx(short_front["heldout"].score(start["calc"]), rel=1e-12)
    assert 0.0 < point["target_rms_rel"] < 0.2
    assert abs(point["dE_da_eV_A"]) < 1e-10  # put back in equilibrium at a*
    assert point["heldout_score"] < start["heldout_score"] - 1e-3  # target error buys held-out improvement
    assert pa.check_front(front, start["heldout_score"]) == []


@pytest.mark.slow  # the shared front: JAX compiles + L-BFGS-B, 62 s under load
def test_front_points_agree_with_the_independent_path(short_front):
    """Each point recomputed as the screen computes the published sets: targets by eq. 16 central
    differences of the numba kernel, held-out properties by global scans at the set's own a0."""
    for p in short_front["front"]:
        ind = pa.independent_record(p["params"], short_front["targets"], short_front["ref"])
        d = pa.independent_differences(p, ind)
        assert set(d) == {k for k in pa.INDEPENDENT_TOL if not k.startswith("C") and k != "B_prime"}
        for k, v in d.items():
            assert v <= pa.INDEPENDENT_TOL[k], (k, v)
        assert ind["a0_A"] == pytest.approx(short_front["targets"]["a0"], abs=1e-7)  # a0 held at a*
        assert ind["heldout_score"] == pytest.approx(p["heldout_score"], abs=1e-6)


@pytest.mark.slow
@pytest.mark.lammps
def test_front_point_recomputed_with_lammps(short_front):
    """LAMMPS (box/relax polytypes, β-tin c/a free, CG vacancy, the same slabs) for the w = 1e4 point:
    the tolerance is that of tests/stability/test_stability.py's LAMMPS check of Si(C) (same minima, CG to 1e-10)."""
    from msdem.stability.lammps_check import lammps_heldout

    p = short_front["front"][1]
    lmp = lammps_heldout(p["params"])
    keys = list(p["calc"])
    if not 0.40 < lmp["beta_tin_c_over_a"] < 0.80:
        # LAMMPS's box/relax from c/a = 0.55 left the β-tin window (this unwalked set has no β-tin basin
        # near 0.55 under LAMMPS's path: it slides towards diamond); the screen takes the window's interior
        # minimum, so β-tin is not comparable here (on the default front all seven agree to 1e-12)
        keys.remove("dE_beta_tin")
    for k in keys:
        assert lmp[k] == pytest.approx(p["calc"][k], abs=1e-5), k


def test_cli_reads_the_fit_outputs_and_writes_no_front_without_a_walk(tmp_path):
    """`msdem fit-pareto` with candidates that were not walked (fit.manifold.candidates = 0): an empty
    front with the reason; a candidates.nc that does not match the list is one error naming the file."""
    import json

    import xarray as xr

    from msdem.cli import main
    from msdem.tersoff import PAPER_TABLE2
    from msdem.tersoff.params import LAMMPS_FIELDS

    ds = xr.Dataset({"parameters": (("candidate", "parameter"), PAPER_TABLE2.as_array()[None, :])},
                    coords={"candidate": [0], "parameter": list(LAMMPS_FIELDS)})
    ds.to_netcdf(tmp_path / "c.nc")
    (tmp_path / "c.json").write_text(json.dumps([{"name": "cand00", "loss": 1e-3, "stage": "multistart"}]))
    (tmp_path / "fit.json").write_text(json.dumps({"heldout_comparison": {}}))
    from msdem.targets import tabulated_targets

    (tmp_path / "targets.json").write_text(json.dumps(tabulated_targets("config/reference/silicon.yaml")))
    (tmp_path / "config.yaml").write_text("fit: {pareto: {points: 2}}\n")
    args = ["fit-pareto", "--targets", str(tmp_path / "targets.json"), "--config", str(tmp_path / "config.yaml"),
            "--fit", str(tmp_path / "fit.json"), "--candidates", str(tmp_path / "c.nc"),
            "--candidate-list", str(tmp_path / "c.json"), "--output", str(tmp_path / "p.json")]
    assert main(args) == 0
    out = json.loads((tmp_path / "p.json").read_text())
    assert out["front"] == [] and "no walked exact fit" in out["reason"]
    (tmp_path / "c.json").write_text(json.dumps([{"name": "cand00"}, {"name": "cand01"}]))
    assert main(args) == 2  # InputError: one line naming candidates.nc


def test_dominated_points_are_dropped_from_the_front():
    pts = [_pt(np.inf, 0.0, 0.34), _pt(0.1, 0.068, 0.1356), _pt(0.03, 0.061, 0.1341), _pt(0.01, 0.12, 0.124)]
    assert any("dominated" in f for f in pa.check_front(pts, 0.34))  # as measured on the default run
    kept, dropped = pa.non_dominated(pts)
    assert [p["heldout_score"] for p in kept] == [0.34, 0.1341, 0.124] and dropped[0]["dominated_by"] == [2]
    assert pa.check_front(kept, 0.34) == []
