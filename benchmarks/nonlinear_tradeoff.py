"""What the exact-fit family reaches in third-order elasticity: the second-stage walk (msdem/fit/manifold.py)
from one exact fit for several weights of the nonlinear entries (issue 29), each walk's end point with its
polytype score, its relaxed third-order constants, B′, β₁₀₀ and RMS deviation from experiment.

    python benchmarks/nonlinear_tradeoff.py [--fitdir results/fit] [--start cand02] [--weights 0 0.3 1 10]
        [--max-iter 100] [--out docs/data/nonlinear_tradeoff.json] [--label m1] [--workers 2]

Each run goes into the output's `families` under --label (by default m<fit.fixed.m>), beside earlier ones.

Weight w scales every nonlinear entry of the reference's score block (1 = the pipeline's default). The
start should be an exact multistart candidate (stage 'multistart' in candidates.json), not a walked one.
"""

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path


def walk_at(weight: float, start_file: str, targets_file: str, config_file: str, max_iter: int) -> dict:
    """One walk with the nonlinear weights scaled by `weight`: its end point's scores and constants."""
    import numpy as np
    import yaml

    from msdem.fit.heldout import HeldOut
    from msdem.fit.loss import LossFunction
    from msdem.fit.manifold import manifold_descent
    from msdem.fit.run import fit_settings, loss_spec
    from msdem.nonlinear import TOEC_KEYS, elastic_constants_fast, load_nonlinear_reference
    from msdem.stability.transferability import load_reference
    from msdem.tersoff.params import FREE_DEFAULT, TersoffParams

    fit = fit_settings(yaml.safe_load(Path(config_file).read_text()) or {})
    loss = LossFunction(**loss_spec(json.loads(Path(targets_file).read_text())["values"], fit))
    nl = load_nonlinear_reference(fit["manifold"]["nonlinear_reference"])
    entries = {k: {**r, "weight": r["weight"] * weight} for k, r in nl["entries"].items()}
    ho = HeldOut(load_reference(fit["manifold"]["reference"]), loss.a_star, nonlinear=entries if weight > 0 else None)
    t0 = time.perf_counter()
    res = manifold_descent(loss, ho, loss.u_of_params(TersoffParams.from_lammps(start_file)), max_iter=max_iter)
    p = loss.params_of_u(res["u"])
    c = elastic_constants_fast(p, loss.a_star)
    exp = nl["experiment"]["constants_GPa"]
    lo, hi = np.array(loss.u_bounds()).T
    at_bound = [v for v, x, a, b in zip(loss.variables, res["u"], lo, hi) if min(x - a, b - x) < 1e-3]
    return {"weight": weight, "steps": len(res["path"]) - 1, "best_step": res["best_iter"],
            "converged": res["best_iter"] < max_iter, "wall_s": time.perf_counter() - t0,
            "score": res["score"], "polytype_score": ho.polytype_score(res["calc"]),
            "max_residual": res["max_residual"], "variables_at_bound": at_bound,
            "nonlinear": {k: c[k] for k in (*TOEC_KEYS, "B_prime", "beta_100")},
            "rms_vs_experiment_GPa": float(np.sqrt(np.mean([(c[k] - exp[k]) ** 2 for k in TOEC_KEYS]))),
            "polytype_calc": {k: v for k, v in res["calc"].items() if k not in entries},
            "params": {k: getattr(p, k) for k in FREE_DEFAULT}}


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fitdir", default="results/fit")
    ap.add_argument("--targets", default="results/targets/targets.json")
    ap.add_argument("--config", default="config/config.yaml")
    ap.add_argument("--start", default="cand02", help="candidate name in FITDIR/candidates (an exact multistart fit)")
    ap.add_argument("--weights", type=float, nargs="+", default=[0.0, 0.3, 1.0, 10.0])
    ap.add_argument("--max-iter", type=int, default=100)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default="docs/data/nonlinear_tradeoff.json")
    ap.add_argument("--label", default=None, help="the family's name in the output (default m<fit.fixed.m>)")
    args = ap.parse_args()
    import yaml

    from msdem.fit.run import fit_settings
    from msdem.io_utils import atomic_write_json

    listed = {c["name"]: c for c in json.loads((Path(args.fitdir) / "candidates" / "candidates.json").read_text())}
    start = listed[args.start]
    if start.get("stage") != "multistart":
        print(f"warning: {args.start} is a {start.get('stage')} candidate, not an unwalked multistart fit")
    with ProcessPoolExecutor(args.workers) as pool:
        rows = list(pool.map(walk_at, args.weights, [start["potential"]] * len(args.weights),
                             [args.targets] * len(args.weights), [args.config] * len(args.weights),
                             [args.max_iter] * len(args.weights)))
    for r in rows:
        n = r["nonlinear"]
        print(f"w {r['weight']:g}: polytype score {r['polytype_score']:.3f}, beta_100 {n['beta_100']:+.2f}, "
              f"C144 {n['C144']:.0f} GPa, RMS vs experiment {r['rms_vs_experiment_GPa']:.0f} GPa, B' {n['B_prime']:.2f} "
              f"({r['steps']} steps, best at {r['best_step']}, {r['wall_s']:.0f} s)", flush=True)
    m = fit_settings(yaml.safe_load(Path(args.config).read_text()) or {})["fixed"]["m"]
    label = args.label or f"m{m:g}"
    out = json.loads(Path(args.out).read_text()) if Path(args.out).is_file() else {}
    out["what"] = __doc__.splitlines()[0]
    out.setdefault("families", {})[label] = {"m": m, "start": {"name": args.start, **start}, "config": args.config,
                                             "max_iter": args.max_iter, "walks": rows}
    atomic_write_json(args.out, out)


if __name__ == "__main__":
    main()
