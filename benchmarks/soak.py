"""Soak and race runs of the CI pipeline (issue 33, item 5): kills at random moments, recovery, races.

    python benchmarks/soak.py --workdir /tmp/msdem_soak [--reference SUMMARY_JSON] [--seed 33] [--kills 3]
                              [--json-out docs/data/soak_run.json]

In fresh git worktrees of one commit (PYTHONPATH on the worktree, nothing of this checkout's results/ touched):
- `reference`: the CI pipeline uninterrupted (`snakemake all --cores 2 --quiet rules --configfile
  config/ci.yaml`, as .ci/run), or the summary.json given with --reference;
- `soak`: the same pipeline, with `--kills` scene jobs (rule dem_scene, drawn with a seeded RNG) each
  SIGKILLed, its whole process tree (Snakemake 9 runs jobs in its own process group, so the job's group
  is Snakemake's), at a random moment of its stepping: a uniform fraction (up to --fraction-max) of the
  reference run's stepping time after the scene's first checkpoint appeared (a scene that ends first is
  replaced by another not yet run); and Snakemake itself SIGKILLed once during a stability MD job (the
  LAMMPS children of msdem/stability/isolate.py) and once during a scene. After each kill: what was left
  on disk (the scene's folder, stray temporary files, locks, incomplete markers) and the processes still
  alive in the run's session; then the recovery of docs/errors.md ("After a killed Snakemake", with the
  run's --configfile), until the pipeline completes; each killed scene's log says where it resumed;
- `race`: two Snakemake invocations of the CI command started at the same moment on one results folder:
  their exit codes and what each printed about the lock; the loser rerun afterwards when it refused;
then `compare_exact` (msdem regress --exact) of each result with the reference: every value of
summary.json equal, bit for bit (wall times and resume steps left out). One JSON document (stdout and
--json-out). The pure parts (process tree, kill plan, disk state) are used by tests/workflow/test_soak.py.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import random
import re
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:  # msdem from this checkout (its regression check), installed or not
    sys.path.insert(1, str(ROOT))
CI_COMMAND = ["snakemake", "all", "--cores", "2", "--quiet", "rules", "--configfile", "config/ci.yaml"]
RESUMED = re.compile(r"resuming from (\S+) at macro step (\d+)")


# ---- processes (Linux /proc) -------------------------------------------------------------------------


def process_table() -> dict[int, dict]:
    """{pid: {"ppid", "sid", "state", "argv"}} of the live processes (zombies left out)."""
    out = {}
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
            argv = [a.decode(errors="replace") for a in stat.with_name("cmdline").read_bytes().split(b"\0") if a]
        except (OSError, IndexError, ValueError):
            continue
        if fields[0] != "Z":
            out[int(stat.parent.name)] = {"ppid": int(fields[1]), "sid": int(fields[3]), "state": fields[0],
                                          "argv": argv}
    return out


def descendants(table: dict, pid: int) -> list[int]:
    """`pid` and every live process below it, parents first."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop(0)
        if p in table or p == pid:
            out.append(p)
            todo += [c for c, info in table.items() if info["ppid"] == p]
    return [p for p in out if p in table]


def session(table: dict, sid: int) -> list[dict]:
    """The live processes of session `sid`: [{"pid", "argv"}]."""
    return [{"pid": p, "argv": " ".join(i["argv"])[:300]} for p, i in sorted(table.items()) if i["sid"] == sid]


def job_shell(table: dict, snake_pid: int, needle: str) -> int | None:
    """The shell of the job of Snakemake `snake_pid` whose command line contains `needle`, once the
    command below it runs (the shell alone is not yet the job); None when there is none."""
    for pid, info in table.items():
        if info["ppid"] == snake_pid and needle in " ".join(info["argv"]):
            if any(c["ppid"] == pid for c in table.values()):
                return pid
    return None


def scene_needle(scene: str) -> str:
    """What the dem_scene rule's shell line holds for `scene`."""
    return f"dem-scene --config results/config/scenes/{scene}.yaml --scene {scene} "


def kill_tree(pids) -> list[int]:
    """SIGKILL each pid; those it reached."""
    hit = []
    for p in pids:
        try:
            os.kill(p, signal.SIGKILL)
            hit.append(p)
        except ProcessLookupError:
            pass
    return hit


