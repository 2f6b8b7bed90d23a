"""report.md's thermal section (msdem/report/thermal.py, issue 31): E(T) and ν(T) at 0, 300 and 900 K, each with
its statistical error beside the self-consistent estimate of the samples' own constants at T; a temperature of
the three that the run has no scene for is named, not silently dropped.

The summaries are the scene summaries' fields the section reads, with the values the default run's selected set
gave (results/dem/tension_poly6_{0,300,900}K/summary.json of fc6ac42 + config/config.yaml's 900 K scene)."""

import math

import pytest

from msdem.report.thermal import EXPECTED_TEMPERATURES_K, missing_temperatures, thermal_rows, thermal_section


def _cold():
    return {"kind": "tension", "elements": 6, "seed": 31, "scene_potential": "selected", "E_GPa": 163.2539,
            "nu": 0.225136, "wall_s": 1.28, "sample": {"cells": 1}, "a0_A": 5.431,
            "bounds": {"self_consistent": {"E_GPa": 164.7205, "nu": 0.222693}},
            "linear_mesh": {"E_GPa": 163.2470, "nu": 0.225173}}


def _hot(t, e, e_err, e_fit_err, nu, nu_err, a, a_err, sc, lin, consts, consts_err, ns, wall):
    return {"kind": "tension", "elements": 6, "seed": 31, "scene_potential": "selected", "E_GPa": e,
            "E_error_GPa": e_err, "E_fit_error_GPa": e_fit_err, "nu": nu, "nu_error": nu_err, "wall_s": wall,
            "thermal": {"temperature_K": t, "atoms": 64, "a_T_A": a, "a_T_error_A": a_err, "noise_to_signal": ns,
                        "mean_temperature_K": t * 1.01, "constants_GPa": consts, "constants_error_GPa": consts_err,
                        "self_consistent": sc, "linear_mesh": lin}}


def _scenes():
    return {
        "tension_poly6_0K": _cold(),
        "tension_poly6_300K": _hot(300.0, 158.6488, 3.0085, 3.7205, 0.245039, 0.010029, 5.443027, 8.16e-5,
                                   {"E_GPa": 157.5908, "E_error_GPa": 0.4735, "nu": 0.224581, "nu_error": 0.001229},
                                   {"E_GPa": 156.1754, "nu": 0.2265}, {"C11": 160.106, "C12": 62.993, "C44": 77.540},
                                   {"C11": 0.387, "C12": 0.414, "C44": 0.385}, 0.0583, 16.1),
        "tension_poly6_900K": _hot(900.0, 155.1201, 9.0091, 9.1203, 0.240678, 0.045462, 5.468377, 2.271e-4,
                                   {"E_GPa": 143.9903, "E_error_GPa": 1.1274, "nu": 0.231436, "nu_error": 0.003188},
                                   {"E_GPa": 142.6798, "nu": 0.233881}, {"C11": 147.290, "C12": 60.392, "C44": 71.153},
                                   {"C11": 1.192, "C12": 1.082, "C44": 0.750}, 0.17452, 15.7),
    }


def _table_row(md, scene):
    lines = [ln for ln in md.splitlines() if f"| `{scene}` |" in ln]
    assert len(lines) == 1, md
    return [c.strip() for c in lines[0].strip("|").split("|")]


