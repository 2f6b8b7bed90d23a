"""Single-crystal plate waves and shocks (issue 17, item 2b; issue 30, items 1 and 2).

The validation is the exact 1-D solution of the crystal's own LAMMPS uniaxial-strain curve
(msdem/scenes/simple_wave.py, msdem/scenes/wave_compare.py): each velocity level's arrival speed against
the simple wave's c(ε(v)), the same mesh with the linear law against c0 (the mesh's own dispersion),
and a formed shock against Rankine–Hugoniot. A wrong material fails it: the linear law and the
opposite nonlinearity (a curve of the same c0 bent the other way) are each > 1 % off at the levels
0.25 and 0.75 of a 300 m/s wave, ten times the bound.

The momentum front P/(ρ0 A v0) reads σ(behind)/(ρ0 v0), Rankine–Hugoniot by construction for any
front: it is kept as a check of the momentum balance (`test_shocks_match_rankine_hugoniot`), not as a
validation of the wave.
"""

import json

import numpy as np
import pytest
import yaml

from msdem.errors import InputError
from msdem.scenes.lammps_reference import lammps_crystal_curve, rankine_hugoniot
from msdem.tersoff import PAPER_TABLE2
from test_crystal_tension import POTENTIALS, crystal_properties


def test_rankine_hugoniot_of_a_linear_and_a_quadratic_material():
    eps = np.linspace(-0.1, 0.1, 41)
    rho, m = 2330.0, 165e9
    lin = rankine_hugoniot(eps, m * eps / 1e9, rho, 300.0)
    assert lin["shock_m_s"] == pytest.approx(np.sqrt(m / rho), rel=1e-10)
    assert lin["strain"] == pytest.approx(-300.0 / np.sqrt(m / rho), rel=1e-10)
    b = -4.0  # σ = M ε (1 + b ε): U_s² = M (1 + b ε)/ρ, ε (1 + b ε)·M ε = ρ u²: solved exactly
    quad = rankine_hugoniot(eps, m * eps * (1 + b * eps) / 1e9, rho, -250.0)
    e = quad["strain"]
    assert e > 0 and m * e * e * (1 + b * e) == pytest.approx(rho * 250.0**2, rel=1e-9)
    assert quad["shock_m_s"] == pytest.approx(np.sqrt(m * (1 + b * e) / rho), rel=1e-9)
    with pytest.raises(InputError, match="velocity_m_s"):
        rankine_hugoniot(eps, m * eps / 1e9, rho, 1e5)  # beyond the tabulated curve


def test_uniaxial_strain_curve_has_the_longitudinal_modulus():
    """dσ_xx/dε at 0 of the LAMMPS uniaxial-strain curve along [110] is C'_xxxx = (C11 + C12 + 2 C44)/2."""
    props = crystal_properties(POTENTIALS["paper_table2"])
    ref = lammps_crystal_curve(PAPER_TABLE2, [1, 1, 0], [-1e-4, 1e-4], mode="strain")
    slope = (ref["stress_xx_GPa"][2] - ref["stress_xx_GPa"][0]) / 2e-4
    assert slope == pytest.approx(0.5 * (props["C11"] + props["C12"] + 2 * props["C44"]), rel=1e-3)


def _shock(tmp_path, pot, hkl, velocity, cells=(24, 1, 1), ramp=8.0):
    """A plate shock in a single crystal: periodic y, z with one cell (the plane wave is 1-D: 2 x 2
    lateral cells give the same front speed to round-off, measured), timed by the momentum front."""
    from msdem.scenes.run import run_scene

    props = tmp_path / "props.json"
    props.write_text(json.dumps(crystal_properties(POTENTIALS[pot])))
    cfg = {"dem": {"sample": {"fmax_eV_A": 1e-4}, "scenes": {"sh": {
        "kind": "plate", "cells": list(cells), "size_nm": [10.0 * c for c in cells], "grains": "single",
        "orientation": hkl, "velocity_m_s": velocity, "ramp_elements": ramp, "front": "momentum"}}}}
    return run_scene(cfg, "sh", POTENTIALS[pot], tmp_path / "out", properties=props)


