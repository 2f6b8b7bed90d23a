"""The fit stage: targets.json + the `fit` config block -> results/fit/{fit.json, candidates.nc,
best_by_loss.tersoff, candidates/*.tersoff} (`msdem fit`, on the pipeline's critical path), and what
only the report needs -> results/fit/{fit_extras.json, convergence.nc, convergence.png} (`msdem
fit-extras`: the Fig. 2 optimizer comparison and the held-out comparison with the published sets,
run beside the stability screen)."""

from __future__ import annotations

import dataclasses
import logging
import time
from pathlib import Path

import numpy as np

from msdem.errors import InputError
from msdem.fit.loss import (PROPERTY_KEYS7, RESIDUAL_KEYS, LossFunction, local_rank,
                            structural_degeneracies)
from msdem.io_utils import atomic_savefig, atomic_write_json, atomic_write_netcdf
from msdem.tersoff.params import FREE_DEFAULT, LAMMPS_FIELDS, PAPER_TABLE2

log = logging.getLogger(__name__)

def fit_settings(config: dict) -> dict:
    """The fit block with the schema's defaults filled in, checked for meaning (one-line errors naming the key)."""
    from msdem.config import block_settings

    fit = block_settings(config.get("fit"), "fit")
    both = [k for k in fit["free"] if k in fit["fixed"] and k != "gamma"]
    if both:
        raise InputError(f"fit.fixed.{both[0]}: '{both[0]}' is both fixed and in fit.free")
    for k in fit["fixed"]:
        if k not in LAMMPS_FIELDS:
            raise InputError(f"fit.fixed.{k}: unknown parameter; allowed: {list(LAMMPS_FIELDS)}")
    for k in fit["bounds"]:
        if k not in FREE_DEFAULT:
            raise InputError(f"fit.bounds.{k}: unknown parameter; allowed: {list(FREE_DEFAULT)}")
    return fit


def nonlinear_entries(fit: dict) -> dict | None:
    """The scored nonlinear entries of fit.manifold.nonlinear_reference (None when it is empty)."""
    from msdem.nonlinear import load_nonlinear_reference

    path = fit["manifold"]["nonlinear_reference"]
    return load_nonlinear_reference(path)["entries"] if path else None


def loss_spec(targets_values: dict, fit: dict) -> dict:
    """LossFunction keyword arguments (picklable, for worker processes)."""
    fixed = {k: float(v) for k, v in fit["fixed"].items()}  # gamma among them: held when beta is fitted
    base = dataclasses.replace(PAPER_TABLE2, **fixed)
    bounds = {k: tuple(v) for k, v in fit["bounds"].items()}
    return {"targets": targets_values, "base": base, "free": tuple(fit["free"]), "weights": dict(fit["weights"]),
            "bounds": bounds}


def _block_key(spec: dict, fit: dict) -> str:
    """What a block of starts depends on: a block from another fit set-up is refused."""
    from msdem.dem.checkpoint import fingerprint

    return fingerprint(spec, fit["starts"], fit["seed"], fit["max_iter"])


def run_fit_starts(targets: dict, config: dict, chunk: int, chunks: int, output) -> dict:
    """One block of the multistart (a cluster job): starts block_range(starts, chunks, chunk)."""
    from msdem.dem.parallel import block_range
    from msdem.fit.multistart import run_start_block

    fit = fit_settings(config)
    if not (isinstance(chunks, int) and chunks >= 1 and 0 <= chunk < chunks):
        raise InputError(f"--chunk {chunk} --chunks {chunks}: expected 0 <= chunk < chunks")
    spec = loss_spec(targets["values"], fit)
    lo, hi = block_range(fit["starts"], chunks, chunk)
    results, wall = run_start_block(spec, fit["starts"], fit["seed"], range(lo, hi), max_iter=fit["max_iter"],
                                    workers=fit["workers"])
    block = {"key": _block_key(spec, fit), "starts": [lo, hi], "of": fit["starts"], "wall_s": wall,
             "results": [{**r, "u": np.asarray(r["u"]).tolist()} for r in results]}
    atomic_write_json(output, block)
    log.info("starts %d..%d of %d: %.1f s", lo, hi - 1, fit["starts"], wall)
    return block


