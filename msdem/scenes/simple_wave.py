"""The exact 1-D solution of a plate wave from a ramped piston: the simple wave, its crossing, its shock.

A single crystal under uniaxial strain obeys ρ0 u_tt = ∂σ(ε)/∂X (X Lagrangian, σ = σ_xx = P_xx, ε = ∂u/∂X,
compression ε < 0). A piston at X = 0 moving at v(t) = v0·(1 − cos πt/τ)/2 for t < τ, v0 after, drives a
right-going simple wave: the velocity level v leaves the piston at

    t_v = (τ/π)·arccos(1 − 2v/v0)                       (the ramp inverse)

and travels at the Lagrangian sound speed of its strain,

    c(ε) = (σ′(ε)/ρ0)^½,    v(ε) = −∫₀^ε c(ε′) dε′      (v > 0 where ε < 0: the Riemann invariant),

so X_v(t) = c_v·(t − t_v). Where c rises with the level (dc/dv = −σ″/(2ρ0c²) > 0: σ concave in
compression, β₁₀₀ > 0 along [100]) the characteristics converge; the first two cross at

    t* = min_v [t_v + c_v·t_v′/c_v′],    X* = c_v²·t_v′/c_v′ at that v,

for the cosine ramp ≈ (4/π)·c0²τ/(β·v0) with c ≈ c0 + βv/2 (the issue's estimate; exact here). Where
dc/dv ≤ 0 at every level (a softening crystal, or release of a stiffening one) the wave spreads (a fan)
and never crosses. After t* the characteristic solution is three-valued over an interval and the
weak solution has a shock: its place is Whitham's equal-area cut of the multivalued profile
(∫ (X_v − X_s) dv = 0 between the front and rear states, exact for the scalar law v_t + F(v)_X = 0 with
F′ = c, which the simple wave obeys; the 2 × 2 elastic system differs from it at third order in the
jump). Once the shock has absorbed the whole ramp (front state 0, rear state v0: `absorbed_s`) it runs
at the mean of c over the levels, which equals the Rankine–Hugoniot speed of the full jump to second
order in it (`rankine_hugoniot_m_s` here gives the exact one for comparison).

Pure functions of arrays (no I/O): msdem.scenes.wave_compare compares a scene with them.

    >>> w = simple_wave(strain, stress_pa, density_kg_m3=2330.0, piston_m_s=300.0, ramp_s=1e-11)
    >>> w.crossing_s, w.crossing_m, regime(w, t_end_s)
    >>> profile(w, x_m, t_s)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: levels of the tabulated solution (uniform in the ramp's phase, so dense where the ramp is slow)
LEVELS = 4001
#: strain points of the integral v(ε) (the trapezoid rule's relative error ~ (Δε·σ″/σ′)² ≪ 1e-9)
STRAIN_POINTS = 20001


@dataclass(frozen=True)
class SimpleWave:
    """The simple wave of one piston: per level (arrays of LEVELS, v from 0 to v0 in the piston's
    sign) its strain, Lagrangian speed c (m/s), dc/dv, departure time t_v (s) and dt_v/dv; the first
    crossing of characteristics (crossing_s, crossing_m, crossing_level_m_s; inf/None for none)."""

    piston_m_s: float
    ramp_s: float
    density_kg_m3: float
    level_m_s: np.ndarray
    strain: np.ndarray
    speed_m_s: np.ndarray
    dspeed_dlevel: np.ndarray
    depart_s: np.ndarray
    ddepart_dlevel: np.ndarray
    crossing_s: float
    crossing_m: float
    crossing_level_m_s: float | None

    @property
    def c0_m_s(self) -> float:
        return float(self.speed_m_s[0])

    def level_speed(self, fraction: float) -> float:
        """c of the level fraction·v0 (m/s): its arrival speed before any crossing."""
        return float(np.interp(fraction, self.level_m_s / self.piston_m_s, self.speed_m_s))


def ramp_velocity(t_s, piston_m_s: float, ramp_s: float):
    """The piston's velocity v0·(1 − cos πt/τ)/2 for 0 ≤ t ≤ τ, v0 after, 0 before."""
    phase = np.clip(np.asarray(t_s, float) / ramp_s, 0.0, 1.0)
    return piston_m_s * 0.5 * (1.0 - np.cos(np.pi * phase))


