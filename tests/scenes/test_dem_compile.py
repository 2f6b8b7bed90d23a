"""`msdem dem-compile` (rule dem_compile) leaves a scene nothing to compile.

Each command runs in a fresh process with its own empty numba cache folder (NUMBA_CACHE_DIR), as in
a fresh clone. The scenes after dem-compile must add no compiled specialization to the cache: a
kernel dem-compile missed, or called with other argument types than a scene, would be compiled and
written there by the scene (then on the pipeline's critical path). Both at one thread, as the
pipeline's default dem.threads (rule dem_compile takes the scenes' thread count: one thread runs the
serial relax loop, more the prange loop, each compiled on first use)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
POT = str(ROOT / "config" / "potentials" / "paper_table2.tersoff")

CONFIG = {
    "dem": {
        "sample": {"cells": 1, "fmax_eV_A": 1.0e-4},
        "scenes": {
            "tension_6": {"kind": "tension", "cells": [1, 1, 1], "size_nm": [10, 10, 10], "increments": 1},
            "plate_384": {"kind": "plate", "cells": [16, 2, 2], "size_nm": [80, 10, 10], "ramp_elements": 2},
            "tension_6_shared": {"kind": "tension", "cells": [1, 1, 1], "size_nm": [10, 10, 10], "increments": 2,
                                 "strain_max": 0.02, "path": "monotonic", "coupling_mode": "shared",
                                 "coupling_tol": 1.0e-3},
        },
    },
}


def _msdem(args, env):
    proc = subprocess.run([sys.executable, "-m", "msdem.cli", *args], capture_output=True, text=True, env=env,
                          cwd=ROOT)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def _compiled(cache: Path) -> dict:
    """Compiled-code files in the cache and their sizes (a new specialization adds or grows one)."""
    return {str(p.relative_to(cache)): p.stat().st_size for p in cache.rglob("*.nbc")}


@pytest.mark.slow
def test_scenes_after_dem_compile_compile_nothing(tmp_path):
    cache = tmp_path / "numba"
    env = {**os.environ, "NUMBA_CACHE_DIR": str(cache), "PYTHONPATH": str(ROOT)}
    config = tmp_path / "config.yaml"
    config.write_text(yaml.safe_dump(CONFIG))
    stage = tmp_path / "dem.yaml"  # as the pipeline's dem stage config (results/config/dem.yaml): no scenes
    stage.write_text(yaml.safe_dump({"dem": {k: v for k, v in CONFIG["dem"].items() if k != "scenes"}}))
    props = tmp_path / "properties.json"  # the paper's set (LAMMPS, Table 1 'calculated')
    props.write_text(json.dumps({"a0": 5.432, "C11": 165.6, "C12": 63.4, "C44": 78.1}))
    out = tmp_path / "numba_cache.json"
    _msdem(["dem-compile", "--config", str(stage), "--output", str(out), "--threads", "1"], env)
    record = json.loads(out.read_text())
    # without scenes every kernel family (it compiled no shared ones before: each shared scene paid for them)
    assert record["compiled"] == ["tension", "plate", "shared", "thermal"] and record["wall_s"] > 0
    before = _compiled(cache)
    assert any("relax_batch" in name for name in before), sorted(before)
    for scene in ("tension_6", "plate_384", "tension_6_shared"):
        _msdem(["dem-scene", "--config", str(config), "--scene", scene, "--potential", POT, "--properties",
                str(props), "--outdir", str(tmp_path / scene), "--threads", "1"], env)
        assert json.loads((tmp_path / scene / "summary.json").read_text())["scene"] == scene
    assert _compiled(cache) == before
