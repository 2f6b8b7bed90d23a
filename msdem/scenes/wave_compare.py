"""A single-crystal plate wave against its exact 1-D solution (msdem.scenes.simple_wave), and the same
mesh with the linear law against c0: the validation of the wave scenes (issue 30).

Per level f·v0 (f = 0.25, 0.5, 0.75) the arrival speed is the slope of a line fit of the first times the
plane-averaged velocity reaches f·v0 at the probe planes (as run_wave times 0.5 for measured_m_s), where
the exact solution is a simple wave the mesh resolves (`level_planes`: the run's probes where they all lie
within X*/3 of the piston, X* the first crossing of characteristics; for a forming shock every plane from
two ramp lengths to X*/3, its simple-wave phase, the shock after it being judged against
Rankine–Hugoniot); the exact solution's arrival times at the same planes get the same fit. Three
numbers per level:
- `linear_rel`: the linear-law rerun against c0 (every level of the linear law runs at c0): the mesh's
  own dispersion of the ramp (its resolution);
- `exact_rel`: the samples' run against the exact solution of the LAMMPS curve;
- `exact_over_linear_rel`: (1 + exact_rel)/(1 + linear_rel) − 1, the coupling's error with the mesh's
  dispersion divided out.
The profiles at two times (when the exact half level is at 35 % and 70 % of the body) give the L1
difference ∫|v_DEM − v_exact| dX over |v0|·c0τ (the ramp's length): a front shifted by a fraction of
the ramp's length has about that L1. Where a shock has formed and absorbed the ramp before the last
probes, its speed (the 0.5 level's fit over the probes beyond the absorption) is compared with
Rankine–Hugoniot, its rise width (0.1 → 0.9 v0, times the speed) is given per probe, and the velocity
fluctuation behind it at the end (the energy the non-dissipative mesh keeps as ringing: kinetic
½ρ0∑(v − v0)²h per unit area, twice that with its equal share of strain energy; the linear law's over the
same planes, `linear_ringing_energy_J_m2`, is the part the mesh's dispersion of the ramp makes) beside the energy a
dissipative shock would take from the same path, ρ0-free: (½σ1ε1 − ∫₀^ε1 σ dε) per unit volume (the
area between the Rayleigh chord and the curve) times the distance travelled since the absorption.
"""

from __future__ import annotations

import numpy as np

from msdem.scenes import simple_wave as sw

#: the levels (fractions of v0) whose arrival speeds are compared
LEVELS = (0.25, 0.5, 0.75)
#: the two profile times: when the exact half level is at these fractions of the body
PROFILE_FRACTIONS = (0.35, 0.7)


def first_crossings(times_s, values, level) -> np.ndarray:
    """First upward crossing time of `level` by each column of `values` (linear interpolation between
    steps); nan for a column that never reaches it or starts above it."""
    out = np.full(values.shape[1], np.nan)
    for j in range(values.shape[1]):
        above = np.flatnonzero(values[:, j] >= level)
        if above.size and above[0] > 0:
            i = above[0]
            v0, v1 = values[i - 1, j], values[i, j]
            out[j] = times_s[i - 1] + (level - v0) / (v1 - v0) * (times_s[i] - times_s[i - 1])
    return out


def _columns(plane_x_m, probe_x_m) -> np.ndarray:
    plane_x_m = np.asarray(plane_x_m, float)
    return np.array([int(np.argmin(np.abs(plane_x_m - x))) for x in probe_x_m])


def level_arrivals(run: dict, piston_m_s: float, fractions=LEVELS, x_m=None) -> dict:
    """{f: arrival times (s) at the planes x_m (default run['probe_plane_x_m']) of the plane-averaged
    velocity reaching f·v0."""
    cols = _columns(run["plane_x_m"], run["probe_plane_x_m"] if x_m is None else x_m)
    norm = np.asarray(run["plane_velocity_m_s"])[:, cols] / piston_m_s
    return {f: first_crossings(np.asarray(run["times_s"]), norm, f) for f in fractions}


def _slope(x, t) -> float | None:
    ok = np.isfinite(t)
    return float(np.polyfit(t[ok], x[ok], 1)[0]) if ok.sum() >= 3 else None


#: the simple wave is judged where its characteristics have converged by at most this fraction of the
#: way to their first crossing (X ≤ X*/3: the profile at most 1.5 times as steep as the ramp): closer to
#: X* it steepens beyond what any mesh resolves (measured on shock_100, 12-element ramp: the levels with
#: the mesh's dispersion divided out within 0.04 % over 20-60 elements, X* = 186, and 0.5 % at 130-186)
RESOLVED_FRACTION = 1.0 / 3.0


