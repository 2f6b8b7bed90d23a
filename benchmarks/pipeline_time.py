"""Wall time of `snakemake --cores N all` on fresh clones, commit beside commit (issue 16, item 5).

    python benchmarks/pipeline_time.py --commits d3410e4 HEAD [--cores 2] [--workdir /tmp/msdem_pipeline_time]

For each commit, one after the other on the same machine: `git clone` of this repository into the
work folder (a fresh tree: empty results/ and an empty numba cache, which lives in the tree's
__pycache__), `git checkout`, then `snakemake --cores N all` with PYTHONPATH on the clone. JAX's
compilation cache (~/.cache/msdem/jax) is shared by the runs and is reported as found before each
(a machine that never ran msdem starts cold: about 5 minutes more, measured on the first run here);
with --cold each commit's run gets an empty one of its own (<workdir>/<sha>.jax): a fresh machine, commit
beside commit.
From Snakemake's log: every job's start and end (seconds from the first job), and the milestones
- `fit`: the fit checkpoint done;
- `best_tersoff`: the stability screen's winner (stability_select) done;
- `paper_scenes`: the last of the paper's six scenes (PAPER_SCENES) done: the target of issue 16
  ("fit, screen and the six paper scenes");
- `all`: the last job done (report included).
Prints one line per commit, then one JSON line (for `msdem docs --record`).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import re
import subprocess
import sys
import time
from pathlib import Path

PAPER_SCENES = ("tension_384", "tension_384_large", "tension_3072", "plate", "rod", "shear")
STAMP = re.compile(r"^\[(\w{3} \w{3} +\d+ \d\d:\d\d:\d\d \d{4})\]$")
START = re.compile(r"^(?:local)?(?:rule|checkpoint) (\w+):$")
JOBID = re.compile(r"^\s+jobid: (\d+)$")
WILDCARDS = re.compile(r"^\s+wildcards: (.*)$")
FINISHED = re.compile(r"^Finished jobid: (\d+)")


def timeline(log_text: str) -> list[dict]:
    """Jobs of a Snakemake log: rule, wildcards, start_s and end_s from the first time stamp."""
    t = t0 = None
    jobs, order, pending = {}, [], None
    for line in log_text.splitlines():
        if m := STAMP.match(line):
            t = datetime.datetime.strptime(m.group(1), "%a %b %d %H:%M:%S %Y")
            t0 = t0 or t
        elif m := START.match(line):
            pending = {"rule": m.group(1), "wildcards": "", "start_s": (t - t0).total_seconds(), "end_s": None}
        elif (m := JOBID.match(line)) and pending is not None:
            jobs[m.group(1)] = pending
            order.append(m.group(1))
            last, pending = m.group(1), None
        elif (m := WILDCARDS.match(line)) and order:
            jobs[last]["wildcards"] = m.group(1)
        elif m := FINISHED.match(line):
            if m.group(1) in jobs:
                jobs[m.group(1)]["end_s"] = (t - t0).total_seconds()
    return [jobs[j] for j in order]


def milestones(jobs: list[dict]) -> dict:
    def end(pred):
        ends = [j["end_s"] for j in jobs if pred(j) and j["end_s"] is not None]
        return max(ends) if ends else None

    scene = lambda j: j["wildcards"].removeprefix("scene=")  # noqa: E731
    paper = [j for j in jobs if j["rule"] == "dem_scene" and scene(j) in PAPER_SCENES]
    return {"fit": end(lambda j: j["rule"] == "fit"),
            "best_tersoff": end(lambda j: j["rule"] == "stability_select"),
            "paper_scenes": end(lambda j: j in paper) if len(paper) == len(PAPER_SCENES) else None,
            "all": end(lambda j: True)}


def jax_cache_entries(env) -> int:
    d = Path(env.get("MSDEM_JAX_CACHE", Path.home() / ".cache" / "msdem" / "jax"))
    return sum(1 for _ in d.iterdir()) if d.is_dir() else 0


def run(commit: str, repo: Path, workdir: Path, cores: int, cold: bool = False) -> dict:
    sha = subprocess.run(["git", "rev-parse", commit], cwd=repo, capture_output=True, text=True, check=True).stdout.strip()
    subject = subprocess.run(["git", "log", "-1", "--format=%s", sha], cwd=repo, capture_output=True, text=True,
                             check=True).stdout.strip()
    tree = workdir / sha[:10]
    subprocess.run(["rm", "-rf", str(tree)], check=True)
    subprocess.run(["git", "clone", "--quiet", str(repo), str(tree)], check=True)
    subprocess.run(["git", "checkout", "--quiet", sha], cwd=tree, check=True)
    env = {**os.environ, "PYTHONPATH": str(tree)}
    if cold:
        jax_dir = workdir / f"{sha[:10]}.jax"
        subprocess.run(["rm", "-rf", str(jax_dir)], check=True)
        jax_dir.mkdir()
        env["MSDEM_JAX_CACHE"] = str(jax_dir)
    cache = jax_cache_entries(env)
    load = os.getloadavg()[0]
    t0 = time.perf_counter()
    proc = subprocess.run(["snakemake", "--cores", str(cores), "all"], cwd=tree, capture_output=True, text=True,
                          env=env)
    wall = time.perf_counter() - t0
    (workdir / f"{sha[:10]}.log").write_text(proc.stdout + proc.stderr)
    if proc.returncode != 0:
        raise SystemExit(f"{commit}: snakemake exit {proc.returncode}; log {workdir / (sha[:10] + '.log')}")
    jobs = timeline(proc.stdout + proc.stderr)
    return {"commit": sha, "subject": subject, "wall_s": wall, "cores": cores, "jax_cache_entries_before": cache,
            "load_avg_1min_before": load, "load_avg_1min_after": os.getloadavg()[0],
            "milestones_s": milestones(jobs), "jobs": jobs}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--commits", nargs="+", default=["HEAD"])
    ap.add_argument("--cores", type=int, default=2)
    ap.add_argument("--workdir", default="/tmp/msdem_pipeline_time")
    ap.add_argument("--cold", action="store_true", help="an empty JAX cache for each commit's run (a fresh machine)")
    args = ap.parse_args()
    repo = Path(__file__).resolve().parents[1]
    workdir = Path(args.workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    runs = []
    for commit in args.commits:
        r = run(commit, repo, workdir, args.cores, cold=args.cold)
        m = r["milestones_s"]
        print(f"# {r['commit'][:10]} {r['subject'][:60]}: all {r['wall_s']:.0f} s; fit {m['fit']}, best.tersoff "
              f"{m['best_tersoff']}, paper scenes {m['paper_scenes']}, last job {m['all']} s", file=sys.stderr)
        runs.append(r)
    print(json.dumps({"paper_scenes": list(PAPER_SCENES), "cold": args.cold, "runs": runs}))


if __name__ == "__main__":
    main()
