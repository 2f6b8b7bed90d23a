"""A DEM scene with thermal samples (issue 31): dem.scenes.<s>.temperature_K > 0 runs the scene on the
thermal back end; killed at a checkpoint and resumed it writes the uninterrupted run's summary bit for bit
(the samples' microstates and random streams are in the checkpoint); a scene whose expected stress noise
swamps its signal is refused in one line with the numbers."""

import json
import re

import pytest
from test_crystal_tension import POTENTIALS, crystal_properties

from msdem.errors import InputError
from msdem.report.regress import compare_exact

THERMAL = {"equilibration_ps": 0.5, "window_ps": 0.2, "lattice_ps": 3.0, "lattice_rel_tol": 1e-4, "constants_ps": 1.0}
SCENE = {"kind": "tension", "cells": [1, 1, 1], "size_nm": [10, 10, 10], "temperature_K": 300.0, "sample_cells": 2,
         "strain_max": 2e-3, "increments": 1, "stabilize_steps": 2}  # 3 increments of 4 macro steps


def _config(**scene):
    return {"dem": {"seed": 3, "sample": {"thermal": THERMAL}, "scenes": {"t": {**SCENE, **scene}}}}


@pytest.fixture(scope="module")
def props(tmp_path_factory):
    path = tmp_path_factory.mktemp("props") / "props.json"
    path.write_text(json.dumps(crystal_properties(POTENTIALS["paper_table2"])))
    return path


@pytest.fixture(scope="module")
def killed(tmp_path_factory, props):
    """The scene run with its checkpoints kept (as a killed run leaves them): (its summary, its arguments)."""
    import msdem.scenes.run as run

    args = (_config(), "t", POTENTIALS["paper_table2"], tmp_path_factory.mktemp("scene") / "out")
    mp = pytest.MonkeyPatch()
    mp.setattr(run._TimedCheckpointer, "clear", lambda self: None)
    try:
        first = run.run_scene(*args, checkpoint_every=5, resume=True, properties=props)
    finally:
        mp.undo()
    return first, args


def test_resumed_thermal_scene_equals_the_uninterrupted_one(tmp_path, killed, props):
    import msdem.scenes.run as run

    first, args = killed
    assert first["resumed_from_step"] == 0 and first["macro_steps"] == 12
    th = first["thermal"]
    assert th["temperature_K"] == 300.0 and th["atoms"] == 64 and th["a_T_A"] > first["a0_A"]
    assert abs(th["mean_temperature_K"] - 300.0) < 30.0 and th["windows"] == 6 * 13
    assert first["E_error_GPa"] > 0 and 0 < th["noise_to_signal"] < th["max_noise_to_signal"]
    from msdem.sample import thermal_backend

    thermal_backend._LATTICE_CACHE.clear()  # as a new process after a kill: a(T) found again from its seeded stream
    second = run.run_scene(*args, checkpoint_every=5, resume=True, properties=props)
    assert second["resumed_from_step"] == 10
    rows, ok = compare_exact(second, first)
    assert ok, rows
    # the thermostat's stream matters: another seed gives another result (the comparison can fail)
    other = run.run_scene({**_config(), "dem": {**_config()["dem"], "seed": 4}}, "t", POTENTIALS["paper_table2"],
                          tmp_path / "other", checkpoint_every=0, properties=props)
    assert other["stress_xx_GPa"] != first["stress_xx_GPa"]


def test_noise_swamping_the_signal_is_refused_with_the_numbers(tmp_path, props):
    from msdem.scenes.run import run_scene

    with pytest.raises(InputError) as exc:
        run_scene(_config(strain_max=2e-5), "t", POTENTIALS["paper_table2"], tmp_path, checkpoint_every=0,
                  properties=props)
    msg = str(exc.value)
    assert "\n" not in msg
    m = re.match(r"dem\.scenes\.t: thermal stress noise ([\d.e-]+) GPa \(64-atom samples at 300 K, 0\.2 ps windows: "
                 r"sigma_inst [\d.]+ GPa\) is ([\d.]+) of the signal ([\d.e-]+) GPa .*max_noise_to_signal = 0\.25", msg)
    assert m, msg
    noise, ratio, signal = (float(g) for g in m.groups())
    assert ratio > 0.25 and noise / signal == pytest.approx(ratio, rel=0.02)


