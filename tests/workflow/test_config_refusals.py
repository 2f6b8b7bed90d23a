"""Every value a scene would refuse is refused by the config check (msdem.config_check.check_config: the
schema, then msdem.scenes.spec.check_scene) before any job runs, in one line naming the key; and
inside `snakemake` a bad config or a failing job gives that one line on the console, no schema dump.

`test_every_scene_refusal_is_accounted_for` reads the raise statements of the scene and DEM code:
each is either generated here from a config value (CASES: validation refuses it, and the scene
code's own check refuses the same value) or exempt with the reason it cannot be known from the
config (EXEMPT). A new refusal in that code fails the test until it is put in one of the two."""

import ast
import copy
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from msdem.config import load_yaml
from msdem.config_check import check_config
from msdem.errors import InputError

ROOT = Path(__file__).resolve().parents[2]
SCENE_CODE = ["msdem/scenes/spec.py", "msdem/scenes/run.py", "msdem/scenes/core.py", "msdem/scenes/setup.py",
              "msdem/scenes/orientation.py", "msdem/scenes/lammps_reference.py",
              *sorted(str(p.relative_to(ROOT)) for p in (ROOT / "msdem" / "dem").glob("*.py"))]
BASE = {"dem": {"scenes": {
    "t": {"kind": "tension", "cells": [2, 2, 2], "size_nm": [20, 20, 20]},
    "p": {"kind": "plate", "cells": [8, 2, 2], "size_nm": [80, 20, 20], "ramp_elements": 4},
    "x": {"kind": "plate", "cells": [8, 1, 1], "size_nm": [80, 10, 10], "grains": "single", "velocity_m_s": 300},
}}}


def _scene_mesh(sc):
    from msdem.scenes.core import scene_mesh

    return scene_mesh(sc["kind"], tuple(sc["cells"]), sc["size_nm"])


def _orientation(sc):
    from msdem.scenes.orientation import check_orientation

    check_orientation(sc["orientation"], "orientation")


def _tension_path(sc):
    from msdem.scenes.core import tension_path

    tension_path(sc["strain_max"], sc["increments"], sc["path"])


def _voronoi(sc):
    from msdem.dem.mesh import voronoi_grains

    voronoi_grains(_scene_mesh({**sc, "size_nm": [20, 20, 20]}), sc["elements_per_grain"], 0)


def _rankine_hugoniot(sc):
    from msdem.scenes.lammps_reference import rankine_hugoniot

    rankine_hugoniot([-0.02, -0.01, 0.0], [20.0, 10.0, 0.0], 2330.0, sc["velocity_m_s"])


def _dt_safety(dem):
    from msdem.dem.model import DEM

    DEM(_scene_mesh(BASE["dem"]["scenes"]["t"]), None, dt_safety=dem["dt_safety"])


def _dt_limit(sc):
    from msdem.dem.model import DEM

    DEM(_scene_mesh(sc), None, dt_limit=sc["dt_limit"])


def _coupling(dem):
    from msdem.dem.coupling import SampleLaw

    SampleLaw(None, (165.0, 64.0, 79.0), mode=dem["coupling"]["mode"], tol=1e-4, error_rel=1e-3,
              tangent_max_strain=1e-3)


def _exchange(dem):
    from msdem.dem.parallel import SerialComm

    SerialComm().configure(_scene_mesh(BASE["dem"]["scenes"]["t"]), dem["parallel"]["exchange"])


def _scene(name, **values):
    """A change of scene `name`: (apply to a config, the filled scene entry with the change)."""
    def apply(cfg):
        cfg["dem"]["scenes"][name].update(values)

    def node(filled):
        return {**filled["scenes"][name], **values}
    return apply, node