# ---- the plan and what a kill leaves --------------------------------------------------------------------


def kill_plan(scenes, n: int, seed: int, low: float = 0.15, high: float = 0.85) -> list[dict]:
    """`n` distinct scenes drawn with random.Random(seed), each with the fraction of its wall time at
    which to kill it (uniform in [low, high])."""
    rng = random.Random(seed)
    chosen = rng.sample(sorted(scenes), n)
    return [{"scene": s, "fraction": round(rng.uniform(low, high), 3)} for s in chosen]


def benchmark_wall_s(tsv) -> float | None:
    """The wall time (column `s`) of a Snakemake benchmark TSV, or None when there is none."""
    try:
        with open(tsv) as fh:
            return float(next(csv.DictReader(fh, delimiter="\t"))["s"])
    except (OSError, StopIteration, KeyError, ValueError):
        return None


def stray_temporaries(folder) -> list[str]:
    """Temporary files of msdem.io_utils.atomic_path (`.<name>.XXXX.tmp…`) under `folder`."""
    folder = Path(folder)
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*.tmp*") if p.is_file())


def disk_state(workdir, scene: str | None = None) -> dict:
    """What is on disk: the scene's folder (files and sizes), stray temporary files under results/,
    Snakemake's lock files and incomplete markers."""
    workdir = Path(workdir)
    out = {"stray_temporaries": stray_temporaries(workdir / "results") if (workdir / "results").exists() else [],
           "locks": sorted(p.name for p in (workdir / ".snakemake" / "locks").glob("*")),
           "incomplete_markers": len(list((workdir / ".snakemake" / "incomplete").glob("*")))}
    if scene is not None:
        d = workdir / "results" / "dem" / scene
        out["scene_files"] = {p.name: p.stat().st_size for p in sorted(d.iterdir())} if d.exists() else {}
    return out


def resumed_step(log_text: str) -> tuple[str, int] | None:
    """(checkpoint file, macro step) of the "resuming from … at macro step N" line of a scene log, or None."""
    m = RESUMED.search(log_text)
    return (m.group(1), int(m.group(2))) if m else None


def recovery_commands(docs_errors, extra_args) -> list[list[str]]:
    """The recovery of docs/errors.md ("After a killed Snakemake": `snakemake --unlock && snakemake …`),
    each command with `extra_args` (the killed run's --configfile) appended."""
    text = Path(docs_errors).read_text()
    section = text.split("### After a killed Snakemake", 1)[1].split("\n#", 1)[0]
    line = next(ln.strip() for ln in section.splitlines() if ln.startswith("    snakemake"))
    return [shlex.split(part) + list(extra_args) for part in line.split("&&")]


# ---- one Snakemake run, watched ----------------------------------------------------------------------


def _snake_argv(cmd: list[str]) -> list[str]:
    return [sys.executable, "-m", "snakemake", *cmd[1:]] if cmd[0] == "snakemake" else cmd