def load_start_blocks(paths, spec: dict, fit: dict) -> dict:
    """Merge the blocks of `msdem fit-starts`: every start exactly once, all from this set-up."""
    import json

    key, results, wall = _block_key(spec, fit), [], 0.0
    for path in paths:
        try:
            block = json.loads(Path(path).read_text())
        except (OSError, ValueError) as exc:
            raise InputError(f"{path}: not a readable block of fit starts ({exc})") from exc
        if block.get("key") != key:
            raise InputError(f"{path}: this block of starts was computed for another fit set-up "
                             "(targets, fit settings, starts or seed differ): rerun it")
        results += [{**r, "u": np.asarray(r["u"], float)} for r in block["results"]]
        wall += float(block["wall_s"])
    seen = sorted(r["start"] for r in results)
    if seen != list(range(fit["starts"])):
        missing = sorted(set(range(fit["starts"])) - set(seen))
        what = f"start {missing[0]} is missing" if missing else "some starts appear twice"
        raise InputError(f"{paths[0] if paths else '--starts-from'}: the blocks do not cover the {fit['starts']} "
                         f"starts once each ({what})")
    results.sort(key=lambda r: r["start"])
    return {"results": results, "wall_s": wall, "evaluations": sum(r["nfev"] for r in results)}


def run_fit(targets: dict, config: dict, outdir, progress: bool = True, starts_from=None) -> dict:
    """The fit: the multistart here, or (starts_from: block files of `msdem fit-starts`) merged
    from cluster jobs; the candidates are chosen the same way from the same per-start results."""
    import contextlib

    from msdem.fit.multistart import fit_pool, multistart, select_candidates

    outdir = Path(outdir)
    fit = fit_settings(config)
    spec = loss_spec(targets["values"], fit)
    walking = fit["manifold"]["candidates"] > 0
    t0 = time.perf_counter()
    # one pool of workers for the starts and the walks (spawned once: the walks reuse the starts'
    # imports and traced loss, msdem.fit.multistart.worker_loss), opened first: its first worker compiles
    # the walks' numba relaxations (no JAX) while this process builds the loss
    with fit_pool(fit["workers"]) if fit["workers"] > 1 else contextlib.nullcontext() as pool:
        ready = []  # the compilations the walks wait for, in the workers
        if pool is not None and walking:
            ready.append(pool.submit(_compile_heldout, fit["manifold"]["reference"], float(targets["values"]["a0"]),
                                     nonlinear_entries(fit)))
        loss = LossFunction(**spec)
        u_any = np.array([0.5 * (lo + hi) for lo, hi in loss.u_bounds()])
        paper = {}

        def evaluate_paper():  # the paper's Table 2 set with the same loss and weights (while the workers run)
            # its own fixed fields (m = 3): a loss whose base holds other fixed values (fit.fixed.m = 1) would
            # score the paper's free parameters with them, another set
            fixed_as_paper = all(getattr(spec["base"], k) == getattr(PAPER_TABLE2, k) for k in LAMMPS_FIELDS
                                 if k not in loss.variables)
            own = loss if fixed_as_paper else LossFunction(**{**spec, "base": PAPER_TABLE2})
            paper.update(own.report(own.u_of_params(PAPER_TABLE2)))
            log.info("paper Table 2 set: loss %.3e, RMS relative error %.2f %%", paper["loss"],
                     100 * paper["rms_rel_error"])
            if walking:  # the walks' JAX functions, once, here while the workers run the starts (into the
                # persistent cache, which the walks load): compiled in a worker after its starts, they held both
                # walks 14-19 s with this process and the other worker idle (a cold fit, measured)
                if pool is None:  # one worker: the held-out relaxations' compilation here too
                    _compile_heldout(fit["manifold"]["reference"], loss.a_star, nonlinear_entries(fit))
                loss.compile(WALK_FUNCTIONS, u_any)

        # each JAX function once, here, before a worker needs it (the workers load it from the persistent cache)
        if not starts_from:
            loss.compile(("value_and_grad_fwd",), u_any)
        if starts_from:
            evaluate_paper()
            ms = load_start_blocks(starts_from, spec, fit)
            ms["kept"] = select_candidates(ms["results"], loss, keep=fit["keep"], distinct_tol=fit["distinct_tol"],
                                           exact_below=fit["exact_below"])
        else:
            ms = multistart(spec, fit["starts"], fit["seed"], keep=fit["keep"], distinct_tol=fit["distinct_tol"],
                            max_iter=fit["max_iter"], workers=fit["workers"], loss=loss,
                            exact_below=fit["exact_below"], beside=evaluate_paper, pool=pool)
        t_ready = time.perf_counter()
        for f in ready:
            f.result()
        if ready:
            log.info("the walks' held-out relaxations compiled (a worker) %.1f s after the starts",
                     time.perf_counter() - t_ready)
        kept = ms["kept"]
        if not kept:
            raise RuntimeError("no start produced a finite loss")
        walks = []
        degeneracies = []

        def find_degeneracies():  # of the functional form (any point shows them): beside the walks
            degeneracies.extend(structural_degeneracies(loss.params_of_u(kept[0]["u"]), names=tuple(FREE_DEFAULT)))
            # and what this process calls after them, compiled (report_jit) or loaded (jacobian_jit) meanwhile:
            # after the walks it ran alone on one core of two for 11 s of a cold fit (measured)
            loss.compile(("report_jit", "jacobian_jit"), u_any)

        if fit["manifold"]["candidates"] > 0:
            kept, walks = _second_stage(spec, fit, loss, kept, pool, beside=find_degeneracies)
        else:
            find_degeneracies()
    reports = [loss.report(c["u"]) for c in kept]
    cand_params = [loss.params_of_u(c["u"]) for c in kept]
    exact = [i for i, c in enumerate(kept) if c["loss"] < fit["exact_below"]]
    n_exact_all = sum(1 for r in ms["results"] if r["loss"] < fit["exact_below"])
    # best by loss (kept is ordered by start for exact fits; walked sets first, by held-out score)
    ib = int(np.argmin([c["loss"] for c in kept]))
    best = cand_params[ib]
    # how far apart the exact candidates lie (in ln/linear optimizer variables)
    spread = {}
    if len(exact) > 1:
        vals = [cand_params[i] for i in exact]
        spread = {k: [min(getattr(p, k) for p in vals), max(getattr(p, k) for p in vals)] for k in loss.variables}
    rank = local_rank(loss, kept[ib]["u"])
    outdir.mkdir(parents=True, exist_ok=True)
    cdir = outdir / "candidates"
    cdir.mkdir(exist_ok=True)
    cand_files = []
    for i, (p, c) in enumerate(zip(cand_params, kept)):
        path = cdir / f"cand{i:02d}.tersoff"
        p.write_lammps(path, f"msdem fit candidate {i}: loss {c['loss']:.3e} (start {c['start']}, seed {fit['seed']})")
        cand_files.append(str(path))
    atomic_write_json(cdir / "candidates.json", [
        {"name": f"cand{i:02d}", "potential": f, "loss": kept[i]["loss"], "rms_rel_error": reports[i]["rms_rel_error"],
         "stage": kept[i].get("stage", "multistart"), "heldout_score": kept[i].get("heldout_score")}
        for i, f in enumerate(cand_files)])
    best.write_lammps(outdir / "best_by_loss.tersoff", f"msdem fit: best by loss ({kept[ib]['loss']:.3e}); "
                      "results/stability/best.tersoff is the stability screen's choice among the candidates")
    _write_candidates_nc(outdir / "candidates.nc", cand_params, kept, reports)
    result = {
        "loss": kept[ib]["loss"], "rms_rel_error": reports[ib]["rms_rel_error"],
        "paper_loss": paper["loss"], "paper_rms_rel_error": paper["rms_rel_error"],
        "parameters": {k: getattr(best, k) for k in (*FREE_DEFAULT, "R", "D", "m")},
        "properties": reports[ib]["properties"],
        "rel_errors": reports[ib]["rel_errors"],
        "paper_properties": paper["properties"], "paper_rel_errors": paper["rel_errors"],
        "a_star": loss.a_star, "weights": {k: float(w) for k, w in zip(RESIDUAL_KEYS, loss.w)},
        "free": list(fit["free"]), "optimized_variables": list(loss.variables),
        "degeneracies": {
            "structural": degeneracies,
            "structural_at": "the first candidate of the multistart (flat directions of the functional form "
                             "show at any point; computed while the walks run)",
            "handled": "E depends on beta and gamma only through beta*gamma: gamma held at "
                       f"{spec['base'].gamma}, the fitted beta stands for beta*gamma" if loss.degenerate_dropped else "none",
            "local_rank_at_best": rank,
        },
        "family": {"exact_below": fit["exact_below"], "exact_starts": n_exact_all, "starts": fit["starts"],
                   "distinct_exact_candidates": len(exact), "variable_ranges_of_exact": spread},
        "candidates": [{"name": f"cand{i:02d}", "loss": c["loss"], "rms_rel_error": r["rms_rel_error"], "potential": f}
                       for i, (c, r, f) in enumerate(zip(kept, reports, cand_files))],
        "multistart": {"starts": fit["starts"], "seed": fit["seed"], "workers": fit["workers"], "wall_s": ms["wall_s"],
                       "blocks": len(starts_from) if starts_from else 1,
                       "wall_s_means": "the sum of the blocks' run times (jobs ran apart)" if starts_from
                       else "the multistart's wall time",
                       "evaluations": ms["evaluations"], "evaluations_per_s": ms["evaluations"] / ms["wall_s"]},
        "manifold": {"walks": walks, "settings": fit["manifold"],
                     "wall_s": max((w["wall_s"] for w in walks), default=0.0)},
        "wall_s": time.perf_counter() - t0,
    }
    atomic_write_json(outdir / "fit.json", result)
    return result


