"""Run time against error: a tension scene and the three wave scenes in every coupling mode and a
sweep of knobs, in one run; errors relative to the `full` mode.

    python benchmarks/time_vs_error.py [--threads 2] [--out results/benchmarks]
    python benchmarks/time_vs_error.py --wave-cells 16 2 2 --tension-cells 2 2 2 --only full "full fmax=1e-4" [--old]

`--old` runs every setting with the warm start before issue 16 (no internal-strain prediction, the
absolute tolerance alone: dem.sample.predict false, fmax_rel null), for a before/after comparison.

Writes time_vs_error.json {reference: "full", modes: [{name, settings, wall_s, error_rel: {E, nu,
plate, rod, shear}}]} and the Pareto plot time_vs_error.png.
"""

import argparse
import os
import time
from pathlib import Path

def settings(fmax_ref: float, with_n3: bool):
    """The reference (`full`, n = 2, tight tolerance fmax_ref) first, then the knobs."""
    out = [
        ("full", {"mode": "full", "cells": 2, "fmax": fmax_ref, "dt": 0.5}),
        ("full n=1", {"mode": "full", "cells": 1, "fmax": fmax_ref, "dt": 0.5}),
        ("full n=1 dt=0.8", {"mode": "full", "cells": 1, "fmax": fmax_ref, "dt": 0.8}),
        ("full fmax=1e-4", {"mode": "full", "cells": 2, "fmax": 1e-4, "dt": 0.5}),
        ("full fmax=1e-3", {"mode": "full", "cells": 2, "fmax": 1e-3, "dt": 0.5}),
        ("adaptive n=1 tol=1e-5", {"mode": "adaptive", "tol": 1e-5, "cells": 1, "fmax": fmax_ref, "dt": 0.5}),
        ("adaptive n=1 tol=1e-4", {"mode": "adaptive", "tol": 1e-4, "cells": 1, "fmax": fmax_ref, "dt": 0.5}),
        ("adaptive n=1 tol=1e-4 dt=0.8", {"mode": "adaptive", "tol": 1e-4, "cells": 1, "fmax": fmax_ref, "dt": 0.8}),
        ("tangent", {"mode": "tangent", "cells": 2, "fmax": fmax_ref, "dt": 0.5}),
        ("tangent n=1 dt=0.8", {"mode": "tangent", "cells": 1, "fmax": fmax_ref, "dt": 0.8}),
    ]
    if with_n3:
        out.insert(2, ("full n=3", {"mode": "full", "cells": 3, "fmax": fmax_ref, "dt": 0.5}))
    return out
TENSION = {"cells": (3, 3, 3), "size_nm": (30, 30, 30)}
WAVE = {"cells": (24, 3, 3), "size_nm": (240, 30, 30)}
RAMP = {"plate": 8, "rod": 12, "shear": 8}


