"""The trade-off between the seven targets and the held-out properties: a Pareto front by continuation.

The exact fits (target RMS 0) cannot reach every held-out property (msdem.fit.manifold stops at a
local minimum of the held-out error H on the exact-fit family). How much target error buys how much
held-out improvement is traced by the weighted sums

    minimize F_w(u) = H(u) + w T(u) + W_A (dE/da(a*))²,   T(u) = (1/7) Σ_k rel_k(u)²,   u in fit.bounds

for weights w from `weight_max` down to `weight_min` (geometric), each solved by L-BFGS-B from the
previous point (rel_k the relative errors of Ec, B, C′, C11, C12, C44⁰, C44 at a*, so sqrt(T) is the
"target RMS" of fit.json and of the report; u, H as in msdem.fit.loss and msdem.fit.heldout, H's
gradient by the envelope theorem and JAX, T's from the residuals' JAX Jacobian). The front starts at
w = ∞: the walked exact fit itself. Every solution is then put back on dE/da = 0 at a* (Newton steps
along ∇(dE/da)): the front's sets are in equilibrium at the target a0, which keeps the held-out
quantities taken at a* (diamond, surfaces, vacancy cell) exact. A weighted sum finds the convex part
of the front only, and each point is a local optimum from its warm start.

Each front point is then recomputed on the independent path the screen and the published sets use
(`independent_record`): polytypes by global volume scans (msdem.stability.transferability) at the
set's own a0, the vacancy relaxed from the seeded start, and the seven targets by the paper's central
differences (eq. 16) of the numba kernel (no JAX).
"""

from __future__ import annotations

import logging
import time

import numpy as np

from msdem.fit.loss import PROPERTY_KEYS7, RESIDUAL_KEYS
from msdem.nonlinear import beta_100

log = logging.getLogger(__name__)

_IDX7 = [RESIDUAL_KEYS.index(k) for k in PROPERTY_KEYS7]
_IGRAD = RESIDUAL_KEYS.index("grad")
#: H of a trial point whose relaxations fail (the L-BFGS-B line search then steps back)
FAILED_H = 1.0e3


class _Constraints:
    """T(u) (mean square relative error of the seven targets) and dE/da at a*, with their gradients
    from the residuals' JAX Jacobian that the retraction compiles already (no further compile)."""

    def __init__(self, loss):
        self.loss, self._key = loss, None

    def _at(self, u):
        from msdem.fit.manifold import _jacobian

        u = np.asarray(u, float)
        if self._key != u.tobytes():
            r = np.asarray(self.loss.residuals_jit(u))
            j = _jacobian(self.loss, u)
            self._key, self._r, self._j = u.tobytes(), r, j
        return self._r, self._j

    def ms(self, u) -> float:
        r, _ = self._at(u)
        return float(np.mean(r[_IDX7] ** 2))

    def ms_grad(self, u) -> np.ndarray:
        r, j = self._at(u)
        return 2.0 * r[_IDX7] @ j[_IDX7] / len(_IDX7)

    def grad_a(self, u) -> float:
        return float(self._at(u)[0][_IGRAD])

    def grad_a_grad(self, u) -> np.ndarray:
        return self._at(u)[1][_IGRAD]


class _Objective:
    """H(u) and dH/du, relaxations warm-started from one fixed state (so H is a function of u alone),
    the last evaluation cached; a trial point whose relaxation fails gets H = FAILED_H."""

    def __init__(self, loss, heldout, state):
        self.loss, self.heldout, self.state = loss, heldout, state
        self.key, self.evaluations = None, 0

    def __call__(self, u):
        from msdem.fit.manifold import _grad_u

        u = np.asarray(u, float)
        if self.key == u.tobytes():
            return self.last
        self.evaluations += 1
        try:
            h, gp, calc, state = self.heldout.evaluate(self.loss.params_of_u(u), self.state)
            out = (h, _grad_u(self.loss, u, gp), calc, state) if np.isfinite(h) else None
        except Exception as exc:  # noqa: BLE001 - a trial point whose relaxation breaks is just rejected
            log.debug("trial point rejected: %s", exc)
            out = None
        if out is None:
            out = (FAILED_H, np.zeros_like(u), None, None)
        self.key, self.last = u.tobytes(), out
        return out