def _dem(path, value):
    """A change of the dem block's key `path` (e.g. 'coupling.mode')."""
    *head, last = path.split(".")

    def apply(cfg):
        n = cfg["dem"]
        for k in head:
            n = n.setdefault(k, {})
        n[last] = value

    def node(filled):
        out = copy.deepcopy(filled)
        n = out
        for k in head:
            n = n[k]
        n[last] = value
        return out
    return apply, node


def _thermal(path, value):
    """Scene t with 64-atom thermal samples at 300 K, and the dem block's key `path` set to `value`."""
    apply_dem, node = _dem(path, value)

    def apply(cfg):
        cfg["dem"]["scenes"]["t"].update(temperature_K=300.0, sample_cells=2)
        apply_dem(cfg)
    return apply, node


#: raise site (file::function::message start) -> [(config change, validation's message, the scene code's
#: own refusal of the same value, its message)]
CASES = {
    "msdem/scenes/spec.py::check_scene::{}.strain_max: 0 applies no strain": [
        (_scene("t", strain_max=0), r"dem\.scenes\.t\.strain_max: 0 applies no strain", None, None)],
    "msdem/scenes/spec.py::check_scene::{}.strain_max: {} < 0 needs path: monotonic": [
        (_scene("t", strain_max=-0.01), r"dem\.scenes\.t\.strain_max: -0\.01 < 0 needs path: monotonic", None,
         None)],
    "msdem/scenes/spec.py::check_scene::{}.velocity_m_s: 0 drives no wave": [
        (_scene("p", velocity_m_s=0), r"dem\.scenes\.p\.velocity_m_s: 0 drives no wave", None, None)],
    "msdem/scenes/orientation.py::check_orientation::{}: [0, 0, 0] is not a direction": [
        (_scene("x", orientation=[0, 0, 0]), r"dem\.scenes\.x\.orientation: \[0, 0, 0\] is not a direction",
         _orientation, "[0, 0, 0] is not a direction")],
    "msdem/scenes/orientation.py::check_orientation::{}: expected three integers [h, k, l], ": [
        (_scene("x", orientation=[1, 0]), r"dem\.scenes\.x\.orientation: \[1, 0\] is too short", _orientation,
         "expected three integers"),
        (_scene("x", orientation=[1, 0.5, 0]), r"dem\.scenes\.x\.orientation\.1: 0\.5 is not of type 'integer'",
         _orientation, "expected three integers")],
    "msdem/scenes/core.py::tension_path::tension path {}: expected 'sweep' or 'monotonic'": [
        (_scene("t", path="zigzag"), r"dem\.scenes\.t\.path: 'zigzag' is not one of \['sweep', 'monotonic'\]",
         lambda sc: _tension_path({**sc, "strain_max": 1e-3, "increments": 2}), "expected 'sweep' or 'monotonic'")],
    "msdem/scenes/lammps_reference.py::rankine_hugoniot::velocity_m_s: 0 drives no front": [
        (_scene("x", velocity_m_s=0), r"dem\.scenes\.x\.velocity_m_s: 0 drives no wave", _rankine_hugoniot,
         "0 drives no front")],
    "msdem/dem/mesh.py::voronoi_grains::elements_per_grain = {}: expected a number >= 1": [
        (_scene("t", grains="voronoi", elements_per_grain=0.5),
         r"dem\.scenes\.t\.elements_per_grain: 0\.5 is less than the minimum of 1", _voronoi,
         "expected a number >= 1")],
    "msdem/dem/mesh.py::check::{}: element {} is degenerate (volume {})": [
        (_scene("t", size_nm=[20, 0, 20]), r"dem\.scenes\.t\.size_nm\.1: 0 is less than or equal to the minimum of 0",
         _scene_mesh, "is degenerate"),
        (_scene("t", size_nm=[20, -20, 20]), r"dem\.scenes\.t\.size_nm\.1: -20 is less than or equal to the minimum",
         None, None)],
    "msdem/dem/model.py::__init__::dt_safety = {} must lie in (0, 1): a fraction of the CFL": [
        (_dem("dt_safety", 1.0), r"dem\.dt_safety: 1\.0 is greater than or equal to the maximum of 1", _dt_safety,
         "must lie in")],
    "msdem/dem/model.py::__init__::dt_limit {}: expected one of {}": [
        (_scene("p", dt_limit="exact"), r"dem\.scenes\.p\.dt_limit: 'exact' is not one of \['altitude', 'eigenvalue'\]",
         _dt_limit, "expected one of")],
    "msdem/dem/coupling.py::__init__::coupling mode {}: expected one of {}": [
        (_dem("coupling.mode", "lazy"), r"dem\.coupling\.mode: 'lazy' is not one of", _coupling, "expected one of")],
    "msdem/dem/parallel.py::__init__::dem.parallel.exchange {}: expected one of {}": [
        (_dem("parallel.exchange", "p2p"), r"dem\.parallel\.exchange: 'p2p' is not one of", _exchange,
         "expected one of")],
    "msdem/scenes/spec.py::check_thermal_scene::{}.sample_cells: n = {} (dem.sample.cells) with {}": [
        (_scene("t", temperature_K=300.0), r"dem\.scenes\.t\.sample_cells: n = 1 \(dem\.sample\.cells\) with thermal "
         r"samples \(dem\.scenes\.t at 300 K\): expected >= 2", None, None)],
    "msdem/scenes/spec.py::check_thermal_scene::{}: {} with {}: expected 'full'": [
        (_thermal("coupling.mode", "adaptive"), r"dem\.coupling\.mode: 'adaptive' with thermal samples \(dem\.scenes\.t "
         r"at 300 K\): expected 'full'", None, None),
        (_scene("t", temperature_K=300.0, sample_cells=2, coupling_mode="shared"), r"dem\.scenes\.t\.coupling_mode: "
         r"'shared' with thermal samples \(dem\.scenes\.t at 300 K\): expected 'full'", None, None)],
    "msdem/scenes/spec.py::check_thermal_scene::dem.parallel.exchange: {} with {}: expected": [
        (_thermal("parallel.exchange", "halo"), r"dem\.parallel\.exchange: 'halo' with thermal samples .*'allreduce'",
         None, None)],
    "msdem/scenes/spec.py::check_thermal_scene::dem.sample.perturb_A: {} with {}: expected 0": [
        (_thermal("sample.perturb_A", 0.01), r"dem\.sample\.perturb_A: 0\.01 with thermal samples .*expected 0",
         None, None)],
    "msdem/dem/parallel.py::configure::dem.parallel.exchange {}: expected one of {}": [
        (_dem("parallel.exchange", "p2p"), r"dem\.parallel\.exchange: 'p2p' is not one of", _exchange,
         "expected one of")],
}

