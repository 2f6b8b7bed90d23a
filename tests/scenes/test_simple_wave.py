"""The exact 1-D plate wave (msdem/scenes/simple_wave.py) on laws with closed forms (issue 30, item 1).

Linear law σ = Mε: every level at c0 = √(M/ρ0), the profile the ramp shifted by X/c0, no crossing.
Quadratic law σ = M(ε − βε²/2): σ′ = M(1 − βε), c = c0√(1 − βε), v = (2c0/3β)((1 − βε)^{3/2} − 1), so
c(v) = c0(1 + 3βv/2c0)^{1/3} exactly; the characteristics of the cosine ramp cross at
X* = min_v c²t_v′/c′, ≈ (4/π)c0²τ/(βv0) as v0 → 0 (c ≈ c0 + βv/2; the issue's estimate), and the
shock's chord speed tends to Rankine–Hugoniot's (σ(ε)ε = ρ0v0², U = v0/|ε|) at second order.
"""

import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import minimize_scalar

from msdem.scenes import simple_wave as sw
from msdem.scenes.lammps_reference import rankine_hugoniot

RHO, M, H = 2330.0, 165e9, 10e-9
C0 = np.sqrt(M / RHO)
EPS = np.linspace(-0.12, 0.12, 481)


def quadratic(beta, v0, ramp_elements=12.0):
    tau = ramp_elements * H / C0
    return sw.simple_wave(EPS, M * (EPS - 0.5 * beta * EPS**2), density_kg_m3=RHO, piston_m_s=v0, ramp_s=tau)


def closed_form_speed(beta, v):
    return C0 * (1.0 + 1.5 * beta * v / C0) ** (1.0 / 3.0)


def closed_form_crossing(beta, v0, tau):
    """min over the ramp phase s of X(s) = c²·t_v′/c′ with the closed-form c(v) (independent of the module)."""
    def x_env(s):
        v = v0 * 0.5 * (1 - np.cos(np.pi * s))
        c = closed_form_speed(beta, v)
        dc = 0.5 * beta * (C0 / c) ** 2  # d/dv of c0(1 + 3βv/2c0)^{1/3}
        dt_dv = 2 * tau / (np.pi * v0 * np.sin(np.pi * s))
        return c**2 * dt_dv / dc
    r = minimize_scalar(x_env, bounds=(1e-3, 1 - 1e-3), method="bounded", options={"xatol": 1e-10})
    return r.fun


def test_linear_law_every_level_at_c0_and_no_crossing():
    tau = 12 * H / C0
    w = sw.simple_wave(EPS, M * EPS, density_kg_m3=RHO, piston_m_s=300.0, ramp_s=tau)
    assert np.allclose(w.speed_m_s, C0, rtol=1e-12)
    assert w.crossing_s == np.inf and sw.absorbed_s(w) == np.inf and sw.regime(w, 1.0) == "linear"
    assert np.allclose(-w.strain * C0, w.level_m_s, rtol=1e-9)  # v = −c0 ε
    t = 2.5 * tau
    x = np.linspace(0.0, C0 * t * 1.1, 301)
    exact = sw.ramp_velocity(t - x / C0, 300.0, tau)
    assert np.max(np.abs(sw.profile(w, x, t) - exact)) < 1e-3 * 300.0  # the levels' interpolation
    assert sw.arrival_s(w, 1e-6, 0.5, 1.0) == pytest.approx(0.5 * tau + 1e-6 / C0, rel=1e-9)


@pytest.mark.parametrize("beta", [2.63, -2.0])
def test_quadratic_law_speeds_are_the_closed_form(beta):
    w = quadratic(beta, 300.0)
    assert np.allclose(w.speed_m_s, closed_form_speed(beta, w.level_m_s), rtol=1e-9)
    assert np.allclose(w.dspeed_dlevel, 0.5 * beta * (C0 / w.speed_m_s) ** 2, rtol=1e-6)


def test_opposite_curvature_is_a_fan_that_never_crosses():
    w = quadratic(-2.0, 300.0)
    assert w.crossing_s == np.inf and sw.regime(w, 1.0) == "fan"
    assert w.level_speed(0.75) < w.level_speed(0.25) < w.c0_m_s
    # release of a stiffening crystal (v0 < 0 pulls) spreads too
    assert sw.regime(quadratic(2.63, -300.0), 1.0) == "fan"


@pytest.mark.parametrize("v0", [300.0, 30.0])
def test_crossing_against_the_closed_form_and_the_small_amplitude_estimate(v0):
    beta = 2.63
    w = quadratic(beta, v0)
    tau = w.ramp_s
    assert w.crossing_m == pytest.approx(closed_form_crossing(beta, v0, tau), rel=1e-5)  # the level grid
    est = 4 / np.pi * C0**2 * tau / (beta * v0)
    # the estimate is the v0 → 0 limit: the error is first order in βv0/c0 (0.094 at 300 m/s)
    assert abs(w.crossing_m / est - 1) < beta * v0 / C0
    assert sw.regime(w, 0.99 * w.crossing_s) == "steepening simple wave"
    assert sw.regime(w, 1.01 * w.crossing_s) == "shock"
    assert sw.shock_at(w, 0.99 * w.crossing_s) is None and sw.shock_at(w, 1.01 * w.crossing_s) is not None


