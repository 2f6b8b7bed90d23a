"""Stages talk through files: a scene reads the potential's constants from a properties JSON (and
imports no JAX), the screen's candidates come from a sub-command, the a0 search is one function."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest
import yaml

from msdem.tersoff import PAPER_TABLE2

POTENTIAL = "config/potentials/paper_table2.tersoff"
SCENE_CONFIG = {
    "dem": {"seed": 3, "sample": {"cells": 1},
            "scenes": {"t": {"kind": "tension", "cells": [1, 1, 1], "size_nm": [10, 10, 10], "increments": 2,
                             "deform_steps": 1, "stabilize_steps": 2}}},
}
#: runs `msdem dem-scene` in this interpreter, then reports which JAX modules were imported
RUN_AND_LIST = ("import sys; from msdem.cli import main; rc = main(sys.argv[1:]); "
                "print('JAX_MODULES', sorted(m for m in sys.modules if m == 'jax' or m.startswith('jax.'))[:5]); "
                "sys.exit(rc)")


def test_a_scene_reads_the_properties_json_and_imports_no_jax(tmp_path):
    from msdem.properties import equilibrium_lattice_constant
    from msdem.scenes.core import hill_average, wave_speeds

    a0 = equilibrium_lattice_constant(PAPER_TABLE2)
    props = {"a0": a0, "C11": 170.0, "C12": 60.0, "C44": 80.0}  # not the set's own: the scene must use these
    (tmp_path / "props.json").write_text(json.dumps(props))
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(SCENE_CONFIG))
    out = tmp_path / "t"
    proc = subprocess.run([sys.executable, "-c", RUN_AND_LIST, "dem-scene", "--config", str(tmp_path / "c.yaml"),
                           "--scene", "t", "--potential", POTENTIAL, "--properties", str(tmp_path / "props.json"),
                           "--outdir", str(out), "--threads", "1"], capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert "JAX_MODULES []" in proc.stdout, proc.stdout
    s = json.loads((out / "summary.json").read_text())
    assert s["a0_A"] == a0
    bounds = hill_average(170.0, 60.0, 80.0)
    assert s["bounds"] == json.loads(json.dumps(bounds))
    hill = bounds["hill"]
    assert s["theory_m_s"] == pytest.approx(wave_speeds(hill["B_GPa"], hill["G_GPa"], hill["E_GPa"],
                                                        s["density_kg_m3"]), rel=1e-12)
    assert s["theory_bounds_m_s"]["hill"] == s["theory_m_s"] and set(s["theory_bounds_m_s"]) == set(bounds)
    assert np.isfinite(s["E_GPa"]) and s["seed"] == 3  # dem.seed + index 0
    assert not list(out.glob("checkpoint*"))  # dem.checkpoint_every (20) applied, cleared at the end


def test_a_properties_json_without_the_constants_is_refused(tmp_path):
    (tmp_path / "props.json").write_text(json.dumps({"a0": 5.43, "C11": 167.0}))
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(SCENE_CONFIG))
    proc = subprocess.run([sys.executable, "-m", "msdem.cli", "dem-scene", "--config", str(tmp_path / "c.yaml"),
                           "--scene", "t", "--potential", POTENTIAL, "--properties", str(tmp_path / "props.json"),
                           "--outdir", str(tmp_path / "t")], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 2 and "no number for 'C12'" in proc.stderr and "Traceback" not in proc.stderr


def test_equilibrium_lattice_constant_is_the_zero_pressure_point_of_the_exact_path():
    """Numba a0 against the exact (JAX) dE/da of msdem.properties: zero at a0, of opposite signs around it."""
    from msdem.properties import diamond_properties, equilibrium_lattice_constant

    a0 = equilibrium_lattice_constant(PAPER_TABLE2)
    assert diamond_properties(PAPER_TABLE2)["a0"] == a0
    assert abs(diamond_properties(PAPER_TABLE2, a0)["dE_da"]) < 1e-10  # eV/Å
    assert diamond_properties(PAPER_TABLE2, a0 - 0.01)["dE_da"] < 0 < diamond_properties(PAPER_TABLE2, a0 + 0.01)["dE_da"]
    other = dataclasses.replace(PAPER_TABLE2, lam2=PAPER_TABLE2.lam2 * 0.98)  # another a0
    assert abs(equilibrium_lattice_constant(other) - a0) > 0.01


def test_stability_candidates_command(tmp_path):
    cands = [{"name": f"c{i}", "potential": f"results/fit/candidates/c{i}.tersoff", "loss": 1e-20 * i}
             for i in range(4)]
    (tmp_path / "cands.json").write_text(json.dumps(cands))
    (tmp_path / "fit.json").write_text(json.dumps({"paper_loss": 9.8e-4}))
    (tmp_path / "c.yaml").write_text(yaml.safe_dump({"stability": {"candidates": 2}}))
    proc = subprocess.run([sys.executable, "-m", "msdem.cli", "stability-candidates", "--config",
                           str(tmp_path / "c.yaml"), "--fit-candidates", str(tmp_path / "cands.json"), "--fit",
                           str(tmp_path / "fit.json"), "--output", str(tmp_path / "out.json")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    out = json.loads((tmp_path / "out.json").read_text())
    assert out == cands[:2] + [{"name": "paper", "potential": POTENTIAL, "loss": 9.8e-4}]


def test_the_rules_read_the_one_list_of_boundary_conditions():
    from msdem.stability import BCS, BOUNDARY_CONDITIONS

    assert BCS == ("xyz", "xy", "x", "none") and tuple(BOUNDARY_CONDITIONS) == BCS
    common = open("workflow/rules/common.smk").read()
    assert "from msdem.stability import BCS" in common
    for path in ("Snakefile", "workflow/rules/stability.smk", "workflow/rules/common.smk"):
        assert '"xyz", "xy"' not in open(path).read(), path