#: raise sites no config value decides, and why
EXEMPT = {
    "msdem/scenes/spec.py::scene_constants": "the properties JSON (an input file), not the config",
    "msdem/scenes/run.py::run_scene::dem.scenes: unknown scene": "the --scene argument of a command",
    "msdem/scenes/run.py::run_scene::dem.scenes.{}.potential: 'paper' needs": "the --potential argument",
    "msdem/scenes/run.py::run_scene::--vtu": "the --vtu flag of a command",
    "msdem/scenes/run.py::run_scene::--outdir": "the --outdir argument of a command (tests/dem/test_mpi.py)",
    "msdem/scenes/run.py::run_scene::{}: the linear rerun took dt": "an internal consistency check",
    "msdem/scenes/run.py::_crystal_reference": "the LAMMPS reference file given (an input file)",
    "msdem/scenes/core.py::run_wave::{} wave: the {} front reached only": "the dynamics: how far the front ran",
    "msdem/scenes/run.py::thermal_noise_check": "the thermal samples' stress noise, measured at the scene's start",
    "msdem/scenes/lammps_reference.py::oriented_supercell": "an internal consistency check of the supercell",
    "msdem/scenes/lammps_reference.py::_minimize": "LAMMPS's minimizer",
    "msdem/scenes/lammps_reference.py::lammps_crystal_curve": "the code's own call (mode stress or strain)",
    "msdem/scenes/lammps_reference.py::rankine_hugoniot::velocity_m_s: {} m/s needs": "the potential's curve",
    "msdem/dem/coupling.py::_check_tangent_range": "the dynamics: the strain an element reaches",
    "msdem/dem/homogenize.py": "the linear references' own meshes (periodic by construction)",
    "msdem/dem/mesh.py::check::{}: element {} is inverted": "a mesh file's node order (load_mesh): a scene's "
    "mesh is built right-handed, whatever the sign of size_nm (a negative one is refused as a size)",
    "msdem/dem/mesh.py::load_mesh": "a mesh file (the API's load_mesh; scenes build their meshes)",
    "msdem/dem/model.py::__init__::{} MPI ranks": "the launcher's rank count",
    "msdem/dem/model.py::__init__::rank {}": "an internal consistency check of the distributed law",
    "msdem/dem/model.py::_evaluate_halo": "the dynamics (DivergenceError)",
    "msdem/dem/model.py::evaluate": "the dynamics (DivergenceError)",
    "msdem/dem/model.py::_check_ranks_agree": "the dynamics of MPI ranks (DivergenceError)",
    "msdem/dem/model.py::_check": "the dynamics (DivergenceError)",
    "msdem/dem/parallel.py::get_comm": "the launcher and mpi4py (the --mpi flag)",
    "msdem/dem/parallel.py::device_for_rank": "the node's GPUs",
    "msdem/dem/parallel.py::__init__::partition": "the --partition flag",
    "msdem/dem/parallel.py::owned": "the code's own call order",
    "msdem/dem/parallel.py::__init__::halo exchange": "a mesh with orphan vertices (scene meshes have none)",
}