def run_fit_extras(targets: dict, config: dict, fitdir) -> dict:
    """What only the report reads, off the pipeline's critical path: the Fig. 2 comparison (three
    optimizers from the same start: convergence.{nc,png}) and the held-out comparison of the walked
    candidates with the published sets -> fit_extras.json {compare, heldout_comparison}, whose keys
    the report reads as fit.json's."""
    import json

    from msdem.fit.compare import compare_optimizers
    from msdem.fit.multistart import _single_threaded_blas, random_starts
    from msdem.tersoff.params import TersoffParams

    fitdir = Path(fitdir)
    fit = fit_settings(config)
    loss = LossFunction(**loss_spec(targets["values"], fit))
    cmp_start = random_starts(loss, fit["compare"]["start"] + 1, fit["seed"] + 1000)[fit["compare"]["start"]]
    tc = time.perf_counter()
    with _single_threaded_blas():
        curves = compare_optimizers(loss, cmp_start, max_evaluations=fit["compare"]["max_evaluations"])
    compare_wall = time.perf_counter() - tc
    _write_convergence(fitdir, curves)
    try:
        walks = json.loads((fitdir / "fit.json").read_text())["manifold"]["walks"]
        listed = json.loads((fitdir / "candidates" / "candidates.json").read_text())
    except (OSError, ValueError, KeyError) as exc:
        raise InputError(f"{fitdir}: no readable fit.json / candidates/candidates.json of `msdem fit` ({exc})") from exc
    walked = {c["name"]: TersoffParams.from_lammps(c["potential"]) for c in listed if c.get("stage") == "manifold"}
    extras = {"compare": {"wall_s": compare_wall, "final": {k: float(v[-1]) for k, v in curves.items()},
                          "evaluations": {k: len(v) for k, v in curves.items()}},
              "heldout_comparison": _heldout_comparison(loss, fit, walked, walks)}
    atomic_write_json(fitdir / "fit_extras.json", extras)
    return extras


