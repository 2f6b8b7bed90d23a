"""Stress tests of numerical stability at small size: CFL detection, bounded energy, large strain."""

import pytest

from msdem.dem.mesh import box_mesh
from msdem.dem.model import DEM
from msdem.scenes import stress_tests as st
from msdem.tersoff import PAPER_TABLE2


def test_time_step_past_cfl_is_detected():
    rows = st.cfl_sweep(factors=(0.5, 0.9, 1.2, 2.0), steps=400, cells=(3, 3, 3))
    by = {r["factor"]: r for r in rows}
    assert by[0.5]["stable"] and by[0.9]["stable"]
    for f in (1.2, 2.0):
        assert not by[f]["stable"]
        assert "exceeds the limit" in by[f]["message"] and "CFL estimate" in by[f]["message"]


def test_eigenvalue_time_step_is_the_stability_limit():
    """dt_limit 'eigenvalue' (2/ω_max of M⁻¹K): random vibration stays bounded 2 % below it and blows up
    2 % above, on the 1-D plate chain and a 3-D box; on the chain it is h/c_L (Courant number 1), where
    the altitude estimate gives 1/√2 of it for this isotropic law."""
    import numpy as np

    rows = st.eigenvalue_limit_sweep(factors=(0.98, 1.02), steps=300)
    assert {r["mesh"] for r in rows} == {"plate_24x1x1", "box_3x3x3"}
    for r in rows:
        assert r["stable"] == (r["factor"] < 1), r
    plate = next(r for r in rows if r["mesh"] == "plate_24x1x1")
    c_l = np.sqrt(st.LINEAR.c[0, 0, 0, 0] / st.LINEAR.density_kg_m3)
    assert plate["dt_eigenvalue_s"] == pytest.approx(10e-9 / c_l, rel=1e-9)
    assert plate["altitude_over_eigenvalue"] == pytest.approx(2 ** -0.5, rel=1e-9)
    box = next(r for r in rows if r["mesh"] == "box_3x3x3")
    assert 0.8 < box["altitude_over_eigenvalue"] < 1.0  # in 3-D the estimate is close (0.90 measured)


def test_config_time_step_factor_must_be_below_one():
    with pytest.raises(ValueError, match="must lie in"):
        DEM(box_mesh((1, 1, 1), (1e-8,) * 3), st.LINEAR, dt_safety=1.2)


def test_long_linear_run_has_no_drift():
    res = st.long_run_linear(steps=2000)
    # velocity Verlet: the energy oscillates (13 % at this step) without drifting (-3.6e-4 observed)
    assert abs(res["drift_first_to_last_tenth"]) < 2e-3 and res["max_abs_rel_energy_error"] < 0.2


def test_large_strain_softening_and_clean_continuation():
    res = st.large_strain(PAPER_TABLE2, max_strain=0.5, step=0.04)
    assert 0.25 < res["softening_limit_strain"] < 0.45 and res["softening_limit_stress_GPa"] > 20
    tangent = res["tangent_GPa"]
    k = res["strain"].index(res["softening_limit_strain"])
    assert all(a > b for a, b in zip(tangent[:k], tangent[1:k + 1]))  # softening up to the limit
    assert len(res["strain"]) == 12  # the run continued past it


def test_long_run_with_samples_conserves_energy():
    res = st.long_run_samples(PAPER_TABLE2, steps=60)
    assert res["max_abs_rel_energy_error"] < 0.05 and res["unconverged_relaxations"] == 0