def test_report_section_pairs_the_thermal_scene_with_its_0K_twin(killed, tmp_path, props):
    """E(T), nu(T) beside the same mesh and grains at 0 K, each against its own constants' estimates."""
    from msdem.report.thermal import stated_error, thermal_section
    from msdem.scenes.run import run_scene

    first, _ = killed
    cold = run_scene(_config(temperature_K=None, sample_cells=None), "t", POTENTIALS["paper_table2"], tmp_path,
                     checkpoint_every=0, properties=props)
    assert "thermal" not in cold and cold["seed"] == first["seed"]
    rows, md = thermal_section({"t0": cold, "t300": first})
    assert list(rows) == ["t0", "t300"] and rows["t0"]["temperature_K"] == 0 and rows["t300"]["temperature_K"] == 300
    th, r = first["thermal"], rows["t300"]
    assert r["sc_E_GPa"] == th["self_consistent"]["E_GPa"] and r["linear_mesh_E_GPa"] == th["linear_mesh"]["E_GPa"]
    err = stated_error(first)
    grains = th["grain_sampling"]  # the six-element mesh's spread over orientation draws, in the combined error
    assert grains["draws"] == 64 and grains["E_std_GPa"] > 1.0
    assert r["z_sc"] == pytest.approx((first["E_GPa"] - r["sc_E_GPa"])
                                      / (err ** 2 + r["sc_E_error_GPa"] ** 2 + grains["E_std_GPa"] ** 2) ** 0.5)
    assert rows["t0"]["linear_mesh_E_GPa"] == cold["linear_mesh"]["E_GPa"]
    # the samples' own constants soften with T: C11 at 300 K below the 0 K relaxed one
    assert th["constants_GPa"]["C11"] < crystal_properties(POTENTIALS["paper_table2"])["C11"]
    assert "## Thermal samples: E(T) and ν(T)" in md and "`t300`" in md and "`t0`" in md
    assert thermal_section({"t0": cold}) == ({}, "")


def test_a_1_m_s_wave_of_thermal_samples_is_refused(tmp_path, props):
    """The issue's example: 64-atom samples at 300 K under a 1 m/s plate wave, whose stress behind the front
    (rho c v0, ~0.02 GPa) is below one x-layer's window noise."""
    from msdem.scenes.run import run_scene

    cfg = {"dem": {"seed": 3, "sample": {"thermal": THERMAL}, "scenes": {"p": {
        "kind": "plate", "cells": [8, 1, 1], "size_nm": [80, 10, 10], "temperature_K": 300.0, "sample_cells": 2,
        "velocity_m_s": 1.0, "ramp_elements": 2}}}}
    with pytest.raises(InputError, match=r"^dem\.scenes\.p: thermal stress noise .* of the signal .* GPa \(rho c v0 at "
                                         r"1 m/s, c \d+ m/s, over the 6 elements of one x-layer\)"):
        run_scene(cfg, "p", POTENTIALS["paper_table2"], tmp_path, checkpoint_every=0, properties=props)


def test_a_scene_whose_crystal_does_not_hold_at_T_writes_its_reason(tmp_path, props, monkeypatch):
    """No zero-stress a(T) (the potential's crystal does not hold at T) is the scene's outcome, not a failure: its
    summary and netCDF file name the reason, and the report names it (tests/report/test_report_thermal.py)."""
    import xarray as xr

    import msdem.scenes.run as run
    from msdem.sample.thermal_expansion import CrystalNotHeld

    def no_lattice(*args, **kwargs):
        raise CrystalNotHeld("zero_stress_lattice: no a(300 K) of the 64-atom sample in 12 Newton steps")

    monkeypatch.setattr("msdem.scenes.setup.build_sample_law", no_lattice)
    out = tmp_path / "out"
    s = run.run_scene(_config(), "t", POTENTIALS["paper_table2"], out, properties=props)
    assert s["not_held"] == {"temperature_K": 300.0, "atoms": 64, "reason": s["not_held"]["reason"]}
    assert "no a(300 K)" in s["not_held"]["reason"] and "E_GPa" not in s
    assert json.loads((out / "summary.json").read_text()) == json.loads(json.dumps(s))
    with xr.open_dataset(out / "t.nc") as ds:
        assert "no a(300 K)" in ds.attrs["not_held"]


def test_grain_sampling_spread_vanishes_for_an_isotropic_crystal():
    """The spread of the same mesh's linear law over orientation draws (the finite polycrystal's error against
    the self-consistent estimate) is zero for an isotropic crystal (C11 − C12 = 2 C44: every draw is the same
    body) and several GPa for silicon's anisotropy on the six-element mesh."""
    from msdem.dem.parallel import SerialComm
    from msdem.scenes.run import grain_sampling_spread
    from msdem.scenes.setup import scene_setup
    from msdem.scenes.spec import dem_settings

    sc = dem_settings(_config())["scenes"]["t"]
    mesh = scene_setup(sc, 3, SerialComm(), "allreduce").mesh
    iso = grain_sampling_spread(sc, mesh, (165.0, 65.0, 50.0), seed=3, draws=8)
    assert iso["E_std_GPa"] < 1e-6 and iso["nu_std"] < 1e-9
    si = grain_sampling_spread(sc, mesh, (160.1, 63.0, 77.5), seed=3, draws=16)
    assert si["E_std_GPa"] > 2.0 and si["nu_std"] > 0.005 and si["draws"] == 16