def level_planes(run: dict, wave: sw.SimpleWave) -> tuple[np.ndarray, str]:
    """The planes (x, m) whose level arrivals are compared, and which: 'probes' (the run's probes, all
    within X*/3 of the piston: no characteristics cross near them); 'simple wave' (every plane from
    two ramp lengths c0·τ to RESOLVED_FRACTION·X*, where the probes reach beyond it: a forming shock's
    simple-wave phase); 'all probes' (fewer than 3 planes there: the levels timed through the shock,
    the exact solution's arrivals by the same fit)."""
    probes = np.asarray(run["probe_plane_x_m"], float)
    x_end = RESOLVED_FRACTION * wave.crossing_m if np.isfinite(wave.crossing_m) else np.inf
    if probes[-1] <= x_end:
        return probes, "probes"
    planes = np.asarray(run["plane_x_m"], float)
    sel = planes[(planes >= 2.0 * wave.c0_m_s * wave.ramp_s) & (planes <= x_end)]
    return (sel, "simple wave") if len(sel) >= 3 else (probes, "all probes")


def compare_wave(run: dict, linear: dict, wave: sw.SimpleWave, *, rankine_hugoniot_m_s: float,
                 rankine_hugoniot_strain: float, strain, stress_pa) -> dict:
    """The comparison block of a plate scene's summary (JSON-ready): `run` and `linear` the samples' and
    the linear law's run_wave results (same mesh, drive, dt), `wave` the exact simple wave of the
    scene's curve (`strain`, `stress_pa`: the same curve, for the dissipation integral)."""
    v0, c0 = wave.piston_m_s, wave.c0_m_s
    x = np.asarray(run["probe_plane_x_m"], float)
    times = np.asarray(run["times_s"])
    t_end = float(times[-1])
    xl, which = level_planes(run, wave)
    dem, lin = level_arrivals(run, v0, x_m=xl), level_arrivals(linear, v0, x_m=xl)
    levels = {}
    for f in LEVELS:
        exact_t = np.array([sw.arrival_s(wave, xi, f, 2.0 * t_end) for xi in xl])
        d, ln, e = _slope(xl, dem[f]), _slope(xl, lin[f]), _slope(xl, exact_t)
        row = {"level": f, "planes": which, "planes_m": [float(xl[0]), float(xl[-1])], "n_planes": int(len(xl)),
               "measured_m_s": d, "linear_m_s": ln, "exact_m_s": e,
               "linear_rel": None if ln is None else ln / c0 - 1.0,
               "exact_rel": None if d is None or e is None else d / e - 1.0}
        row["exact_over_linear_rel"] = (None if row["exact_rel"] is None or row["linear_rel"] is None
                                        else (1.0 + row["exact_rel"]) / (1.0 + row["linear_rel"]) - 1.0)
        levels[f"{f:g}"] = row
    length = float(np.max(run["plane_x_m"]))
    h = float(np.diff(np.asarray(run["plane_x_m"], float))[0])
    ramp_len = abs(v0) * c0 * wave.ramp_s
    profiles = []
    for frac in PROFILE_FRACTIONS:
        k = int(np.argmin(np.abs(times - (0.5 * wave.ramp_s + frac * length / wave.level_speed(0.5)))))
        xp = np.asarray(run["plane_x_m"], float)
        ex = sw.profile(wave, xp, float(times[k]))
        dv, lv = np.asarray(run["plane_velocity_m_s"])[k], np.asarray(linear["plane_velocity_m_s"])[k]
        ex_lin = sw.ramp_velocity(times[k] - xp / c0, v0, wave.ramp_s)  # the linear law's exact profile
        profiles.append({"time_s": float(times[k]), "x_m": xp.tolist(), "measured_m_s": dv.tolist(),
                         "exact_m_s": ex.tolist(), "linear_m_s": lv.tolist(),
                         "l1_rel": float(np.sum(np.abs(dv - ex)) * h / ramp_len),
                         "linear_l1_rel": float(np.sum(np.abs(lv - ex_lin)) * h / ramp_len)})
    out = {"regime": sw.regime(wave, t_end), "c0_m_s": c0, "ramp_s": wave.ramp_s, "end_s": t_end,
           "crossing_s": None if not np.isfinite(wave.crossing_s) else wave.crossing_s,
           "crossing_m": None if not np.isfinite(wave.crossing_m) else wave.crossing_m,
           "levels": levels, "profiles": profiles, "shock": None}
    t_abs = sw.absorbed_s(wave)
    if np.isfinite(t_abs):
        out["absorbed_s"] = t_abs
    # the shock's place at the absorption, where that comes before the end (far beyond it the folded
    # characteristics of a curve like Si.tersoff's [100] may fold twice: no single shock to place)
    if np.isfinite(t_abs) and t_abs <= t_end:
        x_abs = sw.shock_at(wave, t_abs * (1 + 1e-9))["x_m"]
        out["absorbed_m"] = x_abs
        beyond = x >= x_abs
        half = level_arrivals(run, v0, (0.5,))[0.5]
        if beyond.sum() >= 3 and np.all(np.isfinite(half[beyond])):
            out["shock"] = shock_block(run, wave, x[beyond], level_arrivals(run, v0, (0.1, 0.5, 0.9)), beyond,
                                       rankine_hugoniot_m_s, rankine_hugoniot_strain, strain, stress_pa, x_abs, h)
            # the linear law rings too (the mesh's dispersion of the ramp): over the same planes behind its front
            lin_front = float(wave.c0_m_s * (t_end - 0.5 * wave.ramp_s))
            xp = np.asarray(linear["plane_x_m"], float)
            sel = (xp >= x_abs) & (xp <= min(lin_front, out["shock"]["end_front_m"]) - 4 * h)
            out["shock"]["linear_ringing_energy_J_m2"] = float(
                wave.density_kg_m3 * np.sum((np.asarray(linear["plane_velocity_m_s"])[-1, sel] - v0) ** 2) * h)
    return out