def test_the_900K_row_stands_with_its_errors_beside_the_self_consistent_estimate():
    rows, md = thermal_section(_scenes())
    assert [r["temperature_K"] for r in rows.values()] == list(EXPECTED_TEMPERATURES_K)
    assert missing_temperatures(rows) == [] and "No row at" not in md
    cells = _table_row(md, "tension_poly6_900K")
    # T, scene, atoms, a(T), E, E same mesh, E self-consistent, grain sampling, z, nu, nu same mesh,
    # nu self-consistent, z (nu), C(T), n/s
    assert cells[0] == "900" and cells[2] == "64" and cells[3] == "5.46838 ± 0.00023"
    assert cells[4] == "155.12 ± 9.12"  # the stated error: the larger of the propagated noise and the fit's residual
    assert cells[5] == "142.68" and cells[6] == "143.99 ± 1.13" and cells[7] == "–"  # no grain sampling recorded
    z = (155.1201 - 143.9903) / math.hypot(9.1203, 1.1274)
    assert rows["tension_poly6_900K"]["z_sc"] == pytest.approx(z, rel=1e-12) and cells[8] == f"{z:+.2f}" == "+1.21"
    assert cells[9] == "0.2407 ± 0.0455" and cells[11] == "0.2314 ± 0.0032"
    z_nu = (0.240678 - 0.231436) / math.hypot(0.045462, 0.003188)
    assert cells[12] == f"{z_nu:+.2f}"
    assert cells[13] == "147.3 ± 1.2, 60.4 ± 1.1, 71.2 ± 0.8" and cells[14] == "0.175"
    cold = _table_row(md, "tension_poly6_0K")  # 0 K: no statistical error, the relaxed constants' estimate
    assert cold[0] == "0" and cold[4] == "163.25" and cold[6] == "164.72" and cold[8] == "–"


def test_the_grain_sampling_spread_enters_the_comparison_with_the_infinite_polycrystal():
    """A scene that recorded its grains' sampling spread (msdem.scenes.run.grain_sampling_spread) is compared with
    the self-consistent estimate within the three errors combined; the column shows the spread."""
    scenes = _scenes()
    scenes["tension_poly6_900K"]["thermal"]["grain_sampling"] = {"E_std_GPa": 6.5, "nu_std": 0.012, "draws": 64,
                                                                  "E_mean_GPa": 146.2, "nu_mean": 0.2301}
    rows, md = thermal_section(scenes)
    z = (155.1201 - 143.9903) / math.hypot(9.1203, 1.1274, 6.5)
    assert rows["tension_poly6_900K"]["z_sc"] == pytest.approx(z, rel=1e-12)
    cells = _table_row(md, "tension_poly6_900K")
    assert cells[7] == "146.20 ± 6.50, 0.2301 ± 0.0120" and cells[8] == f"{z:+.2f}"
    z_nu = (0.240678 - 0.231436) / math.hypot(0.045462, 0.003188, 0.012)
    assert rows["tension_poly6_900K"]["z_sc_nu"] == pytest.approx(z_nu, rel=1e-12)


def test_a_missing_900K_scene_is_named_not_dropped():
    scenes = _scenes()
    del scenes["tension_poly6_900K"]
    rows, md = thermal_section(scenes)
    assert missing_temperatures(rows) == [900.0]
    assert "**No row at 900 K**" in md and "tension_poly6_900K" in md and "| 900 |" not in md
    assert "`tension_poly6_300K`" in md  # the rows the run has still stand


def test_a_thermal_scene_without_its_0K_twin_names_the_missing_0K_row():
    scenes = _scenes()
    del scenes["tension_poly6_0K"]
    rows, md = thermal_section(scenes)
    assert missing_temperatures(rows) == [0.0] and "**No row at 0 K**" in md
    # a 0 K tension of another mesh or seed is no twin
    rows, md = thermal_section({**scenes, "other_0K": {**_cold(), "seed": 7}})
    assert "other_0K" not in rows and "**No row at 0 K**" in md


def test_no_thermal_scene_no_section():
    assert thermal_section({"tension_poly6_0K": _cold()}) == ({}, "")
    assert thermal_rows({}) == {}


def test_a_900K_scene_whose_crystal_did_not_hold_is_named_with_its_reason():
    scenes = _scenes()
    del scenes["tension_poly6_900K"]
    reason = "zero_stress_lattice: no a(900 K) of the 64-atom sample in 12 Newton steps"
    held = {"tension_poly6_900K": {"kind": "tension", "not_held": {"temperature_K": 900.0, "atoms": 64,
                                                                   "reason": reason}}}
    rows, md = thermal_section(scenes, held)
    assert "**Not held at 900 K** (`tension_poly6_900K`, 64-atom samples)" in md and reason in md
    assert "No row at" not in md and "| 900 |" not in md and "`tension_poly6_300K`" in md
    rows, md = thermal_section({"tension_poly6_0K": _cold()}, held)  # the only thermal scene did not hold
    assert rows == {} and "**Not held at 900 K**" in md