WALK_FUNCTIONS = ("residuals_jit", "jacobian_jit", "value")
"""The LossFunction's jitted functions a manifold walk calls (msdem.fit.manifold)."""


def _compile_heldout(reference: str, a_star: float, nonlinear: dict | None) -> None:
    """One held-out evaluation (of the paper's set), for its side effect: the numba relaxations compiled
    into the tree's cache once, in one process (a worker, from the fit's start), instead of in both walk
    workers at once (a fresh clone: 20 s more per walk, measured) and in the screen's jobs after the fit."""
    import os

    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    from msdem.fit.heldout import HeldOut
    from msdem.stability.transferability import load_reference

    HeldOut(load_reference(reference), a_star, nonlinear=nonlinear).evaluate(PAPER_TABLE2)


def _walk(spec: dict, reference: str, nonlinear: dict | None, u0, max_iter: int) -> dict:
    """One manifold walk (a worker process): the JSON-able summary and the end point."""
    import os

    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    from msdem.fit.heldout import HeldOut
    from msdem.fit.manifold import BOUND_TOL, manifold_descent
    from msdem.fit.multistart import _single_threaded_blas, worker_loss
    from msdem.stability.transferability import load_reference

    loss = worker_loss(spec)
    ho = HeldOut(load_reference(reference), loss.a_star, nonlinear=nonlinear)
    with _single_threaded_blas():
        res = manifold_descent(loss, ho, np.asarray(u0, float), max_iter=max_iter)
    lo, hi = np.array(loss.u_bounds()).T
    end = loss.params_of_u(res["u"])
    res["variables_at_bound"] = [{"variable": v, "value": float(getattr(end, v)),
                                  "bound": float(loss.bounds[v][0] if x - a < b - x else loss.bounds[v][1])}
                                 for v, x, a, b in zip(loss.variables, res["u"], lo, hi) if min(x - a, b - x) < BOUND_TOL]
    res["polytype_score"] = ho.polytype_score(res["calc"])
    res["polytype_score_start"] = ho.polytype_score(res["path"][0]["calc"])
    res["loss"] = float(loss.value(res["u"]))
    res["u"] = np.asarray(res["u"]).tolist()
    return res


