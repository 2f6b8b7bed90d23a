"""The soak of benchmarks/soak.py, small: one DEM scene job under Snakemake (a toy Snakefile calling `msdem
dem-scene` as the scene rule does) SIGKILLed, its whole process tree, at a seeded random moment after its
first checkpoint, then the recovery of docs/errors.md: the result equals an uninterrupted run's bit for bit
(`msdem regress --exact`), which a perturbed summary fails; nothing half-written is left. And
`snakemake --unlock` without the run's --configfile leaves its per-stage settings as they were."""

import copy
import importlib.util
import json
import random
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import yaml

from msdem.report.regress import compare_exact, compared_count

ROOT = Path(__file__).resolve().parents[2]
_spec = importlib.util.spec_from_file_location("soak", ROOT / "benchmarks" / "soak.py")
soak = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(soak)

SCENE = {"kind": "tension", "cells": [2, 2, 2], "size_nm": [20, 20, 20], "increments": 1, "deform_steps": 2,
         "stabilize_steps": 300, "max_stabilize_steps": 300}  # 3 increments of 302 macro steps: ~2.5 s,
# so a kill up to 1 s after the first checkpoint (step 5) lands mid-run (32-step increments ran in 0.25 s)
CONFIG = {"reference": "config/reference/silicon.yaml", "potential": "config/potentials/paper_table2.tersoff",
          "targets": {"source": "tabulated"},
          "dem": {"seed": 3, "checkpoint_every": 5, "sample": {"cells": 1, "fmax_eV_A": 1e-6}, "scenes": {"t": SCENE}}}
SNAKEFILE = f"""
    rule all:
        input: "results/dem/t/summary.json"
    rule dem_scene:
        output: "results/dem/{{scene}}/summary.json"
        log: "results/logs/dem_{{scene}}.log"
        shell: "{sys.executable} -m msdem.cli dem-scene --config c.yaml --scene {{wildcards.scene}} "
               "--potential config/potentials/paper_table2.tersoff --outdir results/dem/{{wildcards.scene}} "
               "--resume > {{log}} 2>&1"
    """


def toy_pipeline(folder: Path) -> Path:
    folder.mkdir()
    (folder / "config").symlink_to(ROOT / "config")
    (folder / "c.yaml").write_text(yaml.safe_dump(CONFIG))
    (folder / "Snakefile").write_text(textwrap.dedent(SNAKEFILE))
    (folder / "docs").mkdir()
    (folder / "docs" / "errors.md").symlink_to(ROOT / "docs" / "errors.md")
    return folder


def summary_like() -> dict:
    """A report summary.json's shape: scenes in a list and by kind, wall times, a NaN, an integer."""
    return {"properties": {"a0": 5.431, "C11": 167.03}, "rule_wall_s": {"fit": 12.0},
            "tension": [{"name": "t48", "E_GPa": 162.9, "nu": 0.2255, "wall_s": 30.0, "setup_s": 1.0,
                         "resumed_from_step": 0, "macro_steps": 96, "exact_wave": None}],
            "waves": {"plate": {"scene": "plate", "measured_m_s": 8854.3, "probe_x_m": [1e-7, 2e-7],
                                "linear_reference_wall_s": 3.0, "rel": float("nan"), "front": "momentum"}}}


def test_exact_compare_finds_any_changed_value_and_ignores_wall_times(tmp_path):
    ref = summary_like()
    assert compare_exact(copy.deepcopy(ref), ref) == ([], True)
    timed = copy.deepcopy(ref)  # what measures the run, not its result
    timed["rule_wall_s"]["fit"], timed["tension"][0]["wall_s"], timed["tension"][0]["setup_s"] = 99.0, 1.5, 7.0
    timed["tension"][0]["resumed_from_step"], timed["waves"]["plate"]["linear_reference_wall_s"] = 40, 0.1
    assert compare_exact(timed, ref) == ([], True)
    cases = {"tension.0.nu": lambda s: s["tension"][0].update(nu=float(np.nextafter(0.2255, 1))),  # one ulp
             "waves.plate.probe_x_m.1": lambda s: s["waves"]["plate"]["probe_x_m"].__setitem__(
                 1, float(np.nextafter(2e-7, 0.0))),
             "tension.0.macro_steps": lambda s: s["tension"][0].update(macro_steps=96.0),  # int against float
             "waves.plate.front": lambda s: s["waves"]["plate"].update(front="half"),
             "waves.plate.rel": lambda s: s["waves"]["plate"].update(rel=0.0)}
    for key, perturb in cases.items():
        bad = copy.deepcopy(ref)
        perturb(bad)
        rows, ok = compare_exact(bad, ref)
        assert not ok and [(r["key"], r["status"]) for r in rows] == [(key, "DIFFERENT")], key
    gone = copy.deepcopy(ref)
    del gone["properties"]["C11"]
    gone["properties"]["C12"] = 64.0
    rows, ok = compare_exact(gone, ref)
    assert not ok and {r["key"]: r["status"] for r in rows} == {"properties.C11": "MISSING",
                                                                 "properties.C12": "NEW"}
    assert compared_count(ref, ref) == 13  # the 18 leaves less four wall times, the setup time and the resume step
    # the command line: exit 1 and the differing key named on the last line
    (tmp_path / "a.json").write_text(json.dumps(ref))
    bad = copy.deepcopy(ref)
    bad["properties"]["a0"] = float(np.nextafter(5.431, 6))
    (tmp_path / "b.json").write_text(json.dumps(bad))
    run = lambda a, b: subprocess.run([sys.executable, "-m", "msdem.cli", "regress", a, b, "--exact"],  # noqa: E731
                                      cwd=tmp_path, env=soak.tree_env(ROOT), capture_output=True, text=True,
                                      timeout=120)
    same, moved = run("a.json", "a.json"), run("b.json", "a.json")
    assert same.returncode == 0 and same.stdout.strip().splitlines()[-1] == "regression (exact): all 13 values equal"
    assert moved.returncode == 1
    assert moved.stdout.strip().splitlines()[-1] == "regression (exact): 1 of 13 values differ: properties.a0"