def shock_block(run, wave, x_beyond, arrivals, beyond, rh_m_s, rh_strain, strain, stress_pa, x_abs, h) -> dict:
    """The formed shock: speed (the 0.5 level over the probes beyond the absorption) against
    Rankine–Hugoniot, rise width per probe, the ringing behind it at the end and the dissipation a
    dissipative shock would have taken over the same path."""
    from scipy.integrate import quad
    from scipy.interpolate import CubicSpline

    v0 = wave.piston_m_s
    t50, t10, t90 = arrivals[0.5][beyond], arrivals[0.1][beyond], arrivals[0.9][beyond]
    speed = _slope(x_beyond, t50)
    width = [None if not (np.isfinite(a) and np.isfinite(b)) else float((b - a) * speed) for a, b in zip(t10, t90)]
    times = np.asarray(run["times_s"])
    xp = np.asarray(run["plane_x_m"], float)
    series = np.asarray(run["plane_velocity_m_s"])
    t_end = float(times[-1])
    front = speed * (t_end - t50[-1]) + x_beyond[-1]  # the measured shock's place at the end
    behind = (xp >= x_abs) & (xp <= front - 4 * h)  # shocked after the absorption, clear of the rise
    ringing = 0.5 * wave.density_kg_m3 * float(np.sum((series[-1, behind] - v0) ** 2)) * h  # J/m²
    spline = CubicSpline(np.sort(strain), np.asarray(stress_pa, float)[np.argsort(strain)])
    dissip = float(0.5 * float(spline(rh_strain)) * rh_strain - quad(lambda e: float(spline(e)), 0.0, rh_strain)[0])
    return {"measured_m_s": speed, "rankine_hugoniot_m_s": rh_m_s, "rankine_hugoniot_rel": speed / rh_m_s - 1.0,
            "exact_chord_m_s": sw.chord_speed(wave, 0.0, v0), "probes": int(len(x_beyond)),
            "travel_after_crossing_m": float(x_beyond[-1] - wave.crossing_m),
            "probe_x_m": x_beyond.tolist(), "arrival_s": t50.tolist(), "rise_width_m": width,
            "ringing_kinetic_J_m2": ringing, "ringing_energy_J_m2": 2.0 * ringing,
            "ringing_length_m": float(np.sum(behind) * h), "end_front_m": float(front),
            "rayleigh_dissipation_J_m3": dissip, "dissipation_on_path_J_m2": dissip * max(front - x_abs, 0.0)}


def scene_comparison(run: dict, linear: dict, reference: dict, *, density_kg_m3: float, piston_m_s: float) -> dict:
    """`compare_wave` for a single-crystal plate scene: the exact simple wave and Rankine–Hugoniot of its
    LAMMPS uniaxial-strain curve `reference` ({strain, stress_xx_GPa}), the scene's ramp (run['ramp_s'])."""
    from msdem.scenes.lammps_reference import rankine_hugoniot

    stress_pa = np.asarray(reference["stress_xx_GPa"], float) * 1e9
    wave = sw.simple_wave(reference["strain"], stress_pa, density_kg_m3=density_kg_m3, piston_m_s=piston_m_s,
                          ramp_s=float(run["ramp_s"]))
    rh = rankine_hugoniot(reference["strain"], reference["stress_xx_GPa"], density_kg_m3, piston_m_s)
    return compare_wave(run, linear, wave, rankine_hugoniot_m_s=rh["shock_m_s"], rankine_hugoniot_strain=rh["strain"],
                        strain=reference["strain"], stress_pa=stress_pa)
