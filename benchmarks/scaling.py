"""Strong and weak scaling of the coupled DEM over MPI ranks, the communication per step, and a
projection of where communication starts to dominate.

    python benchmarks/scaling.py [--ranks 1 2] [--steps 12] [--out results/benchmarks/scaling.json]

Each case runs `mpiexec -n P python benchmarks/scaling.py --worker ...` on a box mesh stretched
like the tension scene (every element deforms every step, so every sample is relaxed each step:
the load is balanced) with 64-atom samples, one numba thread per rank. Measured per macro step on
every rank: the time in the sample relaxations (compute), in the reductions (communication,
waiting included) and the rest (the replicated vertex update), and the bytes entering the
reductions. Strong: one mesh on 1 and 2 ranks (and 1 rank with 2 numba threads, the alternative
on one node). Weak: elements per rank fixed. The 2-rank final vertex positions are compared with
the 1-rank ones (round-off).

Projection, per macro step on P ranks for E elements (N ≈ E/6 nodes of a box mesh):
    T(P) = (t_e + t_el)·E/P + t_node·N + 2α·log2 P + 2(P−1)/P · 24N/β
t_e (sample relaxations per element-step) from the 1-rank run, t_el (D_e and face forces per
element) and t_node (the replicated vertex update) from a 96 000-element mesh with the linear
test law, α and β from an Allreduce sweep on this machine's 2 ranks, and for a cluster network
from --latency-us / --bandwidth-GB-s (assumed, not measured). The Allreduce of all vertex forces
does not shrink with P, so communication reaches the compute time at P* ≈ (t_e + t_el)·β/8
whatever the mesh size (a halo exchange of boundary vertices would lift this; not implemented).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
POTENTIAL = ROOT / "config" / "potentials" / "paper_table2.tersoff"


def worker(args) -> None:
    os.environ["NUMBA_NUM_THREADS"] = str(args.threads)
    import numba
    import numpy as np

    numba.set_num_threads(args.threads)
    from msdem.dem.mesh import box_mesh
    from msdem.dem.model import DEM
    from msdem.dem.parallel import MPIComm, SerialComm
    from msdem.properties import diamond_properties
    from msdem.scenes.run import build_sample_law, dem_settings
    from msdem.tersoff.params import TersoffParams

    class TimedComm(MPIComm):
        seconds = 0.0

        def sum(self, array):
            t = time.perf_counter()
            out = super().sum(array)
            TimedComm.seconds += time.perf_counter() - t
            return out

        def min(self, value):
            t = time.perf_counter()
            out = super().min(value)
            TimedComm.seconds += time.perf_counter() - t
            return out

    comm = TimedComm() if args.mpi else SerialComm()
    params = TersoffParams.from_lammps(str(POTENTIAL))
    props = diamond_properties(params)
    cells = tuple(args.cells)
    n_el = 6 * int(np.prod(cells))
    dem_cfg = dem_settings({"dem": {"sample": {"cells": 2, "fmax_eV_A": 1e-4, "skin_A": 0.5}}})
    law = build_sample_law(params, n_el, dem_cfg, 1, (props["C11"], props["C12"], props["C44"]), comm)
    mesh = box_mesh(cells, np.array(cells, float) * 10e-9, periodic=(True, False, False))
    dem = DEM(mesh, law, comm=comm)
    state = dem.initial_state()
    stress_s = [0.0]
    law_stress = law.stress

    def timed_stress(d, active=None):
        t = time.perf_counter()
        out = law_stress(d, active)
        stress_s[0] += time.perf_counter() - t
        return out

    law.stress = timed_stress
    comm.barrier()
    comm.reduced_bytes = comm.reductions = 0
    TimedComm.seconds = 0.0
    rate = 1e-4 * mesh.period[0] / (2 * dem.dt)  # 1e-4 strain over the first two steps, then free
    t0 = time.perf_counter()
    for k in range(args.steps):
        if k < 2:
            scale = (state.period[0] + rate * dem.dt) / state.period[0]
            state.nodes[:, 0] *= scale
            dem.verlet_step(state, damping=0.05, period_rate=np.array([rate, 0.0, 0.0]))
        else:
            dem.verlet_step(state, damping=0.05)
    wall = time.perf_counter() - t0
    comm.barrier()
    local = {"rank": comm.rank, "wall_s": wall, "stress_s": stress_s[0], "comm_s": TimedComm.seconds,
             "bytes": comm.reduced_bytes, "reductions": comm.reductions, "elements": len(dem.owned),
             "atom_steps": int(law.batch.total_steps * law.batch.n_atoms)}
    ranks = comm.comm.allgather(local) if args.mpi else [local]
    sweep = allreduce_sweep(comm) if args.mpi and args.sweep else None
    if comm.is_root:
        np.save(args.nodes, state.nodes - mesh.nodes)  # displacements
        Path(args.json).write_text(json.dumps({"cells": cells, "elements": n_el, "nodes": len(mesh.nodes),
                                               "steps": args.steps, "threads": args.threads, "ranks": ranks,
                                               "size": comm.size, "sweep": sweep}))


def allreduce_sweep(comm, sizes=(3, 300, 3_000, 30_000, 300_000, 3_000_000), repeats=20, batches=5):
    """Seconds per Allreduce(SUM) of n doubles on this machine's ranks (the best of a few batches)."""
    import numpy as np

    out = []
    for n in sizes:
        a, b = np.ones(n), np.empty(n)
        comm.comm.Allreduce(a, b)  # warm up
        best = float("inf")
        for _ in range(batches):
            comm.barrier()
            t = time.perf_counter()
            for _ in range(repeats):
                comm.comm.Allreduce(a, b)
            best = min(best, (time.perf_counter() - t) / repeats)
        out.append({"doubles": n, "s": best})
    return out


