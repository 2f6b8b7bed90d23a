"""Scatter of E and ν from the random grain orientations: one tension scene over several seeds,
for two element counts, with the same potential.

    python benchmarks/seed_scatter.py [--seeds 1 2 3 4 5] [--potential results/stability/best.tersoff]
"""

import argparse
import json
from pathlib import Path


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3, 4, 5])
    ap.add_argument("--potential", default="results/stability/best.tersoff")
    ap.add_argument("--out", default="results/benchmarks/seed_scatter.json")
    args = ap.parse_args()
    import numpy as np

    from msdem.io_utils import atomic_write_json
    from msdem.scenes.run import run_scene

    scenes = {"tension_384": {"kind": "tension", "cells": [4, 4, 4], "size_nm": [40, 40, 40]},
              "tension_48": {"kind": "tension", "cells": [2, 2, 2], "size_nm": [20, 20, 20]}}
    config = {"dem": {"scenes": scenes}}
    out = {}
    for name in scenes:
        rows = []
        for seed in args.seeds:
            r = run_scene(config, name, args.potential, f"results/benchmarks/seed_scatter/{name}_{seed}", seed=seed)
            rows.append({"seed": seed, "E_GPa": r["E_GPa"], "nu": r["nu"], "wall_s": r["wall_s"]})
            print(name, seed, f"E {r['E_GPa']:.2f} GPa, nu {r['nu']:.4f}, {r['wall_s']:.1f} s", flush=True)
        e = np.array([x["E_GPa"] for x in rows])
        nu = np.array([x["nu"] for x in rows])
        out[name] = {"runs": rows, "E_mean_GPa": float(e.mean()), "E_std_GPa": float(e.std(ddof=1)),
                     "nu_mean": float(nu.mean()), "nu_std": float(nu.std(ddof=1)), "hill": r["bounds"]["hill"]}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out, {"potential": args.potential, "scenes": out})
    print(json.dumps({k: {kk: v[kk] for kk in ("E_mean_GPa", "E_std_GPa", "nu_mean", "nu_std")} for k, v in out.items()}))


if __name__ == "__main__":
    main()