#: the trade-off front's cap on a trial point's vacancy relaxation (msdem.fit.heldout.HeldOut.vacancy_max_iter)
FRONT_VACANCY_MAX_ITER = 500
#: ... and on how far an iterate may carry an atom from the weight's relaxed vacancy (HeldOut.vacancy_max_shift_A),
#: a third of the bond length: the accepted trial points move their atoms a median 4e-4 Å and a 90th
#: percentile 0.03 Å from it, while every relaxation that passed 1 Å (24 of 462 on the default front) was a
#: collapse that ran on to 9-1800 Å and the 500-iteration cap, at up to 9 ms a force call among up to 72
#: neighbours against 0.36 ms among 4 (46 s of the front's 77: docs/data/pipeline_levers.json)
FRONT_VACANCY_MAX_SHIFT_A = 0.8


def hold_a0(loss, cons, u, tol: float = 1e-12, max_iter: int = 20):
    """Newton steps along ∇(dE/da) until dE/da(a*) = 0 (|·| < tol eV/Å): the nearest set in
    equilibrium at a*; None if it does not converge or leaves fit.bounds."""
    lo, hi = np.array(loss.u_bounds()).T
    u = np.asarray(u, float).copy()
    for _ in range(max_iter):
        g = cons.grad_a(u)
        if abs(g) < tol:
            return u
        n = cons.grad_a_grad(u)
        u = u - g * n / (n @ n)
        if np.any(u < lo) or np.any(u > hi):
            return None
    return None


def _point(loss, cons, heldout, w, u, h, calc, state, **extra) -> dict:
    rep = loss.report(u)
    if "C111" in calc:  # β₁₀₀ of the point: its own C11 (the targets' property at a*) and its relaxed C111
        extra["beta_100"] = beta_100(rep["properties"]["C11"], float(calc["C111"]))
    return {"weight": float(w), "target_rms_rel": rep["rms_rel_error"], "H": float(h),
            "heldout_score": heldout.score(calc), "polytype_score": heldout.polytype_score(calc),
            "calc": {k: float(v) for k, v in calc.items()},
            "rel_errors": rep["rel_errors"], "dE_da_eV_A": cons.grad_a(u),
            "params": loss.params_of_u(u), "u": np.asarray(u, float), "state": state, **extra}


def front_weights(points: int, weight_max: float, weight_min: float) -> np.ndarray:
    """`points` weights w from weight_max down to weight_min, geometric."""
    return np.geomspace(weight_max, weight_min, points)


