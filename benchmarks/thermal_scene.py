"""E(T) and nu(T) of the pipeline's thermal tension scenes and their 0 K twin (config/config.yaml's tension_poly6_0K,
tension_poly6_300K, tension_poly6_900K) for one potential, each against the self-consistent estimate of its
samples' own constants at T and the same mesh's linear law from them (issue 31, judged: E(300 K) within the
scene's stated error); the scenes as the pipeline runs them (msdem.scenes.run), the strain optionally changed (a
soft potential needs a larger one to pass the noise check). --potential: paper_table2, a file of the lammps
wheel's potentials folder (FILE[:ELEMENT]), or a LAMMPS file by its path (the pipeline's
results/stability/best.tersoff: the selected set); the JSON carries the set's parameters.

    python benchmarks/thermal_scene.py [--potential paper_table2 | FILE[:ELEMENT] | PATH] [--temperatures 300 900]
                                       [--strain 2e-3] [--seeds 31 32 33] [--json]

--seeds: run the scenes once per seed (grain orientations and the samples' thermal streams; the config's 31 by
default), to see a result's scatter over realizations: the JSON's `seeds` holds each seed's rows.
"""

import argparse
import json
import resource
import tempfile
from pathlib import Path


def run_scenes(cfg: dict, scenes: dict, params, props: dict, label: str) -> tuple[dict, dict]:
    """The scenes as the pipeline runs them, each with its CPU seconds: (rows of msdem.report.thermal, refused)."""
    from msdem.errors import InputError
    from msdem.report.thermal import stated_error, thermal_rows
    from msdem.scenes.run import run_scene

    cfg = {**cfg, "dem": {**cfg["dem"], "scenes": scenes}}
    out, refused = {}, {}
    with tempfile.TemporaryDirectory() as tmp:
        pot = f"{tmp}/potential.tersoff"
        params.write_lammps(pot, comment=label)
        for name in scenes:
            c0 = resource.getrusage(resource.RUSAGE_SELF).ru_utime
            try:
                s = run_scene(cfg, name, pot, f"{tmp}/{name}", properties=props, checkpoint_every=0)
            except (InputError, RuntimeError) as exc:
                refused[name] = str(exc)
                continue
            s["cpu_s"] = resource.getrusage(resource.RUSAGE_SELF).ru_utime - c0
            out[name] = s
    rows = thermal_rows(out)
    for n, r in rows.items():
        r["cpu_s"] = out[n]["cpu_s"]
        r["stated_error_GPa"] = stated_error(out[n]) if "thermal" in out[n] else None
    return rows, refused


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--potential", default="paper_table2")
    ap.add_argument("--temperatures", type=float, nargs="+", default=[300.0])
    ap.add_argument("--strain", type=float, default=None, help="strain_max of every scene (default: the config's)")
    ap.add_argument("--seeds", type=int, nargs="+", default=None,
                    help="run the scenes once per seed (default: once, at the config's seed)")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args()

    from msdem.config import load_yaml
    from msdem.lammps_runner import shipped_potential
    from msdem.properties import diamond_properties
    from msdem.tersoff import TersoffParams

    params = (TersoffParams.from_lammps(args.potential) if Path(args.potential).is_file()
              else shipped_potential(args.potential))
    props = {k: float(v) for k, v in diamond_properties(params).items() if isinstance(v, (int, float))}
    cfg = load_yaml("config/config.yaml", "config")
    twin = dict(cfg["dem"]["scenes"]["tension_poly6_300K"])
    scenes = {"tension_poly6_0K": dict(cfg["dem"]["scenes"]["tension_poly6_0K"])}
    for t in args.temperatures:
        scenes[f"tension_poly6_{t:g}K"] = {**twin, "temperature_K": t}
    for sc in scenes.values():
        if args.strain is not None:
            sc["strain_max"] = args.strain
    seeds = args.seeds or [None]
    by_seed = {}
    for seed in seeds:
        these = {n: ({**sc, "seed": seed} if seed is not None else sc) for n, sc in scenes.items()}
        by_seed[str(these["tension_poly6_0K"]["seed"])] = run_scenes(cfg, these, params, props, args.potential)
    first_rows, first_refused = next(iter(by_seed.values()))
    result = {"potential": args.potential, "parameters": [float(x) for x in params.as_array()],
              "strain_max": next(iter(scenes.values()))["strain_max"], "rows": first_rows, "refused": first_refused}
    if args.seeds:
        result["seeds"] = {k: {"rows": r, "refused": f} for k, (r, f) in by_seed.items()}
    if args.json:
        print(json.dumps(result, default=float))
        return
    for seed, (rows, refused) in by_seed.items():
        for n, r in rows.items():
            print(seed, n, {k: r[k] for k in ("temperature_K", "E_GPa", "E_error_GPa", "nu", "nu_error", "sc_E_GPa",
                                              "sc_E_error_GPa", "linear_mesh_E_GPa", "sc_nu", "linear_mesh_nu", "cpu_s")
                            if k in r}, r.get("z_sc"))
        for n, msg in refused.items():
            print(seed, n, "refused:", msg)


if __name__ == "__main__":
    main()