def _template(node) -> str:
    if isinstance(node, ast.Constant) and isinstance(node.value, str):
        return node.value
    if isinstance(node, ast.JoinedStr):
        return "".join(v.value if isinstance(v, ast.Constant) else "{}" for v in node.values)
    if isinstance(node, ast.BinOp):
        return _template(node.left) + _template(node.right)
    return "?"


def raise_sites() -> set[str]:
    """file::function::first 60 characters of the message of every `raise X("...")` in the scene code."""
    out = set()
    for rel in SCENE_CODE:
        for fn in ast.walk(ast.parse((ROOT / rel).read_text())):
            if isinstance(fn, ast.FunctionDef):
                for node in ast.walk(fn):
                    if isinstance(node, ast.Raise) and isinstance(node.exc, ast.Call) and node.exc.args:
                        out.add(f"{rel}::{fn.name}::{_template(node.exc.args[0])[:60]}")
    return out


def test_every_scene_refusal_is_accounted_for():
    sites = raise_sites()
    assert len(sites) > 30
    unaccounted = [s for s in sorted(sites) if not any(s.startswith(k) for k in [*CASES, *EXEMPT])]
    assert unaccounted == [], "a refusal neither generated from the config (CASES) nor exempt (EXEMPT)"
    stale = [k for k in [*CASES, *EXEMPT] if not any(s.startswith(k) for s in sites)]
    assert stale == [], "CASES/EXEMPT name a refusal the code no longer has"


@pytest.mark.parametrize("site, case", [(s, c) for s, cases in CASES.items() for c in cases],
                         ids=[f"{s.split('::')[0].split('/')[-1]}:{i}" for s, cases in CASES.items()
                              for i, _ in enumerate(cases)])