def pareto_front(loss, heldout, u0, weights, *, max_iter: int, grad_weight: float = 1.0e3) -> list[dict]:
    """The front points (dicts): the exact start u0 (w = ∞), then one point per weight (decreasing)."""
    from scipy.optimize import minimize

    from msdem.fit.manifold import retract

    if np.any(np.diff(weights) >= 0) or np.any(np.asarray(weights) <= 0):
        raise ValueError("weights must be positive and decrease")
    cons = _Constraints(loss)
    u = retract(loss, u0)
    if u is None:
        raise RuntimeError("the front's start is not on (or near) the exact-fit manifold")
    h, _, calc, state = heldout.evaluate(loss.params_of_u(u))
    front = [_point(loss, cons, heldout, np.inf, u, h, calc, state, evaluations=1, iterations=0, wall_s=0.0,
                    message="the exact walked fit")]
    bounds = loss.u_bounds()
    # a trial point whose vacancy does not relax in 500 iterations from the weight's start state is rejected:
    # the walked fit's relaxations take a median 10 and a 90th percentile 30, while one in 150 trial points ran
    # to the 5000-iteration limit (15 s each: with the curve entries, most of the front's time); and one whose
    # vacancy iterates carry an atom past FRONT_VACANCY_MAX_SHIFT_A from that state is rejected as soon as they do
    heldout.vacancy_max_iter = FRONT_VACANCY_MAX_ITER
    heldout.vacancy_max_shift_A = FRONT_VACANCY_MAX_SHIFT_A
    for w in weights:
        t0 = time.perf_counter()
        prev = front[-1]
        obj = _Objective(loss, heldout, prev["state"])

        def f(x, w=w, obj=obj):
            hx, gx = obj(x)[:2]
            ga = cons.grad_a(x)
            return (hx + w * cons.ms(x) + grad_weight * ga * ga,
                    gx + w * cons.ms_grad(x) + 2.0 * grad_weight * ga * cons.grad_a_grad(x))

        res = minimize(f, prev["u"], jac=True, method="L-BFGS-B", bounds=bounds,
                       options={"maxiter": max_iter, "ftol": 1e-12, "gtol": 1e-9})
        ub = hold_a0(loss, cons, res.x)
        hb, _, calcb, stateb = obj(ub) if ub is not None else (FAILED_H, None, None, None)
        message = str(res.message)
        if calcb is None or hb + w * cons.ms(ub) > prev["H"] + w * cons.ms(prev["u"]):
            ub, hb, calcb, stateb = prev["u"], prev["H"], prev["calc"], prev["state"]  # no better point
            message += "; kept the previous point"
        front.append(_point(loss, cons, heldout, w, ub, hb, calcb, stateb, evaluations=obj.evaluations,
                            iterations=int(res.nit), wall_s=time.perf_counter() - t0, message=message))
        p = front[-1]
        log.info("weight %.3g: target RMS %.4f, held-out score %.4f (%d evaluations, %.1f s; %s)", w,
                 p["target_rms_rel"], p["heldout_score"], obj.evaluations, p["wall_s"], message)
    heldout.vacancy_max_iter = heldout.vacancy_max_shift_A = None
    return front


# ---- the independent recomputation ------------------------------------------------------------
def independent_record(params, targets: dict, reference: dict, fd_step: float = 1e-3,
                       nonlinear: dict | None = None) -> dict:
    """Target RMS and held-out properties of one set on the path of the screen (no JAX): the seven
    targets at a* by central differences of the numba kernel (eq. 16, Richardson-extrapolated), the held-out quantities at the
    set's own a0 (global volume scans, relaxed vacancy), the score as msdem.stability.transferability."""
    from msdem.crystal import PRIM_CELL, PRIM_SITES
    from msdem.properties import equilibrium_lattice_constant, richardson_properties
    from msdem.stability import transferability as tr
    from msdem.tersoff.kernel import TersoffNumba

    a_star = float(targets["a0"])
    fd = richardson_properties(params, a_star, fd_step)  # eq. 16, Richardson-extrapolated (INDEPENDENT_TOL)
    rel = {k: (fd[k] - targets[k]) / targets[k] for k in PROPERTY_KEYS7}
    a0 = equilibrium_lattice_constant(params)
    e_d = TersoffNumba(params).compute(a0 * PRIM_SITES, a0 * PRIM_CELL)[0] / 2.0
    calc = {f"dE_{k}": tr.cubic_structure(params, k)["E_eV_atom"] - e_d for k in ("sc", "bcc", "fcc")}
    bt = tr.beta_tin(params)
    calc["dE_beta_tin"] = bt["E_eV_atom"] - e_d
    for miller in ("100", "111"):
        calc[f"gamma_{miller}"] = tr.surface_energy(params, a0, miller)["gamma_J_m2"]
    calc["E_vac"] = tr.vacancy_formation(params, a0)["E_vac_eV"]
    if nonlinear:  # at the set's own a0 (the front holds a0 = a*), by the same differences of the numba stress
        from msdem.nonlinear import nonlinear_values

        calc.update(nonlinear_values(params, a0, tuple(nonlinear)))
    return {"target_rms_rel": float(np.sqrt(np.mean(np.square(list(rel.values()))))), "rel_errors": rel,
            "a0_A": a0, "calc": calc, "heldout_score": heldout_score(calc, reference, nonlinear),
            "beta_tin_c_over_a": bt["c_over_a"]}