def simple_wave(strain, stress_pa, *, density_kg_m3: float, piston_m_s: float, ramp_s: float) -> SimpleWave:
    """The simple wave of a piston (v0 = piston_m_s > 0 compresses) ramped over ramp_s into a crystal
    of uniaxial-strain curve σ(ε) (tabulated: `strain`, `stress_pa` Pa, tension positive, 0 included;
    a cubic spline through the points). Raises ValueError where the curve ends before the strain of
    v0 or σ′ ≤ 0 on the way (no wave speed)."""
    from scipy.integrate import cumulative_trapezoid
    from scipy.interpolate import CubicSpline

    if piston_m_s == 0 or ramp_s <= 0:
        raise ValueError(f"simple wave: piston {piston_m_s} m/s over {ramp_s} s drives no wave")
    eps_all = np.asarray(strain, float)
    sig_all = np.asarray(stress_pa, float)

    def branch(keep):
        order = np.argsort(eps_all[keep])
        spl = CubicSpline(eps_all[keep][order], sig_all[keep][order])
        e = np.linspace(0.0, eps_all[keep].min() if piston_m_s > 0 else eps_all[keep].max(), STRAIN_POINTS)
        mod = spl(e, 1)
        vv = -cumulative_trapezoid(np.sqrt(np.maximum(mod, 0.0) / density_kg_m3), e, initial=0.0)
        return spl, e, mod, vv, np.flatnonzero(np.abs(vv) >= abs(piston_m_s))

    spline, eps, modulus, v, reach = branch(np.ones(len(eps_all), bool))
    if reach.size:  # the spline through the wave's own strains and the next tabulated one beyond: a curve that
        # turns past them (Si.tersoff's 512-atom [100] curve peaks at -5 % where the wave of 300 m/s reaches
        # -4.07 %) would otherwise bend the spline at the strains the wave visits (-0.49 % at its level 0.75)
        q = eps_all * np.sign(eps[-1])  # along the branch, > 0 on it
        beyond = q > abs(eps[reach[0]])
        keep = ~beyond
        if beyond.any():
            keep[np.flatnonzero(beyond)[np.argmin(q[beyond])]] = True
        trimmed = branch(keep) if keep.sum() >= 4 else None
        if trimmed is not None and trimmed[4].size:
            spline, eps, modulus, v, reach = trimmed
    end = eps[-1]
    bad = np.flatnonzero(modulus <= 0)
    if bad.size and (not reach.size or bad[0] <= reach[0]):  # only the strains the wave visits matter
        raise ValueError(f"simple wave: σ′(ε) ≤ 0 at ε = {eps[bad[0]]:+.4f}, before the strain of "
                         f"{piston_m_s} m/s (no sound speed there)")
    if not reach.size:
        raise ValueError(f"simple wave: {piston_m_s} m/s needs a strain beyond the curve's {end:+.3f} "
                         f"(it reaches {v[-1]:.1f} m/s)")
    eps, v = eps[: reach[0] + 1], v[: reach[0] + 1]
    phase = np.linspace(0.0, 1.0, LEVELS)  # t_v/τ
    level = ramp_velocity(phase * ramp_s, piston_m_s, ramp_s)
    level[-1] = piston_m_s
    e_lv = np.interp(np.abs(level), np.abs(v), eps)
    c_lv = np.sqrt(spline(e_lv, 1) / density_kg_m3)
    # dc/dv = (dc/dε)/(dv/dε) = (σ″/(2ρ0c))/(−c): exact from the spline
    dc_dv = -spline(e_lv, 2) / (2.0 * density_kg_m3 * c_lv**2)
    with np.errstate(divide="ignore"):
        dt_dv = np.where((phase > 0) & (phase < 1), 2.0 * ramp_s / (np.pi * piston_m_s * np.sin(np.pi * phase)), np.inf)
    depart = phase * ramp_s
    crossing_s, crossing_m, crossing_v = np.inf, np.inf, None
    # levels whose characteristics converge (a speed change below 1e-9·c0 over the amplitude is round-off)
    conv = (dc_dv * np.sign(piston_m_s) > 1e-9 * c_lv[0] / abs(piston_m_s)) & np.isfinite(dt_dv)
    if conv.any():
        t_env = np.where(conv, depart + c_lv * dt_dv / np.where(conv, dc_dv, 1.0), np.inf)
        i = int(np.argmin(t_env))
        crossing_s, crossing_v = float(t_env[i]), float(level[i])
        crossing_m = float(c_lv[i] ** 2 * dt_dv[i] / dc_dv[i])
    return SimpleWave(float(piston_m_s), float(ramp_s), float(density_kg_m3), level, e_lv, c_lv, dc_dv, depart,
                      dt_dv, crossing_s, crossing_m, crossing_v)