def test_crossing_estimate_converges_linearly_in_amplitude():
    beta = 2.63
    err = [quadratic(beta, v).crossing_m / (4 / np.pi * C0**2 * quadratic(beta, v).ramp_s / (beta * v)) - 1
           for v in (40.0, 20.0)]
    assert err[0] / err[1] == pytest.approx(2.0, rel=0.05)


def test_equal_area_shock_conserves_the_scalar_law_and_matches_rankine_hugoniot():
    """∫ v dX of the profile grows by the piston's flux F(v_p(t)), F′ = c (the scalar law the simple wave
    obeys): holds through the shock's equal-area cut only where the cut is right."""
    beta, v0 = 2.63, 300.0
    w = quadratic(beta, v0)
    flux = lambda v: quad(lambda u: closed_form_speed(beta, u), 0.0, v)[0]  # noqa: E731
    for f in (1.2, 1.5, 3.0):
        t = f * w.crossing_s
        x = np.linspace(0.0, 1.05 * np.max(w.speed_m_s) * t, 200001)
        mass = np.trapezoid(sw.profile(w, x, t), x)
        inflow = quad(lambda s: flux(float(sw.ramp_velocity(s, v0, w.ramp_s))), 0.0, t, points=[w.ramp_s])[0]
        assert mass == pytest.approx(inflow, rel=2e-5)
        shock = sw.shock_at(w, t)
        jump = sw.profile(w, [shock["x_m"] - 1e-15, shock["x_m"] + 1e-15], t)  # the branches are steep there
        assert jump[0] - jump[1] == pytest.approx(shock["rear_m_s"] - shock["front_m_s"], rel=1e-5)
    # whole ramp absorbed: one jump 0 → v0 at the chord speed, Rankine–Hugoniot to second order
    ta = sw.absorbed_s(w)
    assert ta > w.crossing_s
    after = sw.shock_at(w, 1.001 * ta)
    assert after["front_m_s"] == 0.0 and after["rear_m_s"] == v0
    before = sw.shock_at(w, 0.95 * ta)
    assert before["front_m_s"] > 0.0 or before["rear_m_s"] < v0
    gaps = []
    for v in (100.0, 300.0):
        wv = quadratic(beta, v)
        rh = rankine_hugoniot(EPS, M * (EPS - 0.5 * beta * EPS**2) / 1e9, RHO, v)["shock_m_s"]
        gaps.append(sw.chord_speed(wv, 0.0, v) / rh - 1)
    assert abs(gaps[1]) < 0.02 * (beta * 300.0 / C0) ** 2  # 1e-4: second order in the jump
    assert 6 < gaps[1] / gaps[0] < 12  # (300/100)² = 9


def test_arrival_after_the_shock_is_the_shock_passing():
    w = quadratic(2.63, 300.0)
    ta = sw.absorbed_s(w)
    t = 1.5 * ta
    x = sw.shock_at(w, t)["x_m"]
    for level in (0.25, 0.5, 0.75):
        assert sw.arrival_s(w, x, level, 2 * t) == pytest.approx(t, rel=1e-5)
    x0 = 0.2 * w.crossing_m  # reached by the characteristics before any crossing
    assert sw.arrival_s(w, x0, 0.5, 1.0) == pytest.approx(0.5 * w.ramp_s + x0 / w.level_speed(0.5), rel=1e-9)


def test_curves_that_cannot_carry_the_wave_are_refused():
    tau = 12 * H / C0
    with pytest.raises(ValueError, match="beyond the curve"):
        sw.simple_wave(EPS[EPS > -0.01], M * EPS[EPS > -0.01], density_kg_m3=RHO, piston_m_s=300.0, ramp_s=tau)
    with pytest.raises(ValueError, match="σ′"):
        sw.simple_wave(EPS, M * (EPS + 10 * EPS**2), density_kg_m3=RHO, piston_m_s=300.0, ramp_s=tau)


def test_a_curve_that_turns_past_the_wave_strain_does_not_bend_its_levels():
    """Only the strains the wave visits (and the next tabulated one) shape the spline: a LAMMPS curve
    tabulated every 0.5 % that peaks past them (Si.tersoff's 512-atom [100] curve at −5 %, a lattice
    instability, where a 300 m/s wave reaches −4.07 %) leaves the levels those of the curve without the peak."""
    from scipy.interpolate import CubicSpline

    eps = np.linspace(-0.1, 0.0, 21)
    sig = M * (eps - 0.5 * 2.0 * eps**2)  # β = 2: the wave of 300 m/s reaches ε ≈ −3.6 %
    turned = np.where(eps <= -0.045, M * (-0.04 - 0.04**2), sig)  # flat past −4 %: σ′ = 0 there
    tau = 12 * H / C0
    w, w_turned = (sw.simple_wave(eps, s, density_kg_m3=RHO, piston_m_s=300.0, ramp_s=tau) for s in (sig, turned))
    assert -0.04 < w.strain[-1] < -0.035
    assert np.allclose(w_turned.speed_m_s, w.speed_m_s, rtol=1e-9, atol=0)
    assert closed_form_speed(2.0, 300.0) == pytest.approx(w.speed_m_s[-1], rel=1e-6)
    # a spline through the whole turned table is bent where the wave runs: the test can fail
    whole = CubicSpline(eps, turned)
    e_top = w.strain[-1]
    assert abs(np.sqrt(whole(e_top, 1) / RHO) / w.speed_m_s[-1] - 1) > 1e-3