def heldout_score(calc: dict, reference: dict, nonlinear: dict | None = None) -> float:
    """The screen's score of `calc` (msdem.fit.heldout.weighted_score over the held-out and nonlinear entries)."""
    from msdem.fit.heldout import score_entries, weighted_score

    return weighted_score(calc, score_entries(reference, nonlinear))


# ---- what a front must satisfy, and where it crosses a set ------------------------------------
def check_front(front: list[dict], start_score: float, score_tol: float = 1e-6, rms_tol: float = 1e-9,
                grad_tol_eV_A: float = 1e-10) -> list[str]:
    """Failures of a front (list of {weight, target_rms_rel, heldout_score, dE_da_eV_A}); empty when
    sound: the first point (w = ∞) is the exact walked fit (its score `start_score`), every point is in
    equilibrium at a*, the target RMS does not fall as w falls (a property of weighted-sum optima), and
    no point is dominated by another (lower or equal target RMS and lower held-out score)."""
    bad = []
    if not front:
        return ["the front is empty"]
    first = front[0]
    if first["weight"] != np.inf or first["target_rms_rel"] > rms_tol:
        bad.append(f"the first point is not the exact fit (target RMS {first['target_rms_rel']:.3g})")
    if abs(first["heldout_score"] - start_score) > score_tol * max(1.0, abs(start_score)):
        bad.append(f"the exact end scores {first['heldout_score']:.6g}, the walked exact fit {start_score:.6g}")
    for i, p in enumerate(front):
        if abs(p.get("dE_da_eV_A", 0.0)) > grad_tol_eV_A:
            bad.append(f"point {i}: dE/da at a* is {p['dE_da_eV_A']:.3g} eV/Å (a0 not held)")
        if i > 0 and p["target_rms_rel"] < front[i - 1]["target_rms_rel"] - rms_tol:
            bad.append(f"point {i}: target RMS {p['target_rms_rel']:.6g} below the previous point's at a larger weight")
        for j, q in enumerate(front):
            if (j != i and q["target_rms_rel"] <= p["target_rms_rel"] + rms_tol
                    and q["heldout_score"] < p["heldout_score"] - score_tol):
                bad.append(f"point {i} (RMS {p['target_rms_rel']:.4g}, score {p['heldout_score']:.4g}) is dominated "
                           f"by point {j} (RMS {q['target_rms_rel']:.4g}, score {q['heldout_score']:.4g})")
    return bad


def non_dominated(points: list[dict], score_tol: float = 1e-6, rms_tol: float = 1e-9) -> tuple[list, list]:
    """(kept, dropped): a point is dropped when another has lower or equal target RMS and a lower
    held-out score (a local optimizer stopped at its iteration cap can leave such a point)."""
    kept, dropped = [], []
    for i, p in enumerate(points):
        better = [j for j, q in enumerate(points) if j != i and q["target_rms_rel"] <= p["target_rms_rel"] + rms_tol
                  and q["heldout_score"] < p["heldout_score"] - score_tol]
        (dropped if better else kept).append({**p, "dominated_by": better} if better else p)
    return kept, dropped


def crossing(front: list[dict], score: float) -> dict:
    """Where the front first reaches `score`: the first front point at or below it, and the target
    RMS linearly interpolated between it and the point before (None where the front never does)."""
    rms = [p["target_rms_rel"] for p in front]
    sc = [p["heldout_score"] for p in front]
    k = next((i for i, s in enumerate(sc) if s <= score), None)
    if k is None:
        return {"reached": False, "point": None, "target_rms_rel": None,
                "best_score": min(sc), "at_max_rms": rms[-1]}
    if k == 0:
        x = rms[0]
    else:
        x = rms[k - 1] + (score - sc[k - 1]) * (rms[k] - rms[k - 1]) / (sc[k] - sc[k - 1])
    return {"reached": True, "point": k, "target_rms_rel": float(x), "point_target_rms_rel": rms[k],
            "point_score": sc[k]}


