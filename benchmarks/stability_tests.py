"""Numerical stability stress tests -> results/benchmarks/stability.json.

    python benchmarks/stability_tests.py [--out results/benchmarks]
"""

import argparse
import time
from pathlib import Path


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/benchmarks")
    ap.add_argument("--potential", default="config/potentials/paper_table2.tersoff")
    args = ap.parse_args()
    from msdem.io_utils import atomic_write_json
    from msdem.scenes import stress_tests as st
    from msdem.tersoff.params import TersoffParams

    params = TersoffParams.from_lammps(args.potential)
    t0 = time.perf_counter()
    res = {"cfl_sweep": st.cfl_sweep()}
    print("CFL sweep:", [(r["factor"], r["stable"]) for r in res["cfl_sweep"]], flush=True)
    res["eigenvalue_limit_sweep"] = st.eigenvalue_limit_sweep()
    print("eigenvalue-limit sweep:", [(r["mesh"], r["factor"], r["stable"]) for r in res["eigenvalue_limit_sweep"]],
          flush=True)
    res["long_run_linear"] = st.long_run_linear()
    print("linear 1e4 steps:", res["long_run_linear"], flush=True)
    res["long_run_samples"] = st.long_run_samples(params)
    print("samples:", res["long_run_samples"], flush=True)
    res["large_strain"] = st.large_strain(params)
    print("large strain peak:", res["large_strain"]["peak_stress_GPa"], "GPa at", res["large_strain"]["peak_strain"], flush=True)
    res["wall_s"] = time.perf_counter() - t0
    Path(args.out).mkdir(parents=True, exist_ok=True)
    atomic_write_json(Path(args.out) / "stability.json", res)


if __name__ == "__main__":
    main()