def _second_stage(spec: dict, fit: dict, loss: LossFunction, kept: list, pool=None,
                  beside=None) -> tuple[list, list]:
    """Walk the first `manifold.candidates` exact candidates along the exact-fit family (one
    process each, `workers` at a time, in `pool`: the starts' `fit_pool`); the walked sets go first in
    `kept`, by held-out score. `beside`: a callable this process runs while the walks run."""
    m = fit["manifold"]
    exact = [c for c in kept if c["loss"] < fit["exact_below"]][: m["candidates"]]
    t0 = time.perf_counter()
    args = [(spec, m["reference"], nonlinear_entries(fit), np.asarray(c["u"]).tolist(), m["max_iter"]) for c in exact]
    futures = [pool.submit(_walk, *a) for a in args] if pool is not None and len(exact) > 1 else None
    if beside is not None:
        beside()
    if not exact:
        log.warning("second stage: no exact candidate to walk from")
        return kept, []
    results = [f.result() for f in futures] if futures is not None else [_walk(*a) for a in args]
    walks, walked = [], []
    for c, r in zip(exact, results):
        h0 = r["path"][0]["screen_score"]
        log.info("second stage from start %d: held-out score %.3f -> %.3f (the screen's; best at step %d; polytypes, "
                 "surfaces, vacancy alone %.3f -> %.3f) in %d steps (%d evaluations, %.0f s), loss %.2e", c["start"], h0,
                 r["score"], r["best_iter"], r["polytype_score_start"], r["polytype_score"], len(r["path"]) - 1,
                 r["evaluations"], r["wall_s"], r["loss"])
        walks.append({"start": c["start"], "score_start": h0, "score": r["score"], "H": r["H"], "calc": r["calc"],
                      "polytype_score_start": r["polytype_score_start"], "polytype_score": r["polytype_score"],
                      "variables_at_bound": r["variables_at_bound"],
                      "best_step": r["best_iter"], "walk_score_end": r["walk_score"],
                      "loss": r["loss"], "max_residual": r["max_residual"], "steps": len(r["path"]) - 1,
                      "evaluations": r["evaluations"], "family_dimension": r["family_dimension"],
                      "wall_s": r["wall_s"], "path": [{k: v for k, v in s.items() if k != "calc"} for s in r["path"]]})
        walked.append({"start": c["start"], "u": np.asarray(r["u"]), "loss": r["loss"], "nfev": r["evaluations"],
                       "nit": len(r["path"]) - 1, "stage": "manifold", "heldout_score": r["score"]})
    walked.sort(key=lambda w: w["heldout_score"])
    log.info("second stage: %d walks, %.0f s", len(walks), time.perf_counter() - t0)
    return walked + kept, walks