def run_case(p: int, threads: int, cells, steps: int, sweep: bool = False) -> dict:
    mpiexec = Path(sys.prefix) / "bin" / "mpiexec"
    with tempfile.TemporaryDirectory() as tmp:
        js, nodes = Path(tmp) / "out.json", Path(tmp) / "nodes.npy"
        cmd = [sys.executable, __file__, "--worker", "--threads", str(threads), "--steps", str(steps), "--cells",
               *map(str, cells), "--json", str(js), "--nodes", str(nodes)]
        if p > 1:
            cmd = [str(mpiexec), "-n", str(p), *cmd, "--mpi"] + (["--sweep"] if sweep else [])
        t = time.perf_counter()
        subprocess.run(cmd, check=True, env={**os.environ, "NUMBA_NUM_THREADS": str(threads)})
        res = json.loads(js.read_text())
        res["process_wall_s"] = time.perf_counter() - t
        import numpy as np

        res["final_displacements"] = np.load(nodes).tolist()
    return res


def wave_balance(cells=(24, 2, 2), ranks=2) -> list[dict]:
    """A plate wave (`msdem dem`) on one rank and on `ranks` ranks with each partition: the wave
    front loads the elements it has reached, so a block partition leaves the far ranks idle."""
    import yaml

    mpiexec = Path(sys.prefix) / "bin" / "mpiexec"
    config = yaml.safe_load((ROOT / "config" / "ci.yaml").read_text())
    config["dem"]["scenes"] = {"plate_bench": {"kind": "plate", "cells": list(cells),
                                               "size_nm": [10.0 * c for c in cells], "ramp_elements": 6}}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        cfg = Path(tmp) / "config.yaml"
        cfg.write_text(yaml.safe_dump(config))
        for p, partition in ((1, "cyclic"), (ranks, "block"), (ranks, "cyclic")):
            out = Path(tmp) / f"{p}_{partition}"
            cmd = [sys.executable, "-m", "msdem.cli", "dem", "--config", str(cfg), "--scene", "plate_bench",
                   "--potential", str(POTENTIAL), "--outdir", str(out), "--threads", "1", "--partition", partition]
            if p > 1:
                cmd = [str(mpiexec), "-n", str(p), *cmd]
            subprocess.run(cmd, check=True, capture_output=True, env={**os.environ, "NUMBA_NUM_THREADS": "1"})
            summ = json.loads((out / "summary.json").read_text())
            per = summ["atom_steps_per_rank"]
            rows.append({"ranks": p, "partition": partition, "elements": summ["elements"], "wall_s": summ["wall_s"],
                         "measured_m_s": summ["measured_m_s"], "atom_steps_per_rank": per,
                         "imbalance": max(per) / min(per)})
    for r in rows:
        r["speedup"] = rows[0]["wall_s"] / r["wall_s"]
    return rows


def summarize(res: dict) -> dict:
    r = res["ranks"]
    steps = res["steps"]
    wall = max(x["wall_s"] for x in r)
    return {"ranks": res["size"], "threads": res["threads"], "elements": res["elements"], "nodes": res["nodes"],
            "s_per_step": wall / steps,
            "compute_s_per_step": max(x["stress_s"] for x in r) / steps,
            "comm_s_per_step": max(x["comm_s"] for x in r) / steps,
            "other_s_per_step": max(x["wall_s"] - x["stress_s"] - x["comm_s"] for x in r) / steps,
            "bytes_per_step_per_rank": r[0]["bytes"] / steps, "reductions_per_step": r[0]["reductions"] / steps,
            "load_imbalance": max(x["stress_s"] for x in r) / max(min(x["stress_s"] for x in r), 1e-30),
            "atom_steps_per_s": sum(x["atom_steps"] for x in r) / wall}