def _check(s, velocity):
    # 1 %: the bound; the nonlinearity itself is 2–4 % at 300–500 m/s
    assert abs(s["rankine_hugoniot_rel"]) < 0.01, s["rankine_hugoniot_rel"]
    # the same mesh, drive and front timing with the linear law gives the small-amplitude speed
    # √(C'_xxxx/ρ0): the momentum front is exact for it up to the ramp's O((h/ramp)²) discretization
    assert s["linear_reference_m_s"] == pytest.approx(s["linear_m_s"], rel=1e-4)
    assert s["measured_m_s"] / s["rankine_hugoniot_m_s"] - 1 == pytest.approx(s["rankine_hugoniot_rel"], abs=1e-12)
    # the strain behind the front (vertex displacements) is the RH strain, and compressive for v > 0
    assert np.sign(s["strain_behind_front"]) == -np.sign(velocity)
    assert s["strain_behind_front"] == pytest.approx(s["rankine_hugoniot_strain"], rel=0.02)
    assert s["velocity_m_s"] == velocity and len(s["probe_x_m"]) == len(s["arrival_s"]) >= 3


def test_scene_summary_has_the_exact_wave_comparison(tmp_path):
    """The scene's summary.json carries the comparison (regime, levels, profiles) and the momentum
    front under its diagnostic name."""
    s = _shock(tmp_path, "paper_table2", [1, 0, 0], 300.0)
    ew = s["exact_wave"]
    assert ew["regime"] == "steepening simple wave" and ew["crossing_m"] > 0.24e-6  # X* ≫ the 240 nm body
    assert set(ew["levels"]) == {"0.25", "0.5", "0.75"} and len(ew["profiles"]) == 2
    assert "momentum_front_m_s" not in s and s["momentum_balance_m_s"] == s["measured_m_s"]
    saved = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert saved["exact_wave"]["levels"]["0.5"]["exact_m_s"] == pytest.approx(ew["levels"]["0.5"]["exact_m_s"])


#: the default pipeline's wave scenes (config/config.yaml): the judged ones
SCENES = yaml.safe_load(open("config/config.yaml"))["dem"]["scenes"]


def _dt(entry):
    """The time-step settings of a config scene entry, as run_scene reads them."""
    return {"dt_safety": entry.get("dt_safety"), "dt_limit": entry.get("dt_limit", "altitude")}


def _raw(pot, cells, ramp, velocity, dt_safety=None, dt_limit="altitude"):
    """The raw runs of a [100] single-crystal plate wave (samples and linear law, run_wave results) and its
    LAMMPS uniaxial-strain curve, as run_scene makes them (dt_safety None: dem.dt_safety)."""
    from msdem.dem.parallel import SerialComm
    from msdem.scenes.core import run_wave
    from msdem.scenes.lammps_reference import longitudinal_modulus_gpa, scene_reference
    from msdem.scenes.linear_reference import linear_wave
    from msdem.scenes.setup import build_sample_law, scene_setup
    from msdem.scenes.spec import dem_settings
    from msdem.tersoff import TersoffParams

    cfg = {"dem": {"sample": {"fmax_eV_A": 1e-4}, "scenes": {"w": {
        "kind": "plate", "cells": list(cells), "size_nm": [10.0 * c for c in cells], "grains": "single",
        "orientation": [1, 0, 0], "velocity_m_s": velocity, "ramp_elements": ramp}}}}
    dem = dem_settings(cfg)
    sc = dem["scenes"]["w"]
    params = TersoffParams.from_lammps(POTENTIALS[pot])
    props = crystal_properties(POTENTIALS[pot])
    cubic = (props["C11"], props["C12"], props["C44"])
    comm = SerialComm()
    setup = scene_setup(sc, 1, comm, dem["parallel"]["exchange"])
    law = build_sample_law(params, setup.n_elements, dem, 1, cubic, comm, a_A=props["a0"], rotations=setup.rotations)
    c0 = float(np.sqrt(longitudinal_modulus_gpa(cubic, [1, 0, 0]) * 1e9 / law.density_kg_m3))
    kw = dict(velocity_m_s=velocity, travel_fraction=sc["travel_fraction"], ramp_elements=ramp, expected_speed_m_s=c0,
              dt_safety=dem["dt_safety"] if dt_safety is None else dt_safety, dt_limit=dt_limit, comm=comm,
              mesh=setup.mesh)
    out = {"run": run_wave(law, "plate", sc["cells"], sc["size_nm"], **kw),
           "linear": linear_wave(law, cubic, "plate", sc["cells"], sc["size_nm"], **kw),
           "ref": scene_reference(sc, params), "rho": law.density_kg_m3, "v0": velocity}
    assert out["run"]["dt_s"] == out["linear"]["dt_s"]  # run_scene refuses a rerun on another step
    return out