def test_validation_refuses_what_the_scene_code_refuses(site, case):
    from msdem.config import block_settings

    (apply, node), message, scene_check, scene_message = case
    cfg = copy.deepcopy(BASE)
    check_config(copy.deepcopy(cfg), "c.yaml")  # the base is valid
    apply(cfg)
    with pytest.raises(InputError, match=r"^c\.yaml: " + message) as refused:
        check_config(cfg, "c.yaml")
    assert "\n" not in str(refused.value)
    if scene_check is not None:  # the scene code refuses the same value itself: what the job would meet
        with pytest.raises((InputError, ValueError), match=re.escape(scene_message)):
            scene_check(node(block_settings(copy.deepcopy(BASE["dem"]), "dem")))


# ---- inside snakemake: the config's one line, and a failing job's ----------------------------------------------------
def _snakemake(workdir, *args, timeout=300):
    return subprocess.run([sys.executable, "-m", "snakemake", "--snakefile", str(ROOT / "Snakefile"), "--directory",
                           str(workdir), "--cores", "1", *args], cwd=workdir, capture_output=True, text=True,
                          timeout=timeout)


@pytest.mark.parametrize("text, line", [
    ("dem: {scenes: {s: {kind: plate, cells: [8, 2, 2], size_nm: [80, 20, 20], velocity_m_s: 1.0e6}}}\n",
     "run.yaml: dem.scenes.s.velocity_m_s: '1.0e6' is a string, a number is expected (YAML 1.1 reads an exponent "
     "number only with a dot and a signed exponent: write 1.0e+6)"),
    ("fit: {startz: 3}\n", "run.yaml: fit: unknown key 'startz' (expected one of: "),
    ("dem: {scenes: {s: {kind: tension, cells: [2, 2, 2], size_nm: [20, 20, 20], grains: single, "
     "orientation: [0, 0, 0]}}}\n", "run.yaml: dem.scenes.s.orientation: [0, 0, 0] is not a direction"),
])
def test_a_bad_config_is_one_line_under_snakemake(tmp_path, text, line):
    (tmp_path / "run.yaml").write_text(text)
    proc = _snakemake(tmp_path, "-n", "--configfile", str(tmp_path / "run.yaml"))
    assert proc.returncode == 1
    err = (proc.stdout + proc.stderr).strip().splitlines()
    assert len(err) == 1 and err[0].startswith(f"msdem: error: {tmp_path / line}"), err[:20]
    assert not (tmp_path / "results").exists()  # nothing written


def test_a_failing_jobs_one_line_reaches_the_console(tmp_path):
    """A scene job given a properties file without the elastic constants: its msdem line, not only
    Snakemake's CalledProcessError, is on the console."""
    shutil.copytree(ROOT / "config", tmp_path / "config")
    (tmp_path / "results" / "stability").mkdir(parents=True)
    shutil.copy(ROOT / "config" / "potentials" / "paper_table2.tersoff", tmp_path / "results/stability/best.tersoff")
    (tmp_path / "results" / "properties").mkdir()
    (tmp_path / "results/properties/best.json").write_text('{"a0": 5.43}')
    (tmp_path / "results" / "dem").mkdir()
    (tmp_path / "results/dem/numba_cache.json").write_text("{}")
    (tmp_path / "run.yaml").write_text(yaml.safe_dump({"dem": {"scenes": {"plate": BASE["dem"]["scenes"]["p"]}}}))
    proc = _snakemake(tmp_path, "--configfile", str(tmp_path / "run.yaml"), "--allowed-rules", "dem_scene",
                      "--quiet", "rules", "--", "results/dem/plate/summary.json")
    assert proc.returncode != 0
    expected = ("msdem: error: results/properties/best.json: no number for 'C11' "
                "(expected the JSON of `msdem properties --output`)")
    assert expected in proc.stderr.splitlines(), proc.stderr[-3000:]
    assert not (tmp_path / "results/dem/plate/summary.json").exists()


def test_config_files_pass_the_check():
    for name in ("config.yaml", "ci.yaml", "reference_run.yaml", "dft.yaml", "dft_ci.yaml"):
        check_config(load_yaml(ROOT / "config" / name), name)