def watched_run(cmd, cwd, env, log_path, events=(), poll_s: float = 0.1, orphan_wait_s: float = 20.0,
                replace=None) -> dict:
    """Run `cmd` (a Snakemake command) in its own session, output to `log_path`, and carry out the first of
    `events` whose job comes: {"kind": "job", "needle", "delay_s"}: SIGKILL that job's process tree
    `delay_s` after its command started; {"kind": "snakemake", "needle", "delay_s"}: SIGKILL Snakemake
    itself `delay_s` after that job started, then wait up to `orphan_wait_s` for the session's processes
    to end and kill what is left (the orphans); with "after_file", the delay counts from when that file
    (relative to `cwd`) exists. One event per run: a killed job fails the run. An event whose "done_file"
    appears before it fired (its job ended first) is handed to `replace(event)`, which returns the event to
    watch instead (None: drop it); the missed ones are listed. Returns rc, wall_s, the event fired (its
    record), those not fired and those missed."""
    t0 = time.perf_counter()
    with open(log_path, "w") as log:
        proc = subprocess.Popen(_snake_argv(cmd), cwd=cwd, env=env, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)
    pending, done, seen_at, missed = [dict(e) for e in events], [], {}, []
    try:
        while proc.poll() is None:
            time.sleep(poll_s)
            if done or not pending:
                continue
            for k, ev in enumerate(list(pending)):
                if ev.get("done_file") and (Path(cwd) / ev["done_file"]).exists() and k not in seen_at:
                    missed.append(ev)
                    new = replace(ev) if replace else None
                    pending = [e for e in pending if e is not ev] + ([new] if new else [])
                    seen_at = {}
                    break
            table, now = process_table(), time.perf_counter()
            for k, ev in enumerate(pending):
                shell = job_shell(table, proc.pid, ev["needle"])
                if ev.get("after_file") and not (Path(cwd) / ev["after_file"]).exists():
                    shell = None
                if shell is None:
                    seen_at.pop(k, None)
                    continue
                seen_at.setdefault(k, now)
                if now - seen_at[k] >= ev["delay_s"]:
                    break
            else:
                continue
            rec = {**ev, "killed_after_s": round(now - seen_at[k], 2), "at_run_s": round(now - t0, 2),
                   "job": " ".join(table[shell]["argv"])[:400]}
            if ev["kind"] == "job":
                rec["killed_pids"] = kill_tree(descendants(table, shell))
            else:
                rec["alive_at_kill"] = [a["argv"][:160] for a in session(table, proc.pid)]
                os.kill(proc.pid, signal.SIGKILL)
                proc.wait()
                t_kill, alive = time.perf_counter(), session(process_table(), proc.pid)
                while alive and time.perf_counter() - t_kill < orphan_wait_s:
                    time.sleep(0.2)
                    alive = session(process_table(), proc.pid)
                rec["orphans"] = {"waited_s": round(time.perf_counter() - t_kill, 2), "processes": alive}
                rec["orphans_killed"] = kill_tree([a["pid"] for a in alive])
            done.append(rec)
            pending.pop(k)
        rc = proc.wait()
    finally:
        try:
            os.killpg(proc.pid, signal.SIGKILL)  # whatever a failure here left of that session
        except (ProcessLookupError, PermissionError):
            pass
    return {"command": " ".join(cmd), "rc": rc, "wall_s": round(time.perf_counter() - t0, 2), "events": done,
            "not_fired": pending, "missed": missed}


# ---- the three runs ---------------------------------------------------------------------------------


def worktree(repo, path, commit, patch=None) -> Path:
    """A fresh `git worktree add --detach` of `commit` at `path` (an old one there removed first), with
    `patch` (a `git diff` file, not yet committed) applied when given."""
    path = Path(path)
    if path.exists():
        subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force", str(path)], capture_output=True)
    subprocess.run(["git", "-C", str(repo), "worktree", "add", "--detach", str(path), commit], check=True,
                   capture_output=True)
    if patch:
        subprocess.run(["git", "-C", str(path), "apply", str(Path(patch).resolve())], check=True)
    return path


def remove_worktree(repo, path) -> None:
    subprocess.run(["git", "-C", str(repo), "worktree", "remove", "--force", str(path)], capture_output=True)
    subprocess.run(["git", "-C", str(repo), "worktree", "prune"], capture_output=True)


def tree_env(tree) -> dict:
    """The environment of a run in `tree`: msdem imported from it, numba on one thread per job's request."""
    return {**os.environ, "PYTHONPATH": str(tree), "PYTHONUNBUFFERED": "1"}


def exact(summary_path, reference_path) -> dict:
    """`msdem regress --exact` in process: {"equal", "compared", "differing": [rows]}."""
    from msdem.report.regress import compare_exact, compared_count

    run, ref = json.loads(Path(summary_path).read_text()), json.loads(Path(reference_path).read_text())
    rows, ok = compare_exact(run, ref)
    return {"equal": ok, "compared": compared_count(run, ref), "differing": rows}


def scenes_exact(tree, ref_tree, scenes) -> dict:
    """compare_exact of each scene's own results/dem/<scene>/summary.json (more than the report carries:
    the Cauchy-Born record, sample counters) with the reference run's: {scene: {"equal", "differing"}}."""
    out = {}
    for s in scenes:
        a, b = (Path(t) / "results" / "dem" / s / "summary.json" for t in (tree, ref_tree))
        if a.exists() and b.exists():
            r = exact(a, b)
            out[s] = {"equal": r["equal"], "compared": r["compared"], "differing": r["differing"]}
        else:
            out[s] = {"equal": False, "missing": [str(x) for x in (a, b) if not x.exists()]}
    return out


