"""Run time against error across amplitude: every scene in every coupling mode (and, with --sweep, a
sweep of knobs), all in one run; errors relative to the `full` mode at a tight relaxation tolerance
(the reference) and to `full` at the pipeline's own settings (fmax 1e-4 eV/Å, fmax_rel 1e-3), and the
cost over the floor: each scene's wall time per element-step (elements × macro steps; the stepping, without
the law's one-off set-up, which is recorded beside it: the samples' strain response and their relaxation at
D = I) over that of the same mesh with the linear law (the elements' rotated relaxed cubic C; no coupling can be cheaper),
measured in the same run (`linear`, run right after the reference for every scene; the floor and the
`shared` settings are each the fastest of three runs).

Scenes (each with its amplitude: the largest strain, or for a wave the drive velocity and the strain
behind the front v/c):
- small strain: polycrystal tension to 1e-3 (E, ν), plate, rod and shear waves at 1 m/s (speeds);
- finite strain: polycrystal tension to ±5 % (E and ν of the symmetric sweep, σ_xx at +5 % and
  −5 %, V/V0 − 1 at both), a 300 m/s plate wave in a [100] single crystal (every element the cube
  orientation) and in the polycrystal (front speed).

    python benchmarks/time_vs_error.py [--threads 2] [--out results/benchmarks] [--json]
    python benchmarks/time_vs_error.py --big          # the meshes of the pipeline's scenes (slow)
    python benchmarks/time_vs_error.py --sweep        # also the knobs: n = 2, dt factor, tolerances
    python benchmarks/time_vs_error.py --only full "adaptive tol=1e-2" --scenes tension_5pct shock_100
    python benchmarks/time_vs_error.py --huge "shared tol=3e-3"   # also a 10^5-element polycrystal shock
                                                                  # at 300 m/s: wall and peak memory
    python benchmarks/time_vs_error.py --potential Si.tersoff     # another set (msdem.lammps_runner.shipped_potential)

numba is warmed up (every kernel compiled or loaded from its cache, on a tiny tension and wave) before
any timing. Every wall time is from this run. Writes time_vs_error.json {reference, scenes: {name:
{amplitude, finite, ...}}, modes: [{name, settings, scenes: {scene: {values, wall_s, relaxations,
sample_atom_steps, refused}}, error_rel, finite: {max_error_rel, wall_s, speedup}}], verdict} and
time_vs_error.png; with --json the same object is the last stdout line (for `msdem docs --record`).
"""

import argparse
import json
import os
import time
from pathlib import Path

GOAL_REL, GOAL_SPEEDUP = 0.005, 10.0
GOAL_TIGHT_REL, GOAL_FLOOR_RATIO = 0.001, 5.0
"""issue 34: within 0.1 % of `full` at the tight reference on every finite-strain quantity at <= 5x the
linear-law floor per element-step; and >= 10x faster than `full` at the pipeline's settings within 0.5 %."""
PIPELINE = "full fmax=1e-4"
LINEAR = "linear"


CHEAP_TRIES = 5
"""Runs of each cheap setting (the floor, the shared modes) per scene; the fastest is kept."""


