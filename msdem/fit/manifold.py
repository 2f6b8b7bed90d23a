"""Second fit stage: move along the exact-fit family to lower the held-out error.

The exact fits of eq. 13 form a manifold M = {u : r(u) = 0} (r the eight residuals of
msdem.fit.loss, u the optimizer variables), of dimension len(u) − rank J, J = ∂r/∂u. On it the
seven targets hold; the held-out error H (msdem.fit.heldout) differs. Projected gradient descent:

    d = −N Nᵀ ∇_u H           N: orthonormal null-space basis of J (SVD, rank cut rank_tol·s_max)
    u' = retract(u + α d)      Gauss–Newton u ← u − J⁺ r(u) until max|r| < retract_tol
    accept if H(u') < H(u)     (else α /= 2; after an accepted step α grows by 1.5, to max_step)

∇_u H = (∂p/∂u)ᵀ ∇_p H by a JAX vector–Jacobian product of the parameter map. The walk stops
after `max_iter` accepted steps, when the projected gradient vanishes, or when α falls below
`min_step`. Every accepted point is exact on the targets to `retract_tol` (relative residuals).
A variable on its fit.bounds bound that the descent would push outward is held there (its unit
row joins J for the null space, and the retraction moves the other variables only).

H is evaluated with warm-started relaxations (smooth along the path); every accepted point is also
scored as the stability screen scores it (`HeldOut.screen_view`: β-tin relaxed afresh). Where the
tracked β-tin has left the screen's (it slid towards diamond), the walk re-seeds β-tin there and
descends from the screen's value; it returns the accepted point of lowest screen score.
"""

from __future__ import annotations

import logging
import time

import numpy as np

log = logging.getLogger(__name__)

BOUND_TOL = 1e-3  # optimizer-variable distance within which a variable counts as on its bound


def _grad_u(loss, u, grad_p):
    """dH/du from dH/dp: the vector-Jacobian product of the parameter map (compiled in LossFunction)."""
    return np.asarray(loss.p_of_u_vjp(np.asarray(u, float), np.asarray(grad_p, float)))


def _jacobian(loss, u):
    return np.asarray(loss.jacobian_jit(np.asarray(u, float)))


def retract(loss, u, tol: float = 1e-12, max_iter: int = 30, rank_tol: float = 1e-9, fixed=None):
    """Gauss–Newton back onto r(u) = 0 (minimum-norm steps in the variables not `fixed`); None if
    it does not converge or leaves the bounds."""
    u = np.asarray(u, float).copy()
    lo, hi = np.array(loss.u_bounds()).T
    free = np.ones(len(u), bool) if fixed is None else ~np.asarray(fixed, bool)
    for _ in range(max_iter):
        r = np.asarray(loss.residuals_jit(u))
        if not np.all(np.isfinite(r)):
            return None
        if np.max(np.abs(r)) < tol:
            return u
        j = _jacobian(loss, u)
        u[free] = u[free] - np.linalg.pinv(j[:, free], rcond=rank_tol) @ r
        if np.any(u < lo) or np.any(u > hi):
            return None
    return None


def null_space(j, rank_tol: float = 1e-7):
    _, s, vt = np.linalg.svd(j)
    rank = int(np.sum(s > rank_tol * s[0]))
    return vt[rank:].T, rank


def manifold_descent(loss, heldout, u0, *, max_iter: int, step0: float = 0.05, min_step: float = 1e-4,
                     max_step: float = 2.0,
                     rank_tol: float = 1e-7, retract_tol: float = 1e-12, time_limit_s: float | None = None) -> dict:
    """Projected-gradient walk from the exact fit u0; returns the path and the best point."""
    t0 = time.perf_counter()
    lo, hi = np.array(loss.u_bounds()).T
    u = retract(loss, u0, retract_tol)
    if u is None:
        raise RuntimeError("the start is not on (or near) the exact-fit manifold")
    h, gp, calc, state = heldout.evaluate(loss.params_of_u(u))

    def point(it, u, h, calc, step):
        screen = heldout.screen_view(loss.params_of_u(u), calc)
        return {"iter": it, "H": h, "score": heldout.score(calc), "screen_score": heldout.score(screen),
                "calc": calc, "screen_calc": screen, "step": step, "u": np.asarray(u, float)}

    path = [point(0, u, h, calc, 0.0)]
    alpha = step0
    evaluations = 1
    dim = None
    for it in range(1, max_iter + 1):
        if time_limit_s is not None and time.perf_counter() - t0 > time_limit_s:
            break
        j = _jacobian(loss, u)
        g = _grad_u(loss, u, gp)
        # variables on a bound that the descent pushes outward are held (rows e_i added to J)
        active = np.zeros(len(u), bool)
        for _ in range(len(u)):
            rows = np.vstack([j, np.eye(len(u))[active]]) if active.any() else j
            n, rank = null_space(rows, rank_tol)
            d = -n @ (n.T @ g)
            push = ((u >= hi - BOUND_TOL) & (d > 0)) | ((u <= lo + BOUND_TOL) & (d < 0))
            if not (push & ~active).any():
                break
            active |= push
        dim = null_space(j, rank_tol)[0].shape[1]
        norm = float(np.max(np.abs(d)))
        if norm < 1e-12:
            break
        d = d / norm  # α is the largest change of one optimizer variable
        accepted = False
        while alpha >= min_step:
            ut = retract(loss, np.clip(u + alpha * d, lo, hi), retract_tol, fixed=active)
            if ut is not None:
                try:
                    ht, gpt, calct, statet = heldout.evaluate(loss.params_of_u(ut), state)
                    evaluations += 1
                except Exception as exc:  # noqa: BLE001 - a broken trial point is just rejected
                    log.debug("trial point rejected: %s", exc)
                    ht = np.inf
                if np.isfinite(ht) and ht < h:
                    u, h, gp, calc, state = ut, ht, gpt, calct, statet
                    path.append(point(it, u, h, calc, alpha))
                    if abs(path[-1]["screen_calc"].get("dE_beta_tin", 0.0) - calc.get("dE_beta_tin", 0.0)) > 1e-6:
                        # the tracked β-tin left the screen's minimum (the slide towards diamond): walk on
                        # from the screen's β-tin (H is re-evaluated there; the next steps descend that)
                        h, gp, calc, state = heldout.evaluate(loss.params_of_u(u), {k: v for k, v in state.items()
                                                                                    if k != "beta_tin"})
                        evaluations += 1
                        path[-1]["reset_beta_tin"] = True
                    alpha = min(1.5 * alpha, max_step)
                    accepted = True
                    break
            alpha *= 0.5
        if not accepted:
            break
    best = min(path, key=lambda q: (q["screen_score"], -q["iter"]))
    ub = best["u"]
    return {"u": ub, "H": float(best["screen_score"] ** 2), "score": best["screen_score"], "calc": best["screen_calc"],
            "best_iter": best["iter"], "walk_H": h, "walk_score": heldout.score(calc),
            "path": [{k: v for k, v in q.items() if k not in ("u", "screen_calc")} for q in path],
            "evaluations": evaluations, "family_dimension": dim, "wall_s": time.perf_counter() - t0,
            "max_residual": float(np.max(np.abs(np.asarray(loss.residuals_jit(ub)))))}