def scene_event(scene: str, fraction: float, window_s: float) -> dict:
    """The kill of `scene`'s job `fraction` × `window_s` after its first checkpoint appeared (so that the
    recovery has a checkpoint to resume from); missed when its summary.json comes first."""
    return {"kind": "job", "needle": scene_needle(scene), "target": scene, "fraction": fraction,
            "window_s": round(window_s, 3), "delay_s": round(fraction * window_s, 3),
            "after_file": f"results/dem/{scene}/checkpoint.pkl", "done_file": f"results/dem/{scene}/summary.json"}


def stepping_window_s(ref_tree, scene: str) -> float:
    """How long the reference run's `scene` stepped after its first checkpoint: (wall_s − setup_s) of its
    summary times the share of its macro steps after the first save; 2 s without a reference."""
    try:
        s = json.loads((Path(ref_tree) / "results" / "dem" / scene / "summary.json").read_text())
        every = 20  # dem.checkpoint_every of the CI config (the schema's default)
        return max((s["wall_s"] - s["setup_s"]) * max(s["macro_steps"] - every, 0) / s["macro_steps"], 0.2)
    except (OSError, TypeError, KeyError, ValueError, ZeroDivisionError):
        return 2.0


def soak_run(tree, plan, ref_tree, snakemake_kills, scenes, seed: int, fraction_max: float = 0.5, cmd=CI_COMMAND,
             max_phases: int = 12) -> dict:
    """The CI command with the planned kills, then the documented recovery until it completes. A planned
    scene that finished before its kill fired is replaced by another scene not yet run (drawn with
    random.Random(seed + 2)), so that len(plan) scene jobs are killed while the pipeline allows."""
    tree = Path(tree)
    env = tree_env(tree)
    configfile = cmd[cmd.index("--configfile"):cmd.index("--configfile") + 2] if "--configfile" in cmd else []
    unlock, rerun = recovery_commands(tree / "docs" / "errors.md", configfile)
    events = [{"kind": "snakemake", **k} for k in snakemake_kills]
    events += [scene_event(p["scene"], p["fraction"], stepping_window_s(ref_tree, p["scene"])) for p in plan]
    rng = random.Random(seed + 2)

    def replace(ev):
        if ev["kind"] != "job":
            return None
        planned = {e.get("target") for e in events}
        free = [s for s in scenes if s not in planned and not (tree / "results" / "dem" / s / "summary.json").exists()]
        if not free:
            return None
        new = scene_event(rng.choice(free), round(rng.uniform(0.0, fraction_max), 3), 0.0)
        new["window_s"] = round(stepping_window_s(ref_tree, new["target"]), 3)
        new["delay_s"] = round(new["fraction"] * new["window_s"], 3)
        new["replaces"] = ev["target"]
        events.append(new)
        return new

    phases, t0, pending = [], time.perf_counter(), list(events)
    command = list(cmd)
    for i in range(max_phases):
        if i > 0:
            ul = subprocess.run(_snake_argv(unlock), cwd=tree, env=env, capture_output=True, text=True)
            phases.append({"command": " ".join(unlock), "rc": ul.returncode,
                           "tail": ul.stdout[-300:] + ul.stderr[-300:]})
        res = watched_run(command, tree, env, tree / f"soak_phase{i}.log", pending, replace=replace)
        for ev in res["events"]:
            scene = ev["target"] if ev["kind"] == "job" else None
            ev["left_on_disk"] = disk_state(tree, scene)
            if scene:
                ev["log_tail"] = (tree / "results" / "logs" / f"dem_{scene}.log").read_text()[-600:]
        pending = res.pop("not_fired")
        phases.append(res)
        if res["rc"] == 0:
            res["never_fired"] = pending  # the pipeline completed before these kills came
            break
        command = rerun
    out = {"seed_plan": plan, "phases": phases, "wall_s": round(time.perf_counter() - t0, 2),
           "completed": bool(phases) and phases[-1].get("rc") == 0, "scenes": {}}
    killed = [ev["target"] for ph in phases for ev in ph.get("events", []) if ev["kind"] == "job"]
    for scene in killed:
        log = tree / "results" / "logs" / f"dem_{scene}.log"
        summ = tree / "results" / "dem" / scene / "summary.json"
        s = json.loads(summ.read_text()) if summ.exists() else {}
        r = resumed_step(log.read_text()) if log.exists() else None
        out["scenes"][scene] = {"resumed_from": r and {"file": r[0], "macro_step": r[1]},
                                     "summary_resumed_from_step": s.get("resumed_from_step"),
                                     "macro_steps": s.get("macro_steps"), "wall_s": s.get("wall_s"),
                                     "earlier_wall_s": s.get("earlier_wall_s")}
    out["after"] = disk_state(tree)
    return out