def test_the_kill_plan_is_seeded_and_distinct():
    scenes = [f"s{i}" for i in range(10)]
    plan = soak.kill_plan(scenes, 3, seed=33)
    assert plan == soak.kill_plan(scenes, 3, seed=33) and plan != soak.kill_plan(scenes, 3, seed=34)
    assert len({p["scene"] for p in plan}) == 3 and all(0.15 <= p["fraction"] <= 0.85 for p in plan)


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux /proc")
def test_a_scene_killed_mid_run_resumes_to_the_uninterrupted_result(tmp_path):
    env = {**soak.tree_env(ROOT), "NUMBA_NUM_THREADS": "1"}
    cmd = ["snakemake", "--cores", "1", "all"]
    plain = toy_pipeline(tmp_path / "plain")
    res = soak.watched_run(cmd, plain, env, plain / "run.log")
    assert res["rc"] == 0, (plain / "run.log").read_text()[-2000:]

    killed = toy_pipeline(tmp_path / "killed")
    delay_s = round(random.Random(33).uniform(0.0, 1.0), 3)  # after the first checkpoint: a resume to test
    event = {"kind": "job", "needle": "dem-scene --config c.yaml --scene t ", "delay_s": delay_s,
             "after_file": "results/dem/t/checkpoint.pkl"}
    res = soak.watched_run(cmd, killed, env, killed / "run.log", [event])
    assert [e["kind"] for e in res["events"]] == ["job"], res  # it fired while the scene ran
    assert res["rc"] != 0 and len(res["events"][0]["killed_pids"]) >= 2  # the shell and msdem
    left = soak.disk_state(killed, "t")
    assert "summary.json" not in left["scene_files"] and "checkpoint.pkl" in left["scene_files"]
    unlock, rerun = soak.recovery_commands(killed / "docs" / "errors.md", [])
    assert subprocess.run(soak._snake_argv(unlock), cwd=killed, env=env, capture_output=True).returncode == 0
    res = soak.watched_run(rerun, killed, env, killed / "rerun.log")
    assert res["rc"] == 0, (killed / "rerun.log").read_text()[-2000:]
    step = soak.resumed_step((killed / "results" / "logs" / "dem_t.log").read_text())
    assert step is not None and step[1] > 0  # resumed from a checkpoint, not started afresh

    a = json.loads((killed / "results" / "dem" / "t" / "summary.json").read_text())
    b = json.loads((plain / "results" / "dem" / "t" / "summary.json").read_text())
    assert a["resumed_from_step"] == step[1] and b["resumed_from_step"] == 0
    rows, ok = compare_exact(a, b)
    assert ok, rows
    assert soak.stray_temporaries(killed / "results") == []


def test_unlock_without_the_configfile_keeps_the_runs_stage_settings(tmp_path):
    (tmp_path / "config").symlink_to(ROOT / "config")
    common = ["--snakefile", str(ROOT / "Snakefile"), "--directory", str(tmp_path)]
    def snake(*args):
        return subprocess.run([sys.executable, "-m", "snakemake", *common, *args], cwd=tmp_path,
                              env=soak.tree_env(ROOT), capture_output=True, text=True, timeout=300)

    dry = snake("-n", "--cores", "2", "all", "--configfile", str(ROOT / "config" / "ci.yaml"))
    assert dry.returncode == 0, dry.stderr[-2000:]
    files = sorted((tmp_path / "results" / "config").rglob("*.yaml"))
    before = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in files}
    assert len(files) > 3 and "starts: 40" in (tmp_path / "results" / "config" / "fit.yaml").read_text()
    unlock = snake("--unlock")  # the documented command as typed, no --configfile: config/config.yaml's settings
    assert unlock.returncode == 0 and "Unlocked" in unlock.stdout + unlock.stderr
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in files} == before


def test_the_documented_soak_numbers_are_those_recorded():
    """docs/errors.md's soak section quotes docs/data/soak_run.json (benchmarks/soak.py's record)."""
    rec = json.loads((ROOT / "docs" / "data" / "soak_run.json").read_text())
    text = (ROOT / "docs" / "errors.md").read_text().split("### Under load", 1)[1]
    text = " ".join(text.split())
    for run in rec["soak_runs"]:
        assert run["completed"] and run["regress_exact"]["equal"]
        assert all(v["equal"] for v in run["scene_summaries_exact"].values())
        assert f"in {run['wall_s']:.0f} s" in text or f"and {run['wall_s']:.0f} s" in text
        for scene in run["scenes"].values():
            assert f"{scene['resumed_from']['macro_step']} of {scene['macro_steps']}" in text
    race = rec["race"]
    loser, winner = sorted(race["invocations"], key=lambda r: r["wall_s"])
    assert loser["rc"] == 1 and "LockException:" in loser["lock_lines"] and winner["rc"] == 0
    assert f"refused after {loser['wall_s']:.1f} s" in text and f"pipeline ({winner['wall_s']:.0f} s)" in text
    assert race["regress_exact"]["equal"] and f"{race['regress_exact']['compared']} values" in text
    n = sum(v["compared"] for v in rec["soak_runs"][-1]["scene_summaries_exact"].values())
    assert f"summaries ({n})" in text