def _compare(w, run="run", ref=None):
    from msdem.scenes.wave_compare import scene_comparison

    return scene_comparison(w[run], w["linear"], ref or w["ref"], density_kg_m3=w["rho"], piston_m_s=w["v0"])


def _bent_the_other_way(ref):
    """The curve of the same c0 with the opposite nonlinearity: 2·M·ε − σ(ε), M = σ′(0)."""
    from scipy.interpolate import CubicSpline

    spline = CubicSpline(ref["strain"], ref["stress_xx_GPa"])
    eps = np.asarray(ref["strain"])
    return {**ref, "stress_xx_GPa": (2 * float(spline(0.0, 1)) * eps - np.asarray(ref["stress_xx_GPa"])).tolist()}


def _linear_curve(ref):
    from scipy.interpolate import CubicSpline

    m = float(CubicSpline(ref["strain"], ref["stress_xx_GPa"])(0.0, 1))
    return {**ref, "stress_xx_GPa": (m * np.asarray(ref["strain"])).tolist()}


@pytest.fixture(scope="module")
def wave_100():
    """config's wave_100 on the paper's set: 300 m/s, an 80-element body, a 36-element ramp (X* ≈ 5.6 µm:
    a steepening simple wave throughout), its time step (0.9 of the eigenvalue limit: Courant number 0.9)."""
    sc = SCENES["wave_100"]
    assert sc["cells"] == [80, 1, 1] and sc["ramp_elements"] == 36
    return _raw("paper_table2", (80, 1, 1), 36.0, 300.0, **_dt(sc))


def test_wave_100_levels_match_the_exact_simple_wave(wave_100):
    cmp = _compare(wave_100)
    assert cmp["regime"] == "steepening simple wave" and cmp["shock"] is None
    for f, lv in cmp["levels"].items():
        # the bounds: the mesh's resolution 0.1 %, the samples 0.3 %, 0.1 % with the mesh's dispersion
        # divided out (measured: −0.03/−0.02/−0.03 %, −0.05/−0.03/−0.02 %, −0.016/−0.009/+0.008 %)
        assert abs(lv["linear_rel"]) < 1e-3, (f, lv)
        assert abs(lv["exact_rel"]) < 3e-3, (f, lv)
        assert abs(lv["exact_over_linear_rel"]) < 1e-3, (f, lv)
    # the levels spread apart as the curve says: 0.75 faster than 0.25 by ~2 %, well beyond the bounds
    assert cmp["levels"]["0.75"]["measured_m_s"] / cmp["levels"]["0.25"]["measured_m_s"] - 1 > 0.015
    for p in cmp["profiles"]:
        # a 0.1 % level error over the front's travel X shifts the profile by 0.001·X, in ramp lengths
        # 0.001·X/(c0 τ): the profile's L1 beyond the linear law's may not exceed that
        x_front = cmp["c0_m_s"] * (p["time_s"] - 0.5 * cmp["ramp_s"])
        assert p["l1_rel"] - p["linear_l1_rel"] < 1e-3 * x_front / (cmp["c0_m_s"] * cmp["ramp_s"])


def test_a_linear_law_and_the_opposite_nonlinearity_fail_the_comparison(wave_100):
    """The same comparison with a wrong material: the linear law's run against the crystal's exact wave,
    and the samples against the exact wave of a linear curve and of the curve bent the other way."""
    for cmp in (_compare(wave_100, run="linear"), _compare(wave_100, ref=_linear_curve(wave_100["ref"])),
                _compare(wave_100, ref=_bent_the_other_way(wave_100["ref"]))):
        worst = max(abs(cmp["levels"][f]["exact_rel"]) for f in ("0.25", "0.75"))
        assert worst > 3e-3 * 3, worst  # far outside the 0.3 % bound (measured > 1 %)
    assert _compare(wave_100, ref=_bent_the_other_way(wave_100["ref"]))["regime"] == "fan"
    assert _compare(wave_100, ref=_linear_curve(wave_100["ref"]))["regime"] == "linear"