def race_run(tree, cmd=CI_COMMAND) -> dict:
    """Two invocations of `cmd` started together on one folder; the one that refused rerun afterwards."""
    tree = Path(tree)
    env = tree_env(tree)
    t0 = time.perf_counter()
    logs = [tree / f"race_{k}.log" for k in ("a", "b")]
    handles = [open(p, "w") for p in logs]
    procs = [subprocess.Popen(_snake_argv(cmd), cwd=tree, env=env, stdout=h, stderr=subprocess.STDOUT,
                              start_new_session=True) for h in handles]
    ends = [None, None]
    while any(e is None for e in ends):
        for k, p in enumerate(procs):
            if ends[k] is None and p.poll() is not None:
                ends[k] = time.perf_counter() - t0
        time.sleep(0.1)
    for h in handles:
        h.close()
    runs = []
    for k, p in enumerate(procs):
        text = logs[k].read_text()
        lock_lines = [ln for ln in text.splitlines() if "lock" in ln.lower()]
        runs.append({"rc": p.returncode, "wall_s": round(ends[k], 2), "output_lines": len(text.splitlines()),
                     "lock_lines": lock_lines[:5], "output_head": text[:800] if p.returncode else ""})
    out = {"command": " ".join(cmd), "invocations": runs}
    losers = [k for k, r in enumerate(runs) if r["rc"] != 0]
    if losers:
        t1 = time.perf_counter()
        proc = subprocess.run(_snake_argv(cmd), cwd=tree, env=env, capture_output=True, text=True)
        out["rerun"] = {"rc": proc.returncode, "wall_s": round(time.perf_counter() - t1, 2),
                        "nothing_to_do": "Nothing to be done" in proc.stdout + proc.stderr}
    out["after"] = disk_state(tree)
    out["wall_s"] = round(time.perf_counter() - t0, 2)
    return out


def scene_names(commit, configfile="config/ci.yaml") -> list[str]:
    """The scenes of `configfile` at `commit` of this repository."""
    import yaml

    text = subprocess.run(["git", "-C", str(ROOT), "show", f"{commit}:{configfile}"], capture_output=True, text=True,
                          check=True).stdout
    return list(yaml.safe_load(text)["dem"]["scenes"])