def run_setting(params, cubic, theory, s, seed=1, old=False):
    import numpy as np

    from msdem.scenes.core import run_tension, run_wave
    from msdem.scenes.run import build_sample_law, dem_settings

    sample = {"cells": s["cells"], "fmax_eV_A": s["fmax"]}
    if old:
        sample.update(predict=False, fmax_rel=None)
    dem = dem_settings({"dem": {"sample": sample, "coupling": {"mode": s["mode"], "tol": s.get("tol", 1e-4)}}})
    out, walls = {}, {}
    t0 = time.perf_counter()
    law = build_sample_law(params, 6 * int(np.prod(TENSION["cells"])), dem, seed, cubic)
    r = run_tension(law, TENSION["cells"], TENSION["size_nm"], dt_safety=s["dt"])
    out["E"], out["nu"] = r["E_GPa"], r["nu"]
    walls["tension"] = time.perf_counter() - t0
    for kind in ("plate", "rod", "shear"):
        t1 = time.perf_counter()
        law = build_sample_law(params, 6 * int(np.prod(WAVE["cells"])), dem, seed, cubic)
        r = run_wave(law, kind, WAVE["cells"], WAVE["size_nm"], expected_speed_m_s=theory[kind],
                     ramp_elements=RAMP[kind], dt_safety=s["dt"])
        out[kind] = r["measured_m_s"]
        walls[kind] = time.perf_counter() - t1
    return out, time.perf_counter() - t0, walls


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--threads", type=int, default=2)
    ap.add_argument("--out", default="results/benchmarks")
    ap.add_argument("--potential", default="config/potentials/paper_table2.tersoff")
    ap.add_argument("--fmax-ref", type=float, default=1e-6, help="relaxation tolerance of the reference, eV/Å")
    ap.add_argument("--with-n3", action="store_true", help="also n = 3 samples (216 atoms, slow)")
    ap.add_argument("--old", action="store_true", help="the warm start before issue 16 (no prediction, absolute tolerance)")
    ap.add_argument("--only", nargs="+", default=None, help="run only these settings (by name; the reference first)")
    ap.add_argument("--wave-cells", nargs=3, type=int, default=None, help=f"wave mesh cells (default {WAVE['cells']})")
    ap.add_argument("--tension-cells", nargs=3, type=int, default=None,
                    help=f"tension mesh cells (default {TENSION['cells']})")
    args = ap.parse_args()
    if args.wave_cells:  # 10 nm per cell, as the default scenes
        WAVE.update(cells=tuple(args.wave_cells), size_nm=tuple(10 * c for c in args.wave_cells))
    if args.tension_cells:
        TENSION.update(cells=tuple(args.tension_cells), size_nm=tuple(10 * c for c in args.tension_cells))
    os.environ["NUMBA_NUM_THREADS"] = str(args.threads)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from msdem.io_utils import atomic_write_json
    from msdem.properties import diamond_properties
    from msdem.polycrystal import cubic_polycrystal
    from msdem.scenes.core import wave_speeds
    from msdem.tersoff.params import TersoffParams
    from msdem.units import MASS_SI_AMU, density_kg_m3

    params = TersoffParams.from_lammps(args.potential)
    props = diamond_properties(params)
    cubic = (props["C11"], props["C12"], props["C44"])
    hill = cubic_polycrystal(*cubic)["hill"]
    density = density_kg_m3(8 * MASS_SI_AMU, props["a0"] ** 3)
    theory = wave_speeds(hill["B_GPa"], hill["G_GPa"], hill["E_GPa"], density)
    rows = []
    chosen = settings(args.fmax_ref, args.with_n3)
    if args.only:
        unknown = set(args.only) - {name for name, _ in chosen}
        if unknown:
            raise SystemExit(f"--only: unknown settings {sorted(unknown)}")
        chosen = [(name, s) for name, s in chosen if name in args.only]
    for name, s in chosen:
        vals, wall, walls = run_setting(params, cubic, theory, s, old=args.old)
        rows.append({"name": name, "settings": s, "wall_s": wall, "scene_wall_s": walls, "values": vals})
        print(f"{name:32s} {wall:8.1f} s  " + "  ".join(f"{k}={v:.5g}" for k, v in vals.items()), flush=True)
    ref = rows[0]["values"]
    for r in rows:
        r["error_rel"] = {k: abs(r["values"][k] / ref[k] - 1) for k in ref}
        r["speedup"] = rows[0]["wall_s"] / r["wall_s"]
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = {"reference": chosen[0][0], "reference_fmax_eV_A": args.fmax_ref, "potential": args.potential,
              "threads": args.threads, "warm_start": "affine (before issue 16)" if args.old else "predicted",
              "scenes": {"tension": TENSION, "waves": WAVE}, "theory_hill": {**theory, "E": hill["E_GPa"], "nu": hill["nu"]},
              "modes": rows}
    atomic_write_json(out / "time_vs_error.json", result)
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for r in rows[1:]:
        err = max(r["error_rel"].values())
        ax.loglog(r["wall_s"], max(err, 1e-7), "o")
        ax.annotate(r["name"], (r["wall_s"], max(err, 1e-7)), fontsize=7)
    ax.axvline(rows[0]["wall_s"], color="k", ls="--", label="full (reference)")
    ax.axhline(0.005, color="r", ls=":", label="0.5 % goal")
    ax.set_xlabel("wall time (s), tension + plate + rod + shear")
    ax.set_ylabel("max relative error vs full (E, ν, 3 speeds)")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3, which="both")
    fig.tight_layout()
    fig.savefig(out / "time_vs_error.png", dpi=120)
    good = [r for r in rows[1:] if max(r["error_rel"].values()) < 0.005]
    best = max(good, key=lambda r: r["speedup"]) if good else None
    if best:
        print(f"best within 0.5 %: {best['name']}, {best['speedup']:.1f}x faster than full")
        tangent = next((r for r in rows if r["name"] == "tangent"), None)
        if tangent:
            print(f"tangent takes {tangent['wall_s']:.1f} s vs {best['wall_s']:.1f} s")


if __name__ == "__main__":
    main()