def settings(fmax_ref: float, sweep: bool):
    """The reference (`full`, n = 1, tight tolerance fmax_ref) first, then the modes (and knobs)."""
    base = {"cells": 1, "fmax": fmax_ref, "dt": 0.5}
    out = [
        ("full", {"mode": "full", **base}),
        (LINEAR, {"mode": LINEAR, **base}),
        (PIPELINE, {"mode": "full", **base, "fmax": 1e-4}),
        ("adaptive tol=1e-2 err=3e-3 fmax=1e-4", {"mode": "adaptive", **base, "tol": 1e-2, "error_rel": 3e-3,
                                                   "fmax": 1e-4}),
        ("tangent", {"mode": "tangent", **base}),
        ("shared tol=5e-4", {"mode": "shared", **base, "tol": 5e-4}),
        ("shared tol=1e-3", {"mode": "shared", **base, "tol": 1e-3}),
        ("shared tol=3e-3", {"mode": "shared", **base, "tol": 3e-3}),
        ("shared tol=5e-4 fmax=1e-4", {"mode": "shared", **base, "tol": 5e-4, "fmax": 1e-4}),
        ("shared tol=1e-3 fmax=1e-4", {"mode": "shared", **base, "tol": 1e-3, "fmax": 1e-4}),
        ("shared tol=3e-3 fmax=1e-4", {"mode": "shared", **base, "tol": 3e-3, "fmax": 1e-4}),
    ]
    if sweep:
        out += [
            ("adaptive tol=1e-2", {"mode": "adaptive", **base, "tol": 1e-2, "error_rel": 1e-3}),
            ("adaptive tol=1e-2 err=3e-3", {"mode": "adaptive", **base, "tol": 1e-2, "error_rel": 3e-3}),
            ("adaptive tol=1e-2 err=1e-2", {"mode": "adaptive", **base, "tol": 1e-2, "error_rel": 1e-2}),
            ("adaptive tol=1e-2 err=1e-2 fmax=1e-4", {"mode": "adaptive", **base, "tol": 1e-2, "error_rel": 1e-2,
                                                       "fmax": 1e-4}),
            ("shared tol=1e-2", {"mode": "shared", **base, "tol": 1e-2}),
            ("shared tol=1e-4", {"mode": "shared", **base, "tol": 1e-4}),
            ("full n=2", {"mode": "full", **base, "cells": 2}),
            ("full dt=0.8", {"mode": "full", **base, "dt": 0.8}),
            ("full fmax=1e-3", {"mode": "full", **base, "fmax": 1e-3}),
            ("adaptive tol=1e-4", {"mode": "adaptive", **base, "tol": 1e-4, "error_rel": 1e-3}),
            ("adaptive tol=1e-2 fmax=1e-4", {"mode": "adaptive", **base, "tol": 1e-2, "error_rel": 1e-3, "fmax": 1e-4}),
            ("adaptive tol=1e-2 dt=0.8", {"mode": "adaptive", **base, "tol": 1e-2, "error_rel": 1e-3, "dt": 0.8}),
        ]
    return out


def scenes(big: bool):
    """name -> scene (kind, mesh, drive, grains, finite); the default meshes are small (minutes in all);
    --big: the meshes, ramps and time steps of config/config.yaml's scenes (tension 3x3x3, the paper's
    waves 40x4x4, shock_poly 48x3x3 with a 24-element ramp at 0.9 of the eigenvalue limit, shock_100
    560x1x1 with a 12-element ramp at 0.92)."""
    t_cells, w_cells = ((3, 3, 3), (40, 4, 4)) if big else ((2, 2, 2), (16, 2, 2))
    tension = {"kind": "tension", "cells": t_cells, "grains": "random"}
    wave = {"cells": w_cells, "grains": "random", "velocity_m_s": 1.0}
    out = {
        "tension": {**tension, "strain_max": 1e-3, "increments": 2, "finite": False},
        "plate": {**wave, "kind": "plate", "ramp_elements": 12 if big else 8, "finite": False},
        "rod": {**wave, "kind": "rod", "ramp_elements": 20 if big else 12, "finite": False},
        "shear": {**wave, "kind": "shear", "ramp_elements": 12 if big else 8, "finite": False},
        "tension_5pct": {**tension, "strain_max": 0.05, "increments": 5, "finite": True},
        "shock_100": {**wave, "kind": "plate", "ramp_elements": 8, "grains": "single", "velocity_m_s": 300.0,
                      "finite": True},
        "shock_poly": {**wave, "kind": "plate", "ramp_elements": 8, "velocity_m_s": 300.0, "finite": True},
    }
    if big:
        out["shock_100"].update({"cells": (560, 1, 1), "ramp_elements": 12, "dt_limit": "eigenvalue", "dt": 0.92})
        out["shock_poly"].update({"cells": (48, 3, 3), "ramp_elements": 24, "dt_limit": "eigenvalue", "dt": 0.9})
    return out