def _linear_run(entry, cubic, density, expected_m_s, seed=None):
    """run_wave of a config scene entry with the linear law (each element's rotated cubic C), its mesh,
    drive and time step as run_scene makes them."""
    from msdem.dem.parallel import SerialComm
    from msdem.scenes.core import run_wave
    from msdem.scenes.linear_reference import FixedSpeedLinearLaw
    from msdem.scenes.setup import scene_setup
    from msdem.scenes.spec import dem_settings
    from msdem.dem.model import max_wave_speed
    from msdem.elasticity import cubic_stiffness_pa, rotated_cubic_stiffness_pa

    sc = dem_settings({"dem": {"scenes": {"s": entry}}})["scenes"]["s"]
    setup = scene_setup(sc, seed if sc["seed"] is None else sc["seed"], SerialComm(), "allreduce")
    law = FixedSpeedLinearLaw(rotated_cubic_stiffness_pa(cubic, setup.rotations), density,
                              max_wave_speed(cubic_stiffness_pa(*cubic), density))
    return run_wave(law, "plate", sc["cells"], sc["size_nm"], velocity_m_s=sc["velocity_m_s"],
                    travel_fraction=sc["travel_fraction"], ramp_elements=sc["ramp_elements"],
                    expected_speed_m_s=expected_m_s, dt_safety=0.5 if sc["dt_safety"] is None else sc["dt_safety"],
                    dt_limit=sc["dt_limit"], mesh=setup.mesh), setup


def test_default_wave_scenes_resolve_their_ramps():
    """The issue's resolution bound on the default wave scenes: the linear law on the same mesh, drive and
    time step within 0.1 % of c0 at each level (over the probes the comparison uses: shock_100's before
    its characteristics cross). Their time step (0.9-0.92 of the eigenvalue limit) is what makes them
    pass: measured −0.006/−0.005/−0.008 % (wave_100), −0.069/−0.038/−0.033 % (shock_100); at the altitude
    estimate (Courant number 0.32) the same shock_100 mesh gives −0.30/−0.44/−0.07 %, and shock_poly's
    former 24x3x3 mesh with an 8-element ramp −0.65/−0.91/−0.25 %."""
    from msdem.dem.homogenize import uniaxial_strain_modulus
    from msdem.polycrystal import cubic_polycrystal
    from msdem.scenes.core import wave_speeds
    from msdem.scenes.lammps_reference import scene_reference
    from msdem.scenes.spec import dem_settings
    from msdem.scenes.uniaxial_strain import periodic_cell
    from msdem.scenes.wave_compare import compare_wave
    from msdem.scenes import simple_wave as sw
    from msdem.elasticity import rotated_cubic_stiffness_pa
    from msdem.tersoff import TersoffParams

    props = crystal_properties(POTENTIALS["paper_table2"])
    cubic = (props["C11"], props["C12"], props["C44"])
    rho = 8 * 28.0855 * 1.66053906660e-27 / (props["a0"] * 1e-10) ** 3
    c0 = float(np.sqrt(cubic[0] * 1e9 / rho))
    worst = {}
    for name in ("wave_100", "shock_100"):
        entry = SCENES[name]
        assert entry["dt_limit"] == "eigenvalue"
        lin, _ = _linear_run(entry, cubic, rho, c0)
        sc = dem_settings({"dem": {"scenes": {"s": entry}}})["scenes"]["s"]
        ref = scene_reference(sc, TersoffParams.from_lammps(POTENTIALS["paper_table2"]))
        wave = sw.simple_wave(ref["strain"], np.asarray(ref["stress_xx_GPa"]) * 1e9, density_kg_m3=rho,
                              piston_m_s=sc["velocity_m_s"], ramp_s=lin["ramp_s"])
        cmp = compare_wave(lin, lin, wave, rankine_hugoniot_m_s=c0, rankine_hugoniot_strain=-0.03,
                           strain=ref["strain"], stress_pa=np.asarray(ref["stress_xx_GPa"]) * 1e9)
        worst[name] = max(abs(lv["linear_rel"]) for lv in cmp["levels"].values())
        if name == "shock_100":  # the forming shock: levels before the crossing, a shock after it
            assert cmp["regime"] == "shock" and all(lv["planes"] == "simple wave" for lv in cmp["levels"].values())
    # the polycrystal: against √(M/ρ) of the same mesh and grains (the samples' static curve has this slope)
    tgt = (167.0, 65.0, 81.0)  # the targets, which the selected set fits exactly
    rho_si = 2329.07
    entry = SCENES["shock_poly"]
    sc = dem_settings({"dem": {"scenes": {"s": entry}}})["scenes"]["s"]
    theory = cubic_polycrystal(*tgt)["self_consistent"]
    lin, setup = _linear_run(entry, tgt, rho_si, wave_speeds(theory["B_GPa"], theory["G_GPa"], theory["E_GPa"],
                                                              rho_si)["plate"])
    m = uniaxial_strain_modulus(periodic_cell(setup.mesh, sc["cells"], sc["size_nm"]),
                                rotated_cubic_stiffness_pa(tgt, setup.rotations))["M_GPa"] * 1e9
    eps = np.linspace(-0.06, 0.0, 13)
    wave = sw.simple_wave(eps, m * eps, density_kg_m3=rho_si, piston_m_s=sc["velocity_m_s"], ramp_s=lin["ramp_s"])
    cmp = compare_wave(lin, lin, wave, rankine_hugoniot_m_s=wave.c0_m_s, rankine_hugoniot_strain=-0.03,
                       strain=eps, stress_pa=m * eps)
    worst["shock_poly"] = max(abs(lv["linear_rel"]) for lv in cmp["levels"].values())
    assert all(w < 1e-3 for w in worst.values()), worst