def score_at(front: list[dict], rms: float) -> float:
    """The lowest held-out score among the front points whose target RMS is at most `rms`."""
    return min(p["heldout_score"] for p in front if p["target_rms_rel"] <= rms + 1e-12)


# ---- the stage: results/fit/pareto.json -------------------------------------------------------
PUBLISHED = ("paper", "Si(B)", "Si(C)")
#: agreement of a front point with its independent recomputation (tests/fit/test_fit_pareto.py). Polytype dE
#: and surface energies: both paths relax to ≲1e-12 eV/atom (Brent in V to 1e-6 Å³, L-BFGS-B for β-tin)
#: at a0 = a* (dE/da held to 1e-12 eV/Å), while two distinct local minima differ by ≳1e-4 eV/atom, so
#: 1e-6 tells "the same minimum" from "another one"; vacancy: 215 atoms relaxed to 1e-5 eV/Å from two
#: starts (energy error ≲ N fmax²/k ~ 1e-7 eV), distinct configurations ≳1e-3 eV apart: 1e-5 eV; target
#: RMS: Richardson-extrapolated eq. 16 (h = 2e-3, 1e-3): O(h⁴) ~ 1e-10, round-off ~ 4 ε|E| / (h² E″) ~ 3e-10
INDEPENDENT_TOL = {"dE_sc": 1e-6, "dE_beta_tin": 1e-6, "dE_bcc": 1e-6, "dE_fcc": 1e-6, "gamma_100": 1e-6,
                   "gamma_111": 1e-6, "E_vac": 1e-5, "target_rms_rel": 1e-8,
                   # the nonlinear entries (GPa; B′ 1): differences at the set's own a0 against a* (equal to 1e-12 Å)
                   **{k: 1e-3 for k in ("C111", "C112", "C123", "C144", "C155", "C456")}, "B_prime": 1e-5}
#: a uniaxial-curve entry's tolerance (GPa): the same numba curve at a0 against a*, and the fast moduli's O(h²)
CURVE_TOL_GPA = 1e-5


def independent_tolerance(key: str) -> float:
    """INDEPENDENT_TOL's tolerance of an entry, CURVE_TOL_GPA for a curve point (msdem.nonlinear.curve_key)."""
    return CURVE_TOL_GPA if key.startswith("sigma_nl_") else INDEPENDENT_TOL[key]


def load_candidates(list_path, nc_path) -> list[dict]:
    """candidates.json's entries (name, stage, heldout_score), each with its TersoffParams from
    candidates.nc (the same order: the fit writes both)."""
    import dataclasses

    from msdem.config import load_json
    from msdem.errors import InputError
    from msdem.io_utils import open_netcdf
    from msdem.tersoff.params import LAMMPS_FIELDS, PAPER_TABLE2

    cands = load_json(list_path, "candidates.json")
    with open_netcdf(nc_path, "candidates netCDF") as ds:
        table = ds["parameters"].values
        names = [str(x) for x in ds["parameter"].values]
    if len(table) != len(cands) or names != list(LAMMPS_FIELDS):
        raise InputError(f"{nc_path}: {len(table)} candidates with fields {names}, but {list_path} lists "
                         f"{len(cands)} (expected the LAMMPS fields {list(LAMMPS_FIELDS)})")
    return [{**c, "params": dataclasses.replace(PAPER_TABLE2, **dict(zip(names, map(float, row))))}
            for c, row in zip(cands, table)]


def _walked_start(candidates: list, comparison: dict) -> dict | None:
    """The walked exact fit (stage 'manifold') with the lowest held-out score as the screen computes it
    (fit_extras.json's heldout_comparison, global scans at the set's own a0)."""
    walked = [c for c in candidates if c.get("stage") == "manifold" and c["name"] in comparison]
    return min(walked, key=lambda c: comparison[c["name"]]["heldout_score"]) if walked else None


