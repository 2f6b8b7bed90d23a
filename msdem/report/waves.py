"""Report part: single-crystal plate waves against their exact 1-D solution (issue 30).

Reads each scene summary's `exact_wave` block (msdem.scenes.wave_compare: the level speeds of the
samples' run, the linear-law rerun and the exact simple wave of the LAMMPS curve; the profiles at two
times; the regime; the formed shock's speed against Rankine–Hugoniot, its rise width and ringing) and
writes the report's table, one figure per scene (profiles_<scene>.png: the DEM's plane-averaged
velocity over the exact profile at both times, the linear law's beside them) and the rows of the
report's summary.json (`exact_waves`). The momentum front is listed apart, as a diagnostic of the
momentum balance: it reads σ(behind)/(ρ0 v0), Rankine–Hugoniot by construction for any front.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from msdem.errors import InputError
from msdem.units import NM_PER_M, NS_PER_S

#: the issue's bounds on the scenes it judges by (fractions)
LINEAR_TOL, EXACT_TOL, DIVIDED_TOL, SHOCK_TOL = 1e-3, 3e-3, 1e-3, 5e-3


def _row(name: str, s: dict) -> dict:
    ew = s["exact_wave"]
    try:
        levels = {k: {q: v[q] for q in ("measured_m_s", "exact_m_s", "linear_m_s", "linear_rel", "exact_rel",
                                        "exact_over_linear_rel")} for k, v in ew["levels"].items()}
        row = {"regime": ew["regime"], "velocity_m_s": s["velocity_m_s"], "orientation": s.get("orientation"),
               "potential": s["potential"], "c0_m_s": ew["c0_m_s"], "crossing_m": ew["crossing_m"],
               "absorbed_m": ew.get("absorbed_m"), "levels": levels,
               "profile_l1_rel": [p["l1_rel"] for p in ew["profiles"]],
               "linear_profile_l1_rel": [p["linear_l1_rel"] for p in ew["profiles"]],
               "profile_times_s": [p["time_s"] for p in ew["profiles"]],
               "momentum_balance_diagnostic_m_s": s.get("momentum_balance_m_s")}
    except (KeyError, TypeError) as exc:
        raise InputError(f"{name}/summary.json: no {exc} for the exact-wave section (exact_wave from msdem.scenes.wave_compare)") from None
    if ew.get("shock"):
        sh = ew["shock"]
        row["shock"] = {k: sh[k] for k in ("measured_m_s", "rankine_hugoniot_m_s", "rankine_hugoniot_rel",
                                           "exact_chord_m_s", "probes", "travel_after_crossing_m", "rise_width_m", "ringing_energy_J_m2", "linear_ringing_energy_J_m2",
                                           "dissipation_on_path_J_m2")}
    return row


def fig_profiles(name: str, s: dict, outdir: Path) -> str:
    """profiles_<name>.png: at each profile time the DEM's plane-averaged velocity (markers), the exact
    solution (line) and the same mesh with the linear law (dashed)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ew = s["exact_wave"]
    fig, axes = plt.subplots(1, len(ew["profiles"]), figsize=(5.5 * len(ew["profiles"]), 3.6), squeeze=False)
    for ax, p in zip(axes[0], ew["profiles"]):
        x = np.asarray(p["x_m"]) * NM_PER_M
        ax.plot(x, p["exact_m_s"], "r-", lw=1.5, label="exact 1-D solution (LAMMPS σ(ε))")
        ax.plot(x, p["measured_m_s"], "o", ms=2.5, label=f"DEM, samples (L1 {p['l1_rel']:.3f})")
        ax.plot(x, p["linear_m_s"], "k--", lw=0.8, label=f"DEM, linear law (L1 {p['linear_l1_rel']:.3f})")
        ax.set_xlabel("X (nm, Lagrangian)")
        ax.set_ylabel("plane-averaged velocity (m/s)")
        ax.set_title(f"{name}: t = {p['time_s'] * NS_PER_S:.4f} ns, {ew['regime']}", fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    fname = f"profiles_{name}.png"
    fig.savefig(Path(outdir) / fname, dpi=110)
    plt.close(fig)
    return fname


def _pct(x) -> str:
    return "–" if x is None else f"{100 * x:+.3f} %"


def exact_wave_section(scenes: dict, outdir) -> tuple[dict, str]:
    """(rows by scene name for the report's summary.json, the report.md section) of the scenes whose
    summary has an `exact_wave` block; writes their profile figures into outdir."""
    rows = {n: _row(n, s) for n, s in scenes.items() if s.get("exact_wave")}
    if not rows:
        return {}, ""
    ln = ["", "## Single-crystal plate waves against the exact 1-D solution", "",
          "Each velocity level f·v0 of a simple wave runs at c(ε(f·v0)) = (σ′(ε)/ρ0)^½ of the LAMMPS "
          "uniaxial-strain curve until characteristics cross; the crossing distance X* and the regime follow "
          "from the scene's ramp (msdem/scenes/simple_wave.py). Speeds: line fits of the levels' arrival times where "
          "the exact solution is a simple wave the mesh resolves: the probe planes, or for a forming shock every "
          "plane from two ramp lengths to X*/3 (msdem/scenes/wave_compare.py). 'linear law vs c0': the same mesh, drive and dt with each element's cubic C (the "
          f"mesh's resolution; bound {100 * LINEAR_TOL:.1f} %); 'samples vs exact' (bound {100 * EXACT_TOL:.1f} %); "
          f"'divided': (1 + samples vs exact)/(1 + linear vs c0) − 1 (bound {100 * DIVIDED_TOL:.1f} %). L1: "
          "∫|v_DEM − v_exact| dX over |v0|·c0τ (the ramp's length).", "",
          "| scene | v0 (m/s) | regime | X* (nm) | level | linear law vs c0 | samples vs exact | divided | "
          "L1 at the two times (samples; linear law) |", "|---|---|---|---|---|---|---|---|---|"]
    for n, r in rows.items():
        xs = "none" if r["crossing_m"] is None else f"{r['crossing_m'] * NM_PER_M:.0f}"
        l1 = ", ".join(f"{a:.3f}" for a in r["profile_l1_rel"]) + "; " + ", ".join(
            f"{a:.3f}" for a in r["linear_profile_l1_rel"])
        for k, lv in r["levels"].items():
            ln.append(f"| {n} | {r['velocity_m_s']:.0f} | {r['regime']} | {xs} | {k} | {_pct(lv['linear_rel'])} | "
                      f"{_pct(lv['exact_rel'])} | {_pct(lv['exact_over_linear_rel'])} | {l1} |")
    shocks = {n: r for n, r in rows.items() if "shock" in r}
    if shocks:
        ln += ["", "Formed shocks (the 0.5 level over the probes beyond where the shock has absorbed the whole ramp; "
               f"bound {100 * SHOCK_TOL:.1f} % of Rankine–Hugoniot). Ringing: twice the kinetic energy of the velocity's "
               "departure from v0 behind the shock at the end (the non-dissipative mesh keeps what a real shock "
               "dissipates); beside it the Rayleigh-line dissipation (½σ1ε1 − ∫σdε per volume) over the path since "
               "the absorption.", "",
               "| scene | X* (nm) | absorbed at (nm) | last probe − X* (nm) | shock (m/s) | Rankine–Hugoniot (m/s) | shock/RH − 1 | equal-area chord (m/s) | "
               "rise width first → last probe (nm) | ringing (J/m²) | linear law's ringing (J/m²) | "
               "dissipation on the path (J/m²) |", "|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for n, r in shocks.items():
            sh = r["shock"]
            w = [x for x in sh["rise_width_m"] if x is not None]
            wtxt = f"{w[0] * NM_PER_M:.1f} → {w[-1] * NM_PER_M:.1f}" if w else "–"
            ln.append(f"| {n} | {r['crossing_m'] * NM_PER_M:.0f} | {r['absorbed_m'] * NM_PER_M:.0f} | "
                      f"{sh['travel_after_crossing_m'] * NM_PER_M:.0f} | {sh['measured_m_s']:.1f} | "
                      f"{sh['rankine_hugoniot_m_s']:.1f} | {_pct(sh['rankine_hugoniot_rel'])} | {sh['exact_chord_m_s']:.1f} | "
                      f"{wtxt} | {sh['ringing_energy_J_m2']:.3g} | {sh['linear_ringing_energy_J_m2']:.3g} | "
                      f"{sh['dissipation_on_path_J_m2']:.3g} |")
    diag = {n: r["momentum_balance_diagnostic_m_s"] for n, r in rows.items()
            if r["momentum_balance_diagnostic_m_s"] is not None}
    if diag:
        ln += ["", "Diagnostic, not a validation: the momentum front P/(ρ0 A v0) reads σ(behind)/(ρ0 v0), the "
               "Rankine–Hugoniot momentum balance by construction for a shock, a fan or a linear material alike: "
               + "; ".join(f"{n} {v:.1f} m/s" for n, v in diag.items()) + "."]
    ln += [""]
    for n in rows:
        ln += [f"![{n}: profiles against the exact solution]({fig_profiles(n, scenes[n], Path(outdir))})"]
    return rows, "\n".join(ln) + "\n"