def levels_at(w: SimpleWave, t_s: float) -> np.ndarray:
    """X_v(t) (m) of every level: c_v·(t − t_v), 0 for levels the piston has not reached yet."""
    return w.speed_m_s * np.maximum(t_s - w.depart_s, 0.0)


def _fold(x: np.ndarray):
    """Indices (a, b) of the multivalued part of X(v): X falls with v up to the local minimum a, rises
    to the local maximum b, falls after; None where X(v) is non-increasing (single-valued)."""
    d = np.diff(x)
    rising = d > 1e-15 * max(float(np.max(np.abs(x))), 1e-30)
    if not rising.any():
        return None
    idx = np.flatnonzero(rising)
    a, b = idx[0], idx[-1] + 1
    if not np.all(rising[a:b]):
        raise ValueError("simple wave: more than one fold of the characteristics (several shocks)")
    return a, b


def _cut_area(xs, level, x, a, b):
    """∫ (X_v − X_s) dv from the front state to the rear state of the cut at X_s (trapezoid on the
    levels), and those states' indices' interpolated levels (v_front, v_rear)."""
    # front branch: levels 0..a (X falling with v); v_front where X_v = X_s, 0 if X_s is ahead of X_0
    if xs >= x[0]:
        vf, i_f = level[0], 0
    else:
        i_f = int(np.searchsorted(-x[: a + 1], -xs))  # first index with X ≤ X_s
        i_f = min(max(i_f, 1), a)
        vf = np.interp(xs, [x[i_f], x[i_f - 1]], [level[i_f], level[i_f - 1]])
    if xs <= x[-1]:
        vr, i_r = level[-1], len(level) - 1
    else:
        tail = x[b:]
        j = int(np.searchsorted(-tail, -xs))  # first index (from b) with X ≤ X_s
        i_r = b + min(max(j, 1), len(tail) - 1)
        vr = np.interp(xs, [x[i_r], x[i_r - 1]], [level[i_r], level[i_r - 1]])
    # the interior levels strictly between the two states, with the two end points added
    lv = np.concatenate([[vf], level[i_f:i_r], [vr]])
    xv = np.concatenate([[xs], x[i_f:i_r], [xs]])
    inside = (np.abs(lv) >= abs(vf)) & (np.abs(lv) <= abs(vr))
    lv, xv = lv[inside], xv[inside]
    return float(np.trapezoid(xv - xs, lv)), float(vf), float(vr)


def shock_at(w: SimpleWave, t_s: float) -> dict | None:
    """The equal-area shock at time t: {'x_m', 'front_m_s' (state ahead), 'rear_m_s' (state behind),
    'speed_m_s' (F-chord speed: the mean of c over the jump's levels)}; None before crossing."""
    from scipy.optimize import brentq

    if t_s <= w.crossing_s:
        return None
    x = levels_at(w, t_s)
    fold = _fold(x)
    if fold is None:
        return None
    a, b = fold
    lo, hi = float(x[a]), float(x[b])
    xs = brentq(lambda s: _cut_area(s, w.level_m_s, x, a, b)[0], lo, hi, xtol=1e-12 * max(hi, 1e-30))
    _, vf, vr = _cut_area(xs, w.level_m_s, x, a, b)
    return {"x_m": float(xs), "front_m_s": vf, "rear_m_s": vr, "speed_m_s": chord_speed(w, vf, vr)}


def chord_speed(w: SimpleWave, v_front: float, v_rear: float) -> float:
    """(F(v_rear) − F(v_front))/(v_rear − v_front) with F′ = c: the scalar law's shock speed (m/s)."""
    sel = (np.abs(w.level_m_s) >= abs(v_front)) & (np.abs(w.level_m_s) <= abs(v_rear))
    lv = np.concatenate([[v_front], w.level_m_s[sel], [v_rear]])
    cv = np.interp(np.abs(lv), np.abs(w.level_m_s), w.speed_m_s)
    return float(np.trapezoid(cv, lv) / (v_rear - v_front))