def write_doc(doc: dict, path) -> str:
    """The document as JSON text, written (atomically) to `path` when given: after each run, so that a
    failure later keeps what was measured."""
    text = json.dumps(doc, indent=1)
    if path:
        from msdem.io_utils import atomic_write_text

        atomic_write_text(path, text + "\n")
    return text


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--workdir", default="/tmp/msdem_soak", help="where the worktrees go")
    ap.add_argument("--commit", default="HEAD")
    ap.add_argument("--patch", default=None, help="a diff applied in every worktree (recorded with its sha256)")
    ap.add_argument("--reference", default=None, help="summary.json of an uninterrupted CI run of the same commit")
    ap.add_argument("--reference-tree", default=None,
                    help="that run's folder (its scenes' summaries time the kills and are compared too)")
    ap.add_argument("--seed", type=int, default=33)
    ap.add_argument("--kills", type=int, default=3, help="scene jobs to kill")
    ap.add_argument("--fraction-max", type=float, default=0.5,
                    help="a scene is killed at a uniform fraction in [0, this] of its stepping after its first "
                    "checkpoint (its reference run's time; a scene faster here may end first and is replaced)")
    ap.add_argument("--no-snakemake-kills", action="store_true")
    ap.add_argument("--only", choices=["soak", "race"], default=None)
    ap.add_argument("--keep", action="store_true", help="keep the worktrees")
    ap.add_argument("--json-out", default=None)
    a = ap.parse_args(argv)
    work = Path(a.workdir)
    work.mkdir(parents=True, exist_ok=True)
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", a.commit], capture_output=True, text=True,
                            check=True).stdout.strip()
    doc = {"commit": commit, "seed": a.seed, "fraction_max": a.fraction_max, "command": " ".join(CI_COMMAND),
           "cpus": os.cpu_count(),
           "started": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    if a.patch:
        import hashlib

        doc["patch"] = {"file": a.patch, "sha256": hashlib.sha256(Path(a.patch).read_bytes()).hexdigest(),
                        "files": re.findall(r"(?m)^\+\+\+ b/(\S+)", Path(a.patch).read_text())}
    trees = []
    try:
        if a.reference:
            ref_summary, ref_tree = Path(a.reference), Path(a.reference_tree) if a.reference_tree else None
            doc["reference"] = {"summary": str(ref_summary), "reused": True}
            if ref_tree:
                doc["reference"]["commit"] = subprocess.run(["git", "-C", str(ref_tree), "rev-parse", "HEAD"],
                                                            capture_output=True, text=True).stdout.strip()
                doc["reference"]["wall_s_rules"] = {  # the reference's scene jobs (Snakemake benchmark files)
                    f.stem: benchmark_wall_s(f) for f in sorted((ref_tree / "results/benchmarks/rules").glob("*.tsv"))}
        else:
            ref_tree = worktree(ROOT, work / "reference", commit, a.patch)
            trees.append(ref_tree)
            res = watched_run(CI_COMMAND, ref_tree, tree_env(ref_tree), ref_tree / "reference.log")
            ref_summary = ref_tree / "results" / "report" / "summary.json"
            doc["reference"] = {"rc": res["rc"], "wall_s": res["wall_s"], "reused": False}
            if res["rc"]:
                raise SystemExit(f"soak: the uninterrupted run failed (exit {res['rc']}): {ref_tree}/reference.log")
        ref_copy = work / "reference_summary.json"
        ref_copy.write_bytes(ref_summary.read_bytes())
        scenes = scene_names(commit)
        if a.only in (None, "soak"):
            tree = worktree(ROOT, work / "soak", commit, a.patch)
            trees.append(tree)
            plan = kill_plan(scenes, a.kills, a.seed, low=0.0, high=a.fraction_max)
            rng = random.Random(a.seed + 1)
            snake_kills = [] if a.no_snakemake_kills else [
                {"target": "stability_md", "needle": "msdem stability-md", "delay_s": round(rng.uniform(8.0, 20.0), 2)},
                {"target": "dem_scene", "needle": "msdem dem-scene", "delay_s": round(rng.uniform(5.0, 15.0), 2)}]
            doc["soak"] = soak_run(tree, plan, ref_tree, snake_kills, scenes, a.seed, a.fraction_max)
            doc["soak"]["regress_exact"] = exact(tree / "results" / "report" / "summary.json", ref_copy)
            if ref_tree:
                doc["soak"]["scene_summaries_exact"] = scenes_exact(tree, ref_tree, scenes)
            write_doc(doc, a.json_out)
        if a.only in (None, "race"):
            tree = worktree(ROOT, work / "race", commit, a.patch)
            trees.append(tree)
            doc["race"] = race_run(tree)
            doc["race"]["regress_exact"] = exact(tree / "results" / "report" / "summary.json", ref_copy)
            if ref_tree:
                doc["race"]["scene_summaries_exact"] = scenes_exact(tree, ref_tree, scenes)
    finally:
        if not a.keep:
            for t in trees:
                remove_worktree(ROOT, t)
    doc["finished"] = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
    print(write_doc(doc, a.json_out))
    runs = [doc[k] for k in ("soak", "race") if k in doc]
    ok = all(r["regress_exact"]["equal"] and all(v["equal"] for v in r.get("scene_summaries_exact", {}).values())
             for r in runs)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
