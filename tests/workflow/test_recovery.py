"""Recovery after `kill -9` of Snakemake: two DEM scene jobs under Snakemake (a toy Snakefile in a temporary
folder, calling `msdem dem-scene` as the scene rule does), Snakemake killed while both run: the jobs stop
at once (msdem/parent_watch.py; they had kept running and holding the cores), and the command that
docs/errors.md gives ("After a killed Snakemake") finishes the pipeline, the scenes resuming from their
checkpoints."""

import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parents[2]
SCENE = {"kind": "tension", "cells": [2, 2, 2], "size_nm": [20, 20, 20], "increments": 1, "deform_steps": 2,
         "stabilize_steps": 60, "max_stabilize_steps": 60}  # 3 increments of 62 macro steps (at 32 a scene could end
# before the other one's first checkpoint once the kernels got faster: 1 run in 7 failed)
CONFIG = {"reference": "config/reference/silicon.yaml", "potential": "config/potentials/paper_table2.tersoff",
          "targets": {"source": "tabulated"},
          "dem": {"seed": 2, "checkpoint_every": 5, "sample": {"cells": 1, "fmax_eV_A": 1e-6},
                  "scenes": {"t1": SCENE, "t2": SCENE}}}


def documented_recovery() -> str:
    """The command of docs/errors.md's "After a killed Snakemake" section (its indented code line)."""
    text = (ROOT / "docs" / "errors.md").read_text()
    section = text.split("### After a killed Snakemake", 1)[1].split("\n#", 1)[0]
    lines = [ln.strip() for ln in section.splitlines() if ln.startswith("    snakemake")]
    assert len(lines) == 1, section
    return lines[0]


def session_processes(sid: int) -> list[str]:
    """The command lines of the live processes of session `sid` (zombies excluded)."""
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            if int(fields[3]) == sid and fields[0] != "Z":
                out.append(stat.with_name("cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace"))
        except (OSError, IndexError, ValueError):
            continue
    return out


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux /proc and pidfd")
def test_killed_snakemake_leaves_no_running_job_and_the_documented_command_recovers(tmp_path):
    (tmp_path / "config").symlink_to(ROOT / "config")
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(CONFIG))
    (tmp_path / "Snakefile").write_text(textwrap.dedent(f"""
        rule all:
            input: expand("results/dem/{{scene}}/summary.json", scene=["t1", "t2"])
        rule dem_scene:
            output: "results/dem/{{scene}}/summary.json"
            log: "results/logs/dem_{{scene}}.log"
            shell: "{sys.executable} -m msdem.cli dem-scene --config c.yaml --scene {{wildcards.scene}} "
                   "--potential config/potentials/paper_table2.tersoff --outdir results/dem/{{wildcards.scene}} "
                   "--resume > {{log}} 2>&1"
        """))
    env = {**os.environ, "NUMBA_NUM_THREADS": "1"}
    snake = subprocess.Popen([sys.executable, "-m", "snakemake", "--cores", "2", "all"], cwd=tmp_path, env=env,
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    try:
        ckpts = [tmp_path / "results" / "dem" / s / "checkpoint.pkl" for s in ("t1", "t2")]
        deadline = time.time() + 600  # a cold numba cache compiles the kernels first
        while not all(c.exists() for c in ckpts) and snake.poll() is None and time.time() < deadline:
            time.sleep(0.05)
        assert snake.poll() is None, "Snakemake ended before it could be killed; make the scenes longer"
        jobs = [c for c in session_processes(snake.pid) if c.startswith(f"{sys.executable} -m msdem.cli dem-scene")]
        assert len(jobs) == 2, jobs  # both scenes running (their shells besides)
        os.kill(snake.pid, signal.SIGKILL)
        snake.wait()
        deadline = time.time() + 10
        while (left := session_processes(snake.pid)) and time.time() < deadline:
            time.sleep(0.05)
        assert left == [], f"orphaned jobs still running after Snakemake was killed: {left}"
    finally:
        try:
            os.killpg(snake.pid, signal.SIGKILL)  # whatever is left of that session
        except ProcessLookupError:
            pass
    assert not any((tmp_path / "results" / "dem" / s / "summary.json").exists() for s in ("t1", "t2"))
    for s in ("t1", "t2"):
        assert "has exited: stopping this job" in (tmp_path / "results" / "logs" / f"dem_{s}.log").read_text()
    command = documented_recovery()
    assert command == "snakemake --unlock && snakemake --cores 2 all --rerun-incomplete"
    blocked = subprocess.run([sys.executable, "-m", "snakemake", "--cores", "2", "all"], cwd=tmp_path, env=env,
                             capture_output=True, text=True, timeout=300)
    assert blocked.returncode != 0 and "locked" in blocked.stdout + blocked.stderr  # why the command unlocks
    runner = f"{sys.executable} -m snakemake"
    proc = subprocess.run(["bash", "-c", command.replace("snakemake", runner)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=900)
    assert proc.returncode == 0, proc.stderr[-3000:]
    for s in ("t1", "t2"):
        summary = json.loads((tmp_path / "results" / "dem" / s / "summary.json").read_text())
        log = (tmp_path / "results" / "logs" / f"dem_{s}.log").read_text()
        step = [int(m) for m in re.findall(r"resuming from \S+ at macro step (\d+)", log)]
        assert len(step) == 1 and step[0] == summary["resumed_from_step"] > 0  # not started afresh
        assert summary["macro_steps"] == 3 * (SCENE["deform_steps"] + SCENE["stabilize_steps"])