def absorbed_s(w: SimpleWave) -> float:
    """When the shock has absorbed the whole ramp (front state 0, rear state v0; inf where no shock
    forms): the cut X_s = t·⟨c⟩ − ⟨c t_v⟩ (⟨·⟩ the mean over the levels) is then ahead of the
    leading level, X_s ≥ c0·t, and behind the last, X_s ≤ c(v0)·(t − τ)."""
    if not np.isfinite(w.crossing_s):
        return np.inf
    mean_c = chord_speed(w, 0.0, w.piston_m_s)
    mean_ct = float(np.trapezoid(w.speed_m_s * w.depart_s, w.level_m_s) / w.piston_m_s)
    c0, c1 = w.speed_m_s[0], w.speed_m_s[-1]
    t_front = mean_ct / (mean_c - c0) if mean_c > c0 else np.inf
    t_rear = (c1 * w.ramp_s - mean_ct) / (c1 - mean_c) if c1 > mean_c else np.inf
    return float(max(t_front, t_rear, w.crossing_s))


def _branch(x, lv, xs_end=None, v_end=None):
    """(X increasing, v) of a single-valued branch of departed levels (X_v falling with v), with an
    end point appended at the shock (xs_end, v_end) where given."""
    keep = x > 0
    xb, vb = x[keep][::-1], lv[keep][::-1]
    if xs_end is not None:
        xb, vb = np.concatenate([xb, [xs_end]]), np.concatenate([vb, [v_end]])
    return xb, vb


def profile(w: SimpleWave, x_m, t_s: float) -> np.ndarray:
    """v(X, t) (m/s) at the Lagrangian positions x_m ≥ 0: the simple wave, single-valued with the
    equal-area shock after crossing (front branch ahead of it, rear branch behind); 0 ahead of the
    leading level, the piston's velocity at X = 0."""
    x_m = np.asarray(x_m, float)
    x = levels_at(w, t_s)
    lv = w.level_m_s
    v_piston = float(ramp_velocity(t_s, w.piston_m_s, w.ramp_s))
    shock = shock_at(w, t_s)
    if shock is None:
        xb, vb = _branch(x, lv)
        xb, vb = np.concatenate([[0.0], xb]), np.concatenate([[v_piston], vb])
        return np.interp(x_m, xb, vb, right=0.0)
    out = np.zeros_like(x_m)
    xs, vf, vr = shock["x_m"], shock["front_m_s"], shock["rear_m_s"]
    front = np.abs(lv) <= abs(vf)
    xb, vb = _branch(x[front], lv[front])
    xb, vb = np.concatenate([[xs], xb]), np.concatenate([[vf], vb])
    ahead = x_m > xs
    out[ahead] = np.interp(x_m[ahead], xb, vb, right=0.0)
    rear = np.abs(lv) >= abs(vr)
    xb, vb = _branch(x[rear], lv[rear], xs, vr)
    xb, vb = np.concatenate([[0.0], xb]), np.concatenate([[v_piston], vb])
    out[~ahead] = np.interp(x_m[~ahead], xb, vb)
    return out


def arrival_s(w: SimpleWave, x_m: float, fraction: float, t_max_s: float) -> float:
    """When v(X, t) first reaches fraction·v0 at X (s); nan if not before t_max_s. Before any shock
    reaches X this is t_v + X/c_v of the level; the profile is searched otherwise."""
    from scipy.optimize import brentq

    target = fraction * w.piston_m_s
    t_char = float(np.interp(abs(target), np.abs(w.level_m_s), w.depart_s)) + x_m / w.level_speed(fraction)
    if t_char <= w.crossing_s:
        return t_char
    g = lambda t: (profile(w, [x_m], t)[0] - target) * np.sign(w.piston_m_s)  # noqa: E731
    t_lo = x_m / float(np.max(w.speed_m_s))
    if g(t_max_s) < 0:
        return float("nan")
    return float(brentq(g, t_lo, t_max_s, xtol=1e-6 * (t_max_s - t_lo)))


def regime(w: SimpleWave, t_end_s: float) -> str:
    """'linear' (every level at c0, to 1e-9), 'fan' (no level's characteristics converge: the wave
    spreads), 'steepening simple wave' (they converge but have not crossed by t_end_s) or 'shock'."""
    if np.ptp(w.speed_m_s) <= 1e-9 * w.speed_m_s[0]:
        return "linear"
    if not np.isfinite(w.crossing_s):
        return "fan"
    return "shock" if t_end_s >= w.crossing_s else "steepening simple wave"