def bookkeeping_costs(cells=(40, 20, 20), steps=5) -> dict:
    """DEM work outside the samples, per element-step (D_e and face forces: split over the ranks)
    and per node-step (the replicated vertex Verlet), on a large mesh with the linear test law."""
    import numpy as np

    from msdem.dem.mesh import box_mesh
    from msdem.dem.model import DEM, LinearElasticLaw

    mesh = box_mesh(cells, np.array(cells, float) * 10e-9, periodic=(True, False, False))
    law = LinearElasticLaw.isotropic(160e9, 0.22, 2330.0)
    dem = DEM(mesh, law)
    state = dem.initial_state()
    state.velocities[:] = 1e-3 * np.random.default_rng(0).normal(size=state.velocities.shape)
    t_el = t_all = 0.0
    for _ in range(steps):
        t = time.perf_counter()
        dem.evaluate(state)  # D_e, the inverted-element check, the (linear) law, face forces
        t_el += time.perf_counter() - t
        t = time.perf_counter()
        dem.verlet_step(state)
        t_all += time.perf_counter() - t
    n_el, n_nodes = mesh.n_elements, len(mesh.nodes)
    per_el = t_el / steps / n_el
    per_node = max(t_all - t_el, 0.0) / steps / n_nodes  # verlet_step minus its evaluate: the vertex update
    return {"cells": list(cells), "elements": n_el, "nodes": n_nodes, "element_s": per_el, "node_s": per_node}


def model_step_s(e: float, p: int, t_e: float, t_el: float, t_node: float, latency_s: float, bandwidth_B_s: float):
    """(compute, communication) seconds per macro step: E elements (N = E/6 nodes) on P ranks."""
    import math

    n = e / 6.0
    compute = (t_e + t_el) * e / p + t_node * n
    comm = 0.0 if p == 1 else 2 * latency_s * math.log2(p) + 2 * (p - 1) / p * 24 * n / bandwidth_B_s
    return compute, comm