def comparison_sets() -> dict:
    """The published sets the fit is measured against: the paper's Table 2 and Tersoff's Si(B)
    (PRB 37, 6991 (1988): LAMMPS's Si.tersoff) and Si(C) (PRB 38, 9902 (1988): SiCGe.tersoff)."""
    from msdem.lammps_runner import potentials_dir
    from msdem.tersoff.params import TersoffParams

    d = potentials_dir()
    return {"paper": PAPER_TABLE2, "Si(B)": TersoffParams.from_lammps(d / "Si.tersoff"),
            "Si(C)": TersoffParams.from_lammps(d / "SiCGe.tersoff", "Si(C)")}


def _heldout_comparison(loss: LossFunction, fit: dict, walked: dict, walks) -> dict:
    """Target RMS (seven properties at a*) and held-out score (numba relaxations at each set's own
    a0, msdem.stability.transferability; the nonlinear entries at that a0 too) of the published sets and
    the walked candidates, with the polytype-only score and the nonlinear constants beside it: the points
    of the trade-off figure (msdem/report/fit_transfer.py) and the report's nonlinear table."""
    from msdem.fit.heldout import score_entries, weighted_score
    from msdem.nonlinear import TOEC_KEYS, elastic_constants_fast, nonlinear_values
    from msdem.properties import diamond_properties, equilibrium_lattice_constant
    from msdem.stability import transferability as tr

    if fit["manifold"]["candidates"] <= 0:
        return {}
    ref = tr.load_reference(fit["manifold"]["reference"])
    nl_entries = nonlinear_entries(fit) or {}
    sets = {**comparison_sets(), **walked}  # walked: name -> parameters of the candidates of the second stage
    out = {}
    for name, p in sets.items():
        props = diamond_properties(p, loss.a_star)
        rel = [(props[k] - loss.targets[k]) / loss.targets[k] for k in PROPERTY_KEYS7]
        a0 = equilibrium_lattice_constant(p)
        s = {k: tr.cubic_structure(p, k) for k in ("sc", "bcc", "fcc")}
        s["beta_tin"] = tr.beta_tin(p)
        from msdem.crystal import PRIM_CELL, PRIM_SITES
        from msdem.tersoff.kernel import TersoffNumba

        e_d = TersoffNumba(p).compute(a0 * PRIM_SITES, a0 * PRIM_CELL)[0] / 2.0
        calc = {f"dE_{k}": v["E_eV_atom"] - e_d for k, v in s.items()}
        calc["gamma_100"] = tr.surface_energy(p, a0, "100")["gamma_J_m2"]
        calc["gamma_111"] = tr.surface_energy(p, a0, "111")["gamma_J_m2"]
        calc["E_vac"] = tr.vacancy_formation(p, a0)["E_vac_eV"]
        nonlinear = elastic_constants_fast(p, a0)
        calc.update(nonlinear_values(p, a0, tuple(nl_entries)) if nl_entries else {})
        curves = {k: r for k, r in nl_entries.items() if "direction" in r and r["weight"] > 0}
        out[name] = {"target_rms_rel": float(np.sqrt(np.mean(np.square(rel)))), "a0_A": a0,
                     "heldout_score": weighted_score(calc, score_entries(ref, nl_entries)),
                     "polytype_score": weighted_score(calc, score_entries(ref)), "calc": calc,
                     **({"curve_score": weighted_score(calc, curves)} if curves else {}),
                     "nonlinear": {k: nonlinear[k] for k in (*TOEC_KEYS, "B_prime", "beta_100")},
                     "beta_tin_c_over_a": s["beta_tin"]["c_over_a"]}
    for w in walks:
        out[f"start{w['start']}"] = {"target_rms_rel": 0.0, "heldout_score": w["score_start"], "walk_start": True}
    return out