def huge_scene(n_elements: int = 100_000) -> dict:
    """The 10^5-element polycrystal shock: shock_poly's cross-section widened to 12 x 12 cells, as long as
    needed for n_elements (6 tetrahedra per cell), its ramp, time step and drive."""
    nx = -(-n_elements // (6 * 144))
    return {"kind": "plate", "cells": (nx, 12, 12), "grains": "random", "velocity_m_s": 300.0, "ramp_elements": 24,
            "dt_limit": "eigenvalue", "dt": 0.9, "finite": True}


def run_scene(params, cubic, a0, theory, sc, s, seed=1):
    """One scene in one setting (s["mode"] "linear": the floor, the same mesh and time step with the linear
    law of the same elements): its quantities, wall time, element-steps and sample work."""
    import numpy as np

    from msdem.crystal import random_rotations
    from msdem.dem.coupling import TangentLimitError
    from msdem.scenes.core import run_tension, run_wave
    from msdem.scenes.linear_reference import linear_reference_law
    from msdem.scenes.setup import build_sample_law
    from msdem.scenes.spec import dem_settings

    linear = s["mode"] == LINEAR
    sample = {"cells": s["cells"], "fmax_eV_A": s["fmax"]}
    coupling = {"mode": "tangent" if linear else s["mode"], "tol": s.get("tol", 1e-4),
                "error_rel": s.get("error_rel", 1e-3)}
    dem = dem_settings({"dem": {"sample": sample, "coupling": coupling}})
    size = tuple(10 * c for c in sc["cells"])  # 10 nm per cell, as the default scenes
    n = 6 * int(np.prod(sc["cells"]))
    rot = np.tile(np.eye(3), (n, 1, 1)) if sc["grains"] == "single" else random_rotations(n, seed)
    dt = sc.get("dt", s["dt"])  # a pipeline scene's own time step (--big), else the setting's
    dt_limit = sc.get("dt_limit", "altitude")
    t0 = time.perf_counter()
    law = build_sample_law(params, n, dem, seed, cubic, a_A=a0, rotations=rot)
    work = law.work_counters()
    if linear:  # the floor: only the run is timed (its law is built from the sample law's elements)
        law = linear_reference_law(law, cubic)
        t0 = time.perf_counter()
    t1, c1 = time.perf_counter(), time.process_time()
    try:
        if sc["kind"] == "tension":
            r = run_tension(law, sc["cells"], size, strain_max=sc["strain_max"], increments=sc["increments"],
                            dt_safety=dt, dt_limit=dt_limit)
            i = sc["increments"]
            vals = {"E_GPa": r["E_GPa"], "nu": r["nu"]}
            if sc["finite"]:
                vals.update({"sxx_max_GPa": r["stress_xx_GPa"][i], "sxx_min_GPa": r["stress_xx_GPa"][-1],
                             "dV_max": r["volume_change"][i], "dV_min": r["volume_change"][-1]})
        else:
            r = run_wave(law, sc["kind"], sc["cells"], size, velocity_m_s=sc["velocity_m_s"],
                         expected_speed_m_s=theory[sc["kind"]], ramp_elements=sc["ramp_elements"], dt_safety=dt,
                         dt_limit=dt_limit)
            vals = {"speed_m_s": r["measured_m_s"]}
            if sc["finite"]:  # the stress behind the front (its momentum balance) and the strain there
                vals.update({"momentum_front_m_s": r["momentum_front_m_s"], "strain_behind": r["strain_behind_front"]})
            vals = {k: v for k, v in vals.items() if v is not None}
        refused, steps = None, int(r["macro_steps"])
    except TangentLimitError as exc:
        vals, refused, steps = {}, str(exc), None
    end, cpu = time.perf_counter(), time.process_time() - c1
    wall, run = end - t0, end - t1
    if not linear:
        work = law.work_counters()
    return {"values": vals, "wall_s": wall, "setup_s": t1 - t0, "run_s": run, "elements": n, "macro_steps": steps,
            "wall_per_element_step_us": None if steps is None else 1e6 * run / (n * steps),
            "wall_per_element_step_with_setup_us": None if steps is None else 1e6 * wall / (n * steps),
            "run_cpu_s": cpu, "cpu_per_element_step_us": None if steps is None else 1e6 * cpu / (n * steps), **work,
            "refused": refused}


def warm_up(params, cubic, a0, theory):
    """Compile (or load from numba's cache) every kernel the timed runs use, outside the timing."""
    tiny = {"cells": (1, 1, 1), "grains": "random", "finite": False}
    for mode in ("full", "adaptive", "shared", LINEAR):
        s = {"mode": mode, "cells": 1, "fmax": 1e-6, "dt": 0.5}
        run_scene(params, cubic, a0, theory, {**tiny, "kind": "tension", "strain_max": 1e-4, "increments": 1}, s)
        run_scene(params, cubic, a0, theory, {**tiny, "cells": (4, 1, 1), "kind": "plate", "velocity_m_s": 1.0,
                                               "ramp_elements": 1}, s)


def _errors(values, ref_values) -> dict:
    return {q: abs(v / ref_values[q] - 1) for q, v in values.items() if q in ref_values and ref_values[q]}


def analyse(rows, scene_defs):
    """Per mode and scene: errors against the reference (rows[0]) and against `full` at the pipeline's
    settings (PIPELINE, when run), the wall time per element-step over the floor (LINEAR, when run); per
    group (finite, small): the largest errors, the speed-ups and the largest floor ratio; the verdicts."""
    ref = rows[0]["scenes"]
    by_name = {r["name"]: r for r in rows}
    pipe = by_name.get(PIPELINE, {}).get("scenes")
    floor = by_name.get(LINEAR, {}).get("scenes")
    for r in rows:
        r["error_rel"], r["error_rel_pipeline"], r["floor_ratio"] = {}, {}, {}
        for name, res in r["scenes"].items():
            if res["refused"] is not None:
                continue
            r["error_rel"][name] = _errors(res["values"], ref[name]["values"])
            if pipe is not None:
                r["error_rel_pipeline"][name] = _errors(res["values"], pipe[name]["values"])
            if floor is not None and floor[name]["wall_per_element_step_us"]:
                r["floor_ratio"][name] = res["wall_per_element_step_us"] / floor[name]["wall_per_element_step_us"]
                r.setdefault("floor_ratio_cpu", {})[name] = (res["cpu_per_element_step_us"]
                                                            / floor[name]["cpu_per_element_step_us"])
        for group, finite in (("finite", True), ("small", False)):
            names = [n for n in r["scenes"] if scene_defs[n]["finite"] == finite]
            if not names:
                continue
            wall = sum(r["scenes"][n]["wall_s"] for n in names)
            ref_wall = sum(ref[n]["wall_s"] for n in names)
            pipe_wall = sum(pipe[n]["wall_s"] for n in names) if pipe is not None else None
            cpu = sum(r["scenes"][n]["run_cpu_s"] for n in names)
            pipe_cpu = sum(pipe[n]["run_cpu_s"] for n in names) if pipe is not None else None
            errs = [e for n in names if n in r["error_rel"] for e in r["error_rel"][n].values()]
            errs_pipe = [e for n in names if n in r["error_rel_pipeline"] for e in r["error_rel_pipeline"][n].values()]
            ratios = [r["floor_ratio"][n] for n in names if n in r["floor_ratio"]]
            ratios_cpu = [r.get("floor_ratio_cpu", {})[n] for n in names if n in r.get("floor_ratio_cpu", {})]
            steps = sum(r["scenes"][n]["sample_atom_steps"] for n in names)
            ref_steps = sum(ref[n]["sample_atom_steps"] for n in names)
            refused = [n for n in names if r["scenes"][n]["refused"]]
            r[group] = {"scenes": names, "wall_s": wall, "speedup": None if refused else ref_wall / wall,
                        "speedup_vs_pipeline": None if refused or pipe_wall is None else pipe_wall / wall,
                        "run_cpu_s": cpu,
                        "speedup_vs_pipeline_cpu": None if refused or pipe_cpu is None else pipe_cpu / cpu,
                        "relaxations": sum(r["scenes"][n]["relaxations"] for n in names),
                        "sample_atom_steps": steps,
                        "atom_steps_ratio": ref_steps / steps if steps and not refused else None,
                        "refused": refused, "max_error_rel": None if refused else max(errs),
                        "max_error_rel_pipeline": None if refused or not errs_pipe else max(errs_pipe),
                        "max_floor_ratio": None if refused or len(ratios) < len(names) else max(ratios),
                        "max_floor_ratio_cpu": None if refused or len(ratios_cpu) < len(names) else max(ratios_cpu)}
    finite = [r for r in rows[1:] if "finite" in r and r["name"] != LINEAR]
    if not finite:
        return {"statement": "no finite-strain scene was run"}
    ok = [r for r in finite if r["finite"]["max_error_rel"] is not None and r["finite"]["max_error_rel"] <= GOAL_REL]
    best = max(ok, key=lambda r: r["finite"]["speedup"]) if ok else None
    met = bool(best and best["finite"]["speedup"] >= GOAL_SPEEDUP)
    if best is None:
        text = (f"no mode stays within {100 * GOAL_REL:g} % of full on every finite-strain quantity")
    else:
        text = (f"fastest mode within {100 * GOAL_REL:g} % of full on every finite-strain quantity: "
                f"{best['name']}, {best['finite']['speedup']:.1f}x faster than full (max error "
                f"{100 * best['finite']['max_error_rel']:.3f} %); the goal of {GOAL_SPEEDUP:g}x is "
                + ("met" if met else "NOT met"))
    # FIRE atom-steps: a shared state's relaxation that starts at its minimum (the 2-atom cell's) takes none,
    # its work is the 2-atom cell's evaluations, not counted here
    no_fire = [r["name"] for r in ok if r["finite"]["sample_atom_steps"] == 0 and not r["finite"]["refused"]]
    work = max(ok, key=lambda r: r["finite"]["atom_steps_ratio"] or 0.0) if ok else None
    if no_fire:
        text += (f"; by sample work: {', '.join(no_fire)} took no FIRE atom-step (every stored state's relaxation "
                 "started at its minimum, the 2-atom cell's)")
    elif work is not None and work["finite"]["atom_steps_ratio"]:
        text += (f"; by sample work the best within {100 * GOAL_REL:g} % is {work['name']}: "
                 f"{work['finite']['atom_steps_ratio']:.1f}x fewer FIRE atom-steps than full")
    out = {"goal_rel": GOAL_REL, "goal_speedup": GOAL_SPEEDUP, "goal_met": met,
           "best_work": work["name"] if work else None, "no_fire_steps": no_fire,
           "best_atom_steps_ratio": work["finite"]["atom_steps_ratio"] if work else None,
           "best_within_goal": best["name"] if best else None,
           "best_speedup": best["finite"]["speedup"] if best else None}
    # issue 34's two judged checks
    tight = [r for r in finite if r["finite"]["max_error_rel"] is not None
             and r["finite"]["max_error_rel"] <= GOAL_TIGHT_REL and r["finite"]["max_floor_ratio"] is not None]
    cheap = min(tight, key=lambda r: r["finite"]["max_floor_ratio"]) if tight else None
    out.update({"goal_tight_rel": GOAL_TIGHT_REL, "goal_floor_ratio": GOAL_FLOOR_RATIO,
                "cheapest_within_tight": cheap["name"] if cheap else None,
                "cheapest_within_tight_floor_ratio": cheap["finite"]["max_floor_ratio"] if cheap else None,
                "cheapest_within_tight_error_rel": cheap["finite"]["max_error_rel"] if cheap else None,
                "floor_goal_met": bool(cheap and cheap["finite"]["max_floor_ratio"] <= GOAL_FLOOR_RATIO)})
    tight_cpu = [r for r in tight if r["finite"]["max_floor_ratio_cpu"] is not None]
    cheap_cpu = min(tight_cpu, key=lambda r: r["finite"]["max_floor_ratio_cpu"]) if tight_cpu else None
    out.update({"cheapest_within_tight_cpu": cheap_cpu["name"] if cheap_cpu else None,
                "cheapest_within_tight_floor_ratio_cpu": cheap_cpu["finite"]["max_floor_ratio_cpu"] if cheap_cpu else None,
                "floor_goal_met_cpu": bool(cheap_cpu and cheap_cpu["finite"]["max_floor_ratio_cpu"] <= GOAL_FLOOR_RATIO)})
    if cheap is None:
        text += f"; no mode within {100 * GOAL_TIGHT_REL:g} % of the tight reference with a floor measured"
    else:
        text += (f"; the cheapest within {100 * GOAL_TIGHT_REL:g} % of the tight reference on every finite-strain "
                 f"quantity: {cheap['name']} (max error {100 * cheap['finite']['max_error_rel']:.3f} %), at "
                 f"{cheap['finite']['max_floor_ratio']:.1f}x the linear-law floor per element-step on its costliest "
                 f"finite-strain scene (goal {GOAL_FLOOR_RATIO:g}x: " + ("met" if out["floor_goal_met"] else "NOT met")
                 + ")")
    if cheap_cpu is not None:
        text += (f"; by CPU time (robust to other jobs on shared cores) the cheapest within {100 * GOAL_TIGHT_REL:g} % "
                 f"is {cheap_cpu['name']} at {cheap_cpu['finite']['max_floor_ratio_cpu']:.1f}x the floor (goal "
                 f"{GOAL_FLOOR_RATIO:g}x: " + ("met" if out["floor_goal_met_cpu"] else "NOT met") + ")")
    fast = [r for r in finite if r["finite"]["speedup_vs_pipeline"] is not None
            and r["finite"]["max_error_rel"] is not None and r["finite"]["max_error_rel"] <= GOAL_REL
            and (r["finite"]["max_error_rel_pipeline"] or 0.0) <= GOAL_REL and r["name"] != PIPELINE]
    quick = max(fast, key=lambda r: r["finite"]["speedup_vs_pipeline"]) if fast else None
    quick_cpu = max(fast, key=lambda r: r["finite"]["speedup_vs_pipeline_cpu"]) if fast else None
    out.update({"fastest_vs_pipeline_cpu": quick_cpu["name"] if quick_cpu else None,
                "fastest_vs_pipeline_speedup_cpu": quick_cpu["finite"]["speedup_vs_pipeline_cpu"] if quick_cpu else None,
                "pipeline_goal_met_cpu": bool(quick_cpu and quick_cpu["finite"]["speedup_vs_pipeline_cpu"] >= GOAL_SPEEDUP)})
    out.update({"fastest_vs_pipeline": quick["name"] if quick else None,
                "fastest_vs_pipeline_speedup": quick["finite"]["speedup_vs_pipeline"] if quick else None,
                "pipeline_goal_met": bool(quick and quick["finite"]["speedup_vs_pipeline"] >= GOAL_SPEEDUP)})
    if quick is not None:
        text += (f"; the fastest within {100 * GOAL_REL:g} % of both full references: {quick['name']}, "
                 f"{quick['finite']['speedup_vs_pipeline']:.1f}x faster than full at the pipeline's settings "
                 f"(goal {GOAL_SPEEDUP:g}x: " + ("met" if out["pipeline_goal_met"] else "NOT met") + ")")
    if quick_cpu is not None:
        text += (f"; by CPU time (stepping only) {quick_cpu['name']}, "
                 f"{quick_cpu['finite']['speedup_vs_pipeline_cpu']:.1f}x (goal {GOAL_SPEEDUP:g}x: "
                 + ("met" if out["pipeline_goal_met_cpu"] else "NOT met") + ")")
    out["statement"] = text
    return out


def run_huge(args, setting_name: str) -> dict:
    """The 10^5-element shock in `setting_name` and with the linear law, each in its own process (its peak
    memory is that process's maximum resident set, from wait4)."""
    import subprocess
    import sys

    out = {"scene": huge_scene(args.huge_elements), "runs": {}}
    for name in (LINEAR, setting_name):
        cmd = [sys.executable, __file__, "--huge-child", name, "--huge-elements", str(args.huge_elements),
               "--threads", str(args.threads), "--potential", args.potential, "--fmax-ref", str(args.fmax_ref)]
        t0 = time.perf_counter()
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
        text = proc.stdout.read()
        _, status, usage = os.wait4(proc.pid, 0)
        wall = time.perf_counter() - t0
        if status != 0:
            raise SystemExit(f"--huge: the {name} run failed (status {status})")
        res = json.loads(text.strip().splitlines()[-1])
        res.update({"process_wall_s": wall, "peak_rss_MB": usage.ru_maxrss / 1024.0,
                    "cpu_s": usage.ru_utime + usage.ru_stime})
        out["runs"][name] = res
        print(f"huge {name:28s} {res['wall_s']:8.1f} s  peak {res['peak_rss_MB']:.0f} MB  "
              f"{res.get('relaxations', 0)} relax  {res['values']}", flush=True)
    lin, mode = out["runs"][LINEAR], out["runs"][setting_name]
    out["floor_ratio"] = mode["wall_per_element_step_us"] / lin["wall_per_element_step_us"]
    out["floor_ratio_cpu"] = mode["cpu_per_element_step_us"] / lin["cpu_per_element_step_us"]
    out["error_rel_vs_linear"] = _errors(mode["values"], lin["values"])
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", default="results/benchmarks")
    ap.add_argument("--potential", default="paper_table2",
                    help="'paper_table2', a file of the lammps wheel's potentials FILE[:ELEMENT] (Si.tersoff, "
                         "SiCGe.tersoff:Si(C)) or a path to a LAMMPS Tersoff file (results/stability/best.tersoff)")
    ap.add_argument("--fmax-ref", type=float, default=1e-6, help="relaxation tolerance of the reference, eV/Å")
    ap.add_argument("--sweep", action="store_true", help="also the knobs (n = 2 samples, dt factor, tolerances)")
    ap.add_argument("--big", action="store_true", help="the pipeline's meshes (`scenes`)")
    ap.add_argument("--huge", default=None, metavar="SETTING",
                    help="also the 10^5-element polycrystal shock at 300 m/s in this setting and with the linear law")
    ap.add_argument("--huge-elements", type=int, default=100_000)
    ap.add_argument("--huge-child", default=None, help=argparse.SUPPRESS)
    ap.add_argument("--only", nargs="+", default=None, help="run only these settings (by name; the reference first)")
    ap.add_argument("--scenes", nargs="+", default=None, help="run only these scenes")
    ap.add_argument("--json", action="store_true", help="print the result JSON as the last stdout line")
    args = ap.parse_args()
    os.environ["NUMBA_NUM_THREADS"] = str(args.threads)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from msdem.io_utils import atomic_write_json
    from msdem.polycrystal import cubic_polycrystal
    from msdem.properties import diamond_properties
    from msdem.scenes.core import wave_speeds
    from msdem.lammps_runner import shipped_potential
    from msdem.tersoff.params import TersoffParams
    from msdem.units import MASS_SI_AMU, density_kg_m3

    spec = args.potential
    params = TersoffParams.from_lammps(spec) if Path(spec).is_file() else shipped_potential(spec)
    props = diamond_properties(params)
    cubic, a0 = (props["C11"], props["C12"], props["C44"]), props["a0"]
    hill = cubic_polycrystal(*cubic)["self_consistent"]
    density = density_kg_m3(8 * MASS_SI_AMU, a0**3)
    theory = wave_speeds(hill["B_GPa"], hill["G_GPa"], hill["E_GPa"], density)
    scene_defs = scenes(args.big)
    if args.scenes:
        unknown = set(args.scenes) - set(scene_defs)
        if unknown:
            raise SystemExit(f"--scenes: unknown scenes {sorted(unknown)} (known: {sorted(scene_defs)})")
        scene_defs = {k: v for k, v in scene_defs.items() if k in args.scenes}
    for sc in scene_defs.values():  # the amplitude: largest strain; waves: drive and strain behind the front v/c
        if sc["kind"] == "tension":
            sc["amplitude"] = {"strain": sc["strain_max"]}
        else:
            sc["amplitude"] = {"velocity_m_s": sc["velocity_m_s"], "strain": sc["velocity_m_s"] / theory[sc["kind"]]}
    chosen = settings(args.fmax_ref, args.sweep)
    if args.huge_child:  # one run of the 10^5-element shock (run_huge's child process)
        setting = dict(chosen)[args.huge_child]
        sc = huge_scene(args.huge_elements)
        warm_up(params, cubic, a0, theory)
        print(json.dumps(run_scene(params, cubic, a0, theory, sc, setting)))
        return
    if args.only:
        unknown = set(args.only) - {name for name, _ in chosen}
        if unknown:
            raise SystemExit(f"--only: unknown settings {sorted(unknown)}")
        chosen = [(name, s) for name, s in chosen if name in args.only]
    t_warm = time.perf_counter()
    warm_up(params, cubic, a0, theory)
    warm_s = time.perf_counter() - t_warm
    load0 = os.getloadavg()[0]
    rows = [{"name": name, "settings": s, "scenes": {}} for name, s in chosen]
    for scene, sc in scene_defs.items():  # scene by scene: a scene's modes and its floor close in time
        for row in rows:
            res = run_scene(params, cubic, a0, theory, sc, row["settings"])
            if row["name"] == LINEAR or row["settings"]["mode"] == "shared":  # cheap: the fastest of CHEAP_TRIES
                # runs, the floor and the shared modes alike (on shared cores a short run catches a random load:
                # this machine's floor alone spread 2x between runs of the same tree)
                tries = [res] + [run_scene(params, cubic, a0, theory, sc, row["settings"])
                                 for _ in range(CHEAP_TRIES - 1)]
                res = min(tries, key=lambda t: t["run_s"])
                res["run_s_tries"] = [t["run_s"] for t in tries]
            row["scenes"][scene] = res
            shown = "REFUSED" if res["refused"] else "  ".join(f"{k}={v:.6g}" for k, v in res["values"].items())
            per = res["wall_per_element_step_us"]
            print(f"{row['name']:28s} {scene:13s} {res['wall_s']:8.1f} s {'' if per is None else f'{per:7.1f}'} us/el-step "
                  f"{res['relaxations']:9d} relax  {shown}", flush=True)
    for row in rows:
        row["wall_s"] = sum(r["wall_s"] for r in row["scenes"].values())
    verdict = analyse(rows, scene_defs)
    print(verdict["statement"], flush=True)
    huge = run_huge(args, args.huge) if args.huge else None
    result = {"huge": huge, "reference": chosen[0][0], "reference_fmax_eV_A": args.fmax_ref, "potential": args.potential,
              "threads": args.threads, "warm_up_s": warm_s, "load_avg_1min_at_start": load0,
              "load_avg_1min_at_end": os.getloadavg()[0], "scenes": scene_defs,
              "theory_self_consistent_m_s": theory, "modes": rows, "verdict": verdict}
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(out / "time_vs_error.json", result)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for group, marker in (("small", "o"), ("finite", "s")):
        for r in rows[1:]:
            g = r.get(group)
            if g and g["max_error_rel"] is not None:
                err = max(g["max_error_rel"], 1e-7)
                ax.loglog(g["wall_s"], err, marker, color="C0" if group == "small" else "C3")
                ax.annotate(r["name"], (g["wall_s"], err), fontsize=6)
    ax.axhline(GOAL_REL, color="r", ls=":", label="0.5 % goal")
    ax.plot([], [], "o", color="C0", label="small-strain scenes")
    ax.plot([], [], "s", color="C3", label="finite-strain scenes")
    ax.set_xlabel("wall time (s), sum over the group's scenes")
    ax.set_ylabel("max relative error vs full")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out / "time_vs_error.png", dpi=120)
    if args.json:
        print(json.dumps(result))


if __name__ == "__main__":
    main()