def projection(t_e, t_el, t_node, latency_s, bandwidth_B_s, elements=(1e4, 1e5, 1e6, 1e7)):
    """Per mesh size: the communication share at 64, 1024 and 16384 ranks, and the first power of
    two P (at least one element per rank) where communication reaches the compute time."""
    out = []
    for e in elements:
        share = {}
        for p in (64, 1024, 16384):
            c, m = model_step_s(e, p, t_e, t_el, t_node, latency_s, bandwidth_B_s)
            share[str(p)] = m / (c + m)
        p_star = next((2**k for k in range(1, 40) if 2**k <= e and
                       (lambda cm: cm[1] >= cm[0])(model_step_s(e, 2**k, t_e, t_el, t_node, latency_s, bandwidth_B_s))),
                      None)
        out.append({"elements": e, "allreduce_bytes_per_step": 24 * e / 6, "comm_share": share,
                    "ranks_where_comm_equals_compute": p_star})
    # bandwidth-bound limit: (t_e + t_el)·E/P = 2·24·(E/6)/β  ->  P* = (t_e + t_el)·β/8, whatever the mesh size
    return {"rows": out, "bandwidth_bound_ranks": (t_e + t_el) * bandwidth_B_s / 8.0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--mpi", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--sweep", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--json", help=argparse.SUPPRESS)
    ap.add_argument("--nodes", help=argparse.SUPPRESS)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--cells", type=int, nargs=3, default=(16, 2, 2), help="strong-scaling mesh (6 tets per cell)")
    ap.add_argument("--weak-cells", type=int, nargs=3, default=(8, 2, 2), help="weak scaling: mesh of one rank")
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--ranks", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--latency-us", type=float, default=2.0, help="network latency for the projection")
    ap.add_argument("--bandwidth-GB-s", type=float, default=10.0, help="network bandwidth for the projection")
    ap.add_argument("--out", default=str(ROOT / "results" / "benchmarks" / "scaling.json"))
    args = ap.parse_args()
    if args.worker:
        return worker(args)
    import numpy as np

    rows, finals = {"strong": [], "weak": []}, {}
    sweep = None
    for p in args.ranks:
        res = run_case(p, 1, args.cells, args.steps, sweep=p == max(args.ranks) and p > 1)
        sweep = res.get("sweep") or sweep
        finals[p] = np.array(res["final_displacements"])
        rows["strong"].append(summarize(res))
        if p == 1:
            rows["strong"].append({**summarize(run_case(1, 2, args.cells, args.steps)), "note": "1 rank, 2 threads"})
        weak_cells = (args.weak_cells[0] * p, *args.weak_cells[1:])
        rows["weak"].append(summarize(run_case(p, 1, weak_cells, args.steps)))
    waves = wave_balance(ranks=max(args.ranks)) if max(args.ranks) > 1 else []
    base = rows["strong"][0]
    for r in rows["strong"]:
        r["speedup"] = base["s_per_step"] / r["s_per_step"]
        r["efficiency"] = r["speedup"] / (r["ranks"] * r["threads"])
    for r in rows["weak"]:
        r["efficiency"] = rows["weak"][0]["s_per_step"] / r["s_per_step"]
    scale = np.max(np.abs(finals[1]))  # the largest vertex displacement of the 1-rank run
    deviation = {p: float(np.max(np.abs(finals[p] - finals[1])) / scale) for p in finals}
    t_e = base["compute_s_per_step"] / base["elements"]  # one rank, one thread: seconds per element-step
    book = bookkeeping_costs()
    fit = None
    if sweep:  # α + n·8/β from the two ends of the sweep
        small, big = sweep[0], sweep[-1]
        beta = (big["doubles"] - small["doubles"]) * 8 / (big["s"] - small["s"])
        fit = {"latency_s": small["s"], "bandwidth_B_s": beta}
    args_net = (args.latency_us * 1e-6, args.bandwidth_GB_s * 1e9)
    proj = {"network": projection(t_e, book["element_s"], book["node_s"], *args_net),
            "this_machine": projection(t_e, book["element_s"], book["node_s"], fit["latency_s"], fit["bandwidth_B_s"])
            if fit else None}
    out = {"strong": rows["strong"], "weak": rows["weak"], "wave_partition": waves, "max_rel_deviation_from_1_rank": deviation,
           "element_step_s": t_e, "bookkeeping": book, "allreduce_sweep": sweep, "allreduce_fit": fit,
           "projection": proj, "assumed_network": {"latency_us": args.latency_us, "bandwidth_GB_s": args.bandwidth_GB_s},
           "steps": args.steps, "cpu_count": os.cpu_count()}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    hdr = f"{'case':8s} {'ranks':>5s} {'thr':>3s} {'elem':>5s} {'s/step':>8s} {'compute':>8s} {'comm':>8s} " \
          f"{'other':>8s} {'B/step':>9s} {'speedup':>7s} {'eff':>5s}"
    print(hdr)
    for case in ("strong", "weak"):
        for r in rows[case]:
            sp = f"{r['speedup']:7.2f}" if "speedup" in r else " " * 7
            print(f"{case:8s} {r['ranks']:5d} {r['threads']:3d} {r['elements']:5d} {r['s_per_step']:8.4f} "
                  f"{r['compute_s_per_step']:8.4f} {r['comm_s_per_step']:8.5f} {r['other_s_per_step']:8.5f} "
                  f"{r['bytes_per_step_per_rank']:9.0f} {sp} {r['efficiency']:5.2f}")
    for w in waves:
        print(f"plate wave {w['elements']} el., {w['ranks']} rank(s), {w['partition']:6s}: {w['wall_s']:.2f} s "
              f"(speed-up {w['speedup']:.2f}), atom-steps per rank {w['atom_steps_per_rank']} "
              f"(imbalance {w['imbalance']:.3f}), front {w['measured_m_s']:.6g} m/s")
    print(f"2 ranks: compute load imbalance (slowest/fastest rank) {rows['strong'][-1]['load_imbalance']:.3f}; "
          "comm time includes the wait for the slower rank")
    print("2 ranks vs 1: max deviation of the final vertex displacements, relative to the largest, "
          f"{deviation.get(2, float('nan')):.2e}")
    print(f"per element-step: samples {t_e * 1e3:.3f} ms (64 atoms, one thread), DEM bookkeeping "
          f"{book['element_s'] * 1e6:.2f} µs; replicated vertex update {book['node_s'] * 1e6:.3f} µs per node")
    if fit:
        print(f"Allreduce here (2 ranks, shared memory): latency {fit['latency_s'] * 1e6:.1f} µs, "
              f"bandwidth {fit['bandwidth_B_s'] / 1e9:.2f} GB/s")
    for name, pr in proj.items():
        if pr:
            print(f"projection ({name}): communication = compute beyond P* = {pr['bandwidth_bound_ranks']:.3g} ranks "
                  "(bandwidth bound, any mesh size); " + "; ".join(
                      f"E={r['elements']:.0e}: P*={r['ranks_where_comm_equals_compute']}, comm share at 1024 ranks "
                      f"{100 * r['comm_share']['1024']:.2g} %" for r in pr["rows"]))

if __name__ == "__main__":
    main()