def _write_candidates_nc(path, params, kept, reports):
    import xarray as xr

    names = list(LAMMPS_FIELDS)
    ds = xr.Dataset(
        {
            "parameters": (("candidate", "parameter"), np.array([p.as_array() for p in params])),
            "loss": (("candidate",), np.array([c["loss"] for c in kept])),
            "rms_rel_error": (("candidate",), np.array([r["rms_rel_error"] for r in reports])),
            "properties": (("candidate", "property"), np.array([[r["properties"][k] for k in PROPERTY_KEYS7] for r in reports])),
            "start": (("candidate",), np.array([c["start"] for c in kept])),
        },
        coords={"candidate": np.arange(len(kept)), "parameter": names, "property": list(PROPERTY_KEYS7)},
        attrs={"title": "msdem Tersoff fit candidates (k best distinct)", "conventions": "CF-1.8",
               "parameter_units": "A, B: eV; lam1, lam2, lam3: 1/angstrom; R, D: angstrom; others 1",
               "property_units": "Ec: eV/atom; others GPa; evaluated at a*"},
    )
    ds["loss"].attrs = {"long_name": "loss of eq. 13", "units": "1"}
    ds["rms_rel_error"].attrs = {"long_name": "RMS relative error of the seven properties", "units": "1"}
    ds["parameters"].attrs = {"long_name": "Tersoff parameters in LAMMPS field order"}
    ds["properties"].attrs = {"long_name": "diamond properties at a*"}
    atomic_write_netcdf(ds, path)


def _write_convergence(outdir, curves):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import xarray as xr

    n = max(len(v) for v in curves.values())
    data = np.full((len(curves), n), np.nan)
    for i, v in enumerate(curves.values()):
        data[i, : len(v)] = v
    ds = xr.Dataset({"loss": (("method", "evaluation"), data)},
                    coords={"method": list(curves), "evaluation": np.arange(1, n + 1)},
                    attrs={"title": "optimizer convergence from the same start (Fig. 2)", "conventions": "CF-1.8"})
    ds["loss"].attrs = {"long_name": "best loss (eq. 13) so far", "units": "1"}
    ds["evaluation"].attrs = {"long_name": "loss evaluations (L-BFGS-B: loss + forward-mode gradient)", "units": "1"}
    atomic_write_netcdf(ds, Path(outdir) / "convergence.nc")
    fig, ax = plt.subplots(figsize=(6, 4))
    for name, v in curves.items():
        ax.semilogy(np.arange(1, len(v) + 1), np.maximum(v, 1e-32), label=name)
    ax.set_xlabel("loss evaluations")
    ax.set_ylabel("best loss so far (eq. 13)")
    ax.set_title("Convergence from the same start (cf. the paper's Fig. 2)")
    ax.legend()
    ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    atomic_savefig(fig, Path(outdir) / "convergence.png", dpi=120)
    plt.close(fig)