@pytest.fixture(scope="module")
def formed_shock():
    """A shock that forms: the paper's set at 300 m/s, a 2-element ramp, a 120-element body (X* = 310 nm,
    the ramp absorbed by 516 nm; probes to 900 nm), on config shock_100's time step (0.92 of the eigenvalue
    limit: stable through the formed shock and its ringing). config's shock_100 is the same with a
    12-element ramp over 560 elements (X* = 1.86 µm, absorbed by 3.10 µm, probes to 4.2 µm)."""
    return _raw("paper_table2", (120, 1, 1), 2.0, 300.0, **_dt(SCENES["shock_100"]))


def test_formed_shock_runs_at_rankine_hugoniot(formed_shock):
    cmp = _compare(formed_shock)
    sh = cmp["shock"]
    assert cmp["regime"] == "shock" and sh is not None and sh["probes"] >= 3
    assert cmp["absorbed_m"] > cmp["crossing_m"] and sh["travel_after_crossing_m"] >= cmp["crossing_m"]
    assert abs(sh["rankine_hugoniot_rel"]) < 5e-3, sh  # the bound (measured +0.04 %; −0.34 % at dt 0.32 h/c0)
    # the shock is faster than every level of the linear law: +2 % over c0
    assert sh["measured_m_s"] > 1.015 * cmp["c0_m_s"]
    # its rise stays a few elements wide (the mesh, not the material, sets it: measured 1.5-1.7 elements at
    # Courant number 0.92, 3.2-3.3 at 0.32)
    assert all(w is not None and w < 6 * 10e-9 for w in sh["rise_width_m"])
    # the ringing behind it: the linear law rings too, from the mesh's dispersion of the 2-element ramp (measured
    # 0.055 J/m², 0.58 at Courant number 0.32); the shock adds to it (0.19 J/m², 0.68 at 0.32), a dissipative
    # shock would take 0.82 J/m² on this path
    assert sh["linear_ringing_energy_J_m2"] < sh["ringing_energy_J_m2"] < 2 * sh["dissipation_on_path_J_m2"]
    # a linear law forms no shock: its half level runs at c0 (the mesh), 2 % short of Rankine–Hugoniot
    assert abs(cmp["levels"]["0.5"]["linear_m_s"] / sh["rankine_hugoniot_m_s"] - 1) > 0.015
    # and the opposite nonlinearity none either
    other = _compare(formed_shock, ref=_bent_the_other_way(formed_shock["ref"]))
    assert other["regime"] == "fan" and other["shock"] is None


# LAMMPS's Si.tersoff is left out at 500 m/s: its uniaxial-strain σ_xx(ε) stops rising near −5 %
# ([100]: −6.4 GPa at −5 %, −4.2 to −6.3 GPa beyond; [110] similar), a lattice instability, so the
# front splits into an elastic precursor and a slower wave and no single Rankine–Hugoniot jump applies
# (measured: RH has no root within −17 % along [100]; the DEM front is 77 % and 131 % off along [110], [111])
CASES = [(pot, v) for pot in sorted(POTENTIALS) for v in (100.0, 300.0, 500.0, -300.0)
         if not (pot == "lammps_Si" and v == 500.0)]


@pytest.mark.slow
@pytest.mark.parametrize("hkl", [[1, 0, 0], [1, 1, 0], [1, 1, 1]])
@pytest.mark.parametrize("pot, velocity", CASES)
def test_shocks_match_rankine_hugoniot(tmp_path, pot, hkl, velocity):
    _check(_shock(tmp_path, pot, hkl, velocity, cells=(40, 1, 1), ramp=12.0), velocity)