def independent_differences(point: dict, independent: dict) -> dict:
    """|front − independent| of each held-out quantity and of the target RMS."""
    d = {k: abs(point["calc"][k] - independent["calc"][k]) for k in point["calc"]}
    d["target_rms_rel"] = abs(point["target_rms_rel"] - independent["target_rms_rel"])
    return d


def run_pareto(targets: dict, config: dict, fit_json: dict, candidates: list, output) -> dict:
    """The front from the best walked exact fit (candidates.json, stage 'manifold'), each point
    recomputed independently; points another point dominates go to `dominated` (kept for the record);
    the published sets' points from fit_extras.json's heldout_comparison."""
    import os

    os.environ.setdefault("JAX_PLATFORMS", "cpu")
    from msdem.fit.heldout import HeldOut
    from msdem.fit.loss import LossFunction
    from msdem.fit.multistart import _single_threaded_blas
    from msdem.fit.run import fit_settings, loss_spec, nonlinear_entries
    from msdem.io_utils import atomic_write_json
    from msdem.stability import params_dict
    from msdem.stability.transferability import load_reference

    t0 = time.perf_counter()
    fit = fit_settings(config)
    settings = fit["pareto"]
    comparison = fit_json.get("heldout_comparison") or {}
    published = {k: comparison[k] for k in PUBLISHED if k in comparison}
    start = _walked_start(candidates, comparison)
    out = {"settings": settings, "published": published, "front": [], "crossing": {}, "checks": {}}
    if start is None:
        out["reason"] = "no walked exact fit (fit.manifold.candidates = 0): no front"
        atomic_write_json(output, out)
        return out
    weights = front_weights(settings["points"], settings["weight_max"], settings["weight_min"])
    ref = load_reference(fit["manifold"]["reference"])
    nonlinear = nonlinear_entries(fit)
    loss = LossFunction(**loss_spec(targets["values"], fit))
    ho = HeldOut(ref, loss.a_star, nonlinear=nonlinear)
    with _single_threaded_blas():
        front = pareto_front(loss, ho, loss.u_of_params(start["params"]), weights, max_iter=settings["max_iter"])
    t_front = time.perf_counter() - t0
    rows, diffs = [], {}
    for p in front:
        ind = independent_record(p["params"], targets["values"], ref, nonlinear=nonlinear)
        d = independent_differences(p, ind)
        for k, v in d.items():
            diffs[k] = max(diffs.get(k, 0.0), v)
        rows.append({**{k: v for k, v in p.items() if k not in ("u", "state", "params", "weight")},
                     "weight": None if p["weight"] == np.inf else p["weight"],
                     "params": params_dict(p["params"]), "independent": ind, "independent_diff": d})
    rows, dominated = non_dominated(rows)
    screen_score = comparison[start["name"]]["heldout_score"]
    out.update(start={"candidate": start["name"], "heldout_score": screen_score,
                      "walk_recorded_score": start["heldout_score"]},
               weights=[float(x) for x in weights], front=rows, dominated=dominated)
    out["crossing"] = {k: crossing(rows, c["heldout_score"]) for k, c in published.items()}
    out["score_at_published_rms"] = {k: score_at(rows, c["target_rms_rel"]) for k, c in published.items()}
    failures = check_front([{**r, "weight": np.inf if r["weight"] is None else r["weight"]} for r in rows],
                           screen_score)
    failures += [f"independent recomputation: {k} differs by up to {v:.3g} (tolerance {independent_tolerance(k):g})"
                 for k, v in diffs.items() if v > independent_tolerance(k)]
    if abs(start["heldout_score"] - screen_score) > 1e-6:
        out["start"]["note"] = ("the walk's own score differs from the screen's for the same set: its warm-started "
                                "relaxations followed another local minimum (β-tin c/a)")
    out["checks"] = {"failures": failures, "independent_max_abs_diff": diffs, "tolerances": {k: independent_tolerance(k) for k in diffs}}
    for f in failures:
        log.warning("pareto front: %s", f)
    out["wall_s"] = {"front": t_front, "independent": time.perf_counter() - t0 - t_front,
                     "total": time.perf_counter() - t0}
    atomic_write_json(output, out)
    return out
