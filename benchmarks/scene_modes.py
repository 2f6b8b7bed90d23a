"""One pipeline's scenes rerun with another coupling mode, beside the mode they ran with (config/config.yaml's choice).

    python benchmarks/scene_modes.py --results /tmp/run/results --scenes plate rod shear [--mode shared --tol 1e-3]

For each scene, in one process after the other on the same potential (the run's results/stability/best.tersoff
and results/properties/best.json) and the scene's own stage config (results/config/scenes/<scene>.yaml):
`msdem dem-scene` as the run had it (`coupling_mode` as written there) and with `coupling_mode`/`coupling_tol`
replaced by --mode/--tol; a scene with a LAMMPS reference (results/dem/<scene>/lammps_reference.json) gets it.
Records the scenes' results (E, ν, wave speeds, strain behind the front) with their relative change, their
diagnostics (the linear-law and LAMMPS differences, the lateral stress) with their absolute change, the scenes'
own wall times (`wall_s` of the summary) and the samples relaxed. Numba's cache is warmed by a first, untimed run of each scene.
Prints one line per scene, then one JSON line (for `msdem docs --record`).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

import yaml

#: the scenes' results, compared relative to their value
QUANTITIES = ("E_GPa", "nu", "measured_m_s", "momentum_balance_m_s", "strain_behind_front")
#: their diagnostics, themselves relative differences (or a stress that should vanish, GPa): compared absolutely
DIAGNOSTICS = ("linear_reference_rel", "lammps_max_rel", "lateral_stress_max_GPa")


def run_scene(results: Path, scene: str, config: Path, outdir: Path) -> dict:
    ref = results / "dem" / scene / "lammps_reference.json"
    cmd = [sys.executable, "-m", "msdem.cli", "dem-scene", "--config", str(config), "--scene", scene,
           "--potential", str(results / "stability" / "best.tersoff"),
           "--properties", str(results / "properties" / "best.json"), "--outdir", str(outdir), "--threads", "1",
           *(["--lammps-reference", str(ref)] if ref.is_file() else [])]
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return json.loads((outdir / "summary.json").read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", required=True, type=Path, help="a pipeline's results/ folder")
    ap.add_argument("--scenes", nargs="+", required=True)
    ap.add_argument("--mode", default="shared")
    ap.add_argument("--tol", type=float, default=1e-3)
    args = ap.parse_args()
    rows = {}
    with tempfile.TemporaryDirectory(prefix="msdem_scene_modes_") as tmp:
        for scene in args.scenes:
            own = args.results / "config" / "scenes" / f"{scene}.yaml"
            cfg = yaml.safe_load(own.read_text())
            spec = cfg["dem"]["scenes"][scene]
            other = Path(tmp) / f"{scene}_{args.mode}.yaml"
            cfg["dem"]["scenes"][scene] = {**spec, "coupling_mode": args.mode, "coupling_tol": args.tol}
            other.write_text(yaml.safe_dump(cfg))
            label = {"run": spec.get("coupling_mode") or cfg["dem"]["coupling"]["mode"], "other": args.mode}
            run_scene(args.results, scene, own, Path(tmp) / f"{scene}_warm")  # numba's cache, the same process kind
            a = run_scene(args.results, scene, own, Path(tmp) / f"{scene}_run")
            b = run_scene(args.results, scene, other, Path(tmp) / f"{scene}_other")
            diff = {k: {"run": a[k], "other": b[k], "rel": (b[k] - a[k]) / abs(a[k])}
                    for k in QUANTITIES if isinstance(a.get(k), (int, float)) and a[k]}
            diag = {k: {"run": a[k], "other": b[k], "abs": b[k] - a[k]}
                    for k in DIAGNOSTICS if isinstance(a.get(k), (int, float))}
            rows[scene] = {"modes": label, "coupling_run": a.get("coupling"), "coupling_other": b.get("coupling"),
                           "wall_s_run": a["wall_s"], "wall_s_other": b["wall_s"], "speedup": a["wall_s"] / b["wall_s"],
                           "relaxations_run": a.get("relaxations"), "relaxations_other": b.get("relaxations"),
                           "differences": diff, "diagnostics": diag,
                           "max_abs_rel": max((abs(v["rel"]) for v in diff.values()), default=0.0),
                           "max_abs_diagnostic": max((abs(v["abs"]) for v in diag.values()), default=0.0)}
            r = rows[scene]
            print(f"# {scene}: {label['run']} {r['wall_s_run']:.2f} s, {args.mode} {r['wall_s_other']:.2f} s "
                  f"({r['speedup']:.1f}x), results within {r['max_abs_rel']:.2e} relative, diagnostics within "
                  f"{r['max_abs_diagnostic']:.2e}", flush=True)
    print(json.dumps({"mode": args.mode, "tol": args.tol, "scenes": rows,
                      "max_abs_rel": max(r["max_abs_rel"] for r in rows.values()),
                      "max_abs_diagnostic": max(r["max_abs_diagnostic"] for r in rows.values()),
                      "speedup_min": min(r["speedup"] for r in rows.values()),
                      "speedup_max": max(r["speedup"] for r in rows.values())}))


if __name__ == "__main__":
    main()
