"""Report part for the single-crystal finite-strain scenes (issue 17): uniaxial-stress tension against
LAMMPS, and shocks against Rankine–Hugoniot.

Scenes are recognized by their summary keys (the i17 scene contract): a crystal tension has `orientation`
and a `stress_xx_GPa` list; a shock is a plate with `rankine_hugoniot_m_s`. Both read the LAMMPS
reference the scene rule wrote beside the summary, <scene dir>/lammps_reference.json: for tension
the uniaxial-stress curve {strain, stress_xx_GPa, lateral_strain} (y, z relaxed to zero stress), for a
shock the uniaxial-strain curve {strain, stress_xx_GPa}.

Rankine–Hugoniot (mass and momentum across a steady front, any dissipation): U_s² = σ_xx(ε)/(ρ0 ε)
and u_p = U_s |ε|, so the strain behind the front of a piston at speed v solves σ_xx(ε)·ε = ρ0 v²;
the report solves it again from the LAMMPS curve as a check of the scene's own number.

summary.json (report), scenes.<name>: crystal tension `orientation`, `strain_min`, `strain_max`,
`stress_dev_max_GPa`, `stress_dev_max_rel` (over |σ_ref| ≥ 0.05 GPa), `stress_points`,
`stress_points_within` (|Δσ| ≤ max(0.5 %·|σ_ref|, 0.05 GPa)), `lateral_strain_dev_max` (and `E_GPa`,
`nu` of the scene); shock `orientation`, `velocity_m_s`, `measured_m_s`, `rankine_hugoniot_m_s`,
`rankine_hugoniot_rel` (measured/RH − 1), `linear_m_s`, `linear_rel`, `strain_behind_front`,
`rankine_hugoniot_lammps_m_s` and `strain_rankine_hugoniot` (solved here), and as the scene gives them
`front`, `half_amplitude_m_s`, `momentum_front_m_s`, `linear_reference_m_s`, `linear_reference_rel`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from msdem.errors import InputError
from msdem.io_utils import atomic_savefig
from msdem.units import GPA_PA, NM_PER_M, NS_PER_S

REFERENCE = "lammps_reference.json"
STRESS_ABS_GPA, STRESS_REL = 0.05, 0.005  # issue 17: σ_xx within 0.5 % (or 0.05 GPa) at every strain


def is_crystal_tension(summary: dict) -> bool:
    return summary.get("kind") == "tension" and "orientation" in summary and isinstance(
        summary.get("stress_xx_GPa"), list)


def is_shock(summary: dict) -> bool:
    return summary.get("kind") == "plate" and "rankine_hugoniot_m_s" in summary


def _numbers(d: dict, key: str, where) -> np.ndarray:
    v = d.get(key)
    try:
        a = np.asarray(v, float)
    except (TypeError, ValueError):
        a = np.array([])
    if v is None or a.ndim != 1 or a.size == 0 or not np.all(np.isfinite(a)):
        raise InputError(f"{where}: {key!r} must be a non-empty list of finite numbers (got {v!r:.80})")
    return a


def _number(d: dict, key: str, where) -> float:
    v = d.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise InputError(f"{where}: {key!r} must be a finite number (got {v!r})")
    return float(v)


def load_reference(scene_dir, keys) -> dict:
    """<scene_dir>/lammps_reference.json with `keys` checked (equal-length lists of finite numbers)."""
    import json

    path = Path(scene_dir) / REFERENCE
    if not path.is_file():
        raise InputError(f"{path}: not found (the scene's LAMMPS reference, written by its scene rule)")
    try:
        ref = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not valid JSON ({exc})") from None
    out = {"orientation": ref.get("orientation")}
    for k in keys:
        out[k] = _numbers(ref, k, path)
        if len(out[k]) != len(out[keys[0]]):
            raise InputError(f"{path}: {k!r} has {len(out[k])} values, {keys[0]!r} {len(out[keys[0]])}")
    return out


def curve(strain, values, where):
    """σ(ε) (or any value) through the reference points: a cubic spline (exact at the points; the
    references are smooth curves from a minimization per strain), linear with fewer than 4 points.
    Returns a callable that refuses strains outside the reference's range."""
    from scipy.interpolate import CubicSpline

    order = np.argsort(strain)
    e, v = np.asarray(strain)[order], np.asarray(values)[order]
    if np.any(np.diff(e) <= 0):
        raise InputError(f"{where}: repeated strain {e[np.flatnonzero(np.diff(e) <= 0)[0]]:g} in the reference")
    f = CubicSpline(e, v) if len(e) >= 4 else (lambda x: np.interp(x, e, v))
    tol = 1e-9 * max(float(np.ptp(e)), 1e-12)

    def at(x):
        x = np.asarray(x, float)
        if np.any(x < e[0] - tol) or np.any(x > e[-1] + tol):
            bad = x[(x < e[0] - tol) | (x > e[-1] + tol)].ravel()[0]
            raise InputError(f"{where}: strain {bad:g} lies outside the reference's range [{e[0]:g}, {e[-1]:g}]")
        return f(np.clip(x, e[0], e[-1]))

    return at


def crystal_tension_row(summary: dict, scene_dir) -> dict:
    """The scene's σ_xx and lateral strain against the LAMMPS uniaxial-stress curve at every measured
    strain: per-point and largest deviations, and how many points meet |Δσ| ≤ max(0.5 %·|σ_ref|, 0.05 GPa)."""
    where = Path(scene_dir) / "summary.json"
    ref = load_reference(scene_dir, ("strain", "stress_xx_GPa", "lateral_strain"))
    eps = _numbers(summary, "strain", where)
    sxx = _numbers(summary, "stress_xx_GPa", where)
    lat = _numbers(summary, "lateral_strain", where)
    if not len(eps) == len(sxx) == len(lat):
        raise InputError(f"{where}: 'strain', 'stress_xx_GPa', 'lateral_strain' differ in length "
                         f"({len(eps)}, {len(sxx)}, {len(lat)})")
    if ref["orientation"] is not None and list(ref["orientation"]) != list(summary["orientation"]):
        raise InputError(f"{Path(scene_dir) / REFERENCE}: orientation {ref['orientation']} is not the scene's "
                         f"{summary['orientation']}")
    rpath = Path(scene_dir) / REFERENCE
    s_ref = curve(ref["strain"], ref["stress_xx_GPa"], rpath)(eps)
    l_ref = curve(ref["strain"], ref["lateral_strain"], rpath)(eps)
    dev = sxx - s_ref
    big = np.abs(s_ref) >= STRESS_ABS_GPA  # the relative deviation where the reference stress is not ~0
    within = np.abs(dev) <= np.maximum(STRESS_REL * np.abs(s_ref), STRESS_ABS_GPA)
    row = {"kind": "tension", "elements": summary["elements"], "wall_s": summary["wall_s"],
           "orientation": list(summary["orientation"]), "strain_min": float(eps.min()), "strain_max": float(eps.max()),
           "stress_dev_max_GPa": float(np.max(np.abs(dev))),
           "stress_dev_max_rel": float(np.max(np.abs(dev[big]) / np.abs(s_ref[big]))) if big.any() else 0.0,
           "stress_points": int(len(eps)), "stress_points_within": int(within.sum()),
           "lateral_strain_dev_max": float(np.max(np.abs(lat - l_ref)))}
    for k in ("E_GPa", "nu"):  # the small-strain fit, where the scene gives one
        if k in summary:
            row[k] = summary[k]
    series = {"strain": eps, "stress_xx_GPa": sxx, "lateral_strain": lat, "stress_ref_GPa": s_ref,
              "lateral_ref": l_ref, "dev_GPa": dev, "reference": ref}
    return row, series


def hugoniot_strain(ref: dict, velocity_m_s: float, density_kg_m3: float, where) -> float:
    """The strain behind a steady front driven at `velocity_m_s` (> 0: compression, ε < 0) on the
    reference uniaxial-strain curve: the root of σ_xx(ε)·ε = ρ0 v² (Rankine–Hugoniot with u_p = U_s|ε|)."""
    from scipy.optimize import brentq

    sign = -1.0 if velocity_m_s > 0 else 1.0
    sigma = curve(ref["strain"], ref["stress_xx_GPa"], where)
    e = np.asarray(ref["strain"])
    e_end = float(np.max(e * sign))  # the furthest reference strain on the driven side
    target = density_kg_m3 * velocity_m_s**2

    def g(m):
        return float(sigma(sign * m)) * GPA_PA * sign * m - target

    if not e_end > 0 or g(e_end) <= 0:
        raise InputError(f"{where}: the reference curve does not reach the strain of a {velocity_m_s:g} m/s piston "
                         f"(σ·ε = ρ0 v² = {target / GPA_PA:.4g} GPa)")
    m0 = 1e-6 * e_end
    if g(m0) >= 0:
        raise InputError(f"{where}: σ_xx·ε ≥ ρ0 v² already at strain {sign * m0:g} (a reference without σ(0) = 0?)")
    return sign * brentq(g, m0, e_end, xtol=1e-12 * e_end, rtol=1e-12)


def shock_row(summary: dict, scene_dir) -> tuple[dict, dict]:
    """Measured front speed against the scene's Rankine–Hugoniot and small-strain speeds, with the
    Rankine–Hugoniot speed solved again here from lammps_reference.json and the piston speed."""
    where = Path(scene_dir) / "summary.json"
    rpath = Path(scene_dir) / REFERENCE
    ref = load_reference(scene_dir, ("strain", "stress_xx_GPa"))
    v = _number(summary, "velocity_m_s", where)
    rho = _number(summary, "density_kg_m3", where)
    meas = _number(summary, "measured_m_s", where)
    rh = _number(summary, "rankine_hugoniot_m_s", where)
    lin = _number(summary, "linear_m_s", where)
    eps = summary.get("strain_behind_front")  # None where the scene found too few planes behind the front
    if eps is not None:
        eps = _number(summary, "strain_behind_front", where)
    x, t = _numbers(summary, "probe_x_m", where), _numbers(summary, "arrival_s", where)
    if len(x) != len(t) or len(x) < 2:
        raise InputError(f"{where}: 'probe_x_m' and 'arrival_s' need the same length, at least 2 ({len(x)}, {len(t)})")
    e_rh = hugoniot_strain(ref, v, rho, rpath)
    rh_here = abs(v / e_rh)
    row = {"kind": "plate", "elements": summary["elements"], "wall_s": summary["wall_s"],
           "orientation": list(summary["orientation"]), "velocity_m_s": v, "measured_m_s": meas,
           "rankine_hugoniot_m_s": rh, "rankine_hugoniot_rel": meas / rh - 1.0, "linear_m_s": lin,
           "linear_rel": meas / lin - 1.0, "strain_behind_front": eps,
           "rankine_hugoniot_lammps_m_s": rh_here, "strain_rankine_hugoniot": e_rh}
    # the front the scene measured (half_amplitude or momentum) and both fits' speeds, when the scene gives them;
    # the same-mesh linear rerun
    for k in ("front", "half_amplitude_m_s", "momentum_front_m_s", "linear_reference_m_s", "linear_reference_rel"):
        if k in summary:
            row[k] = summary[k]
    return row, {"probe_x_m": x, "arrival_s": t}


def front_lines(row: dict, series: dict) -> dict:
    """The lines of the shock figure: the measured points' line fit x = U·t + b, and lines of the
    Rankine–Hugoniot and small-strain slopes through the same time intercept t0 = −b/U (where the fit
    puts the front at x = 0). {'t0_s', 'fit': (U, b), name: (t (2,), x (2,))}."""
    t, x = series["arrival_s"], series["probe_x_m"]
    u, b = np.polyfit(t, x, 1)
    t0 = -b / u
    tt = np.array([min(t0, t.min()), t.max() + 0.05 * np.ptp(t)])
    return {"t0_s": t0, "fit": (u, b),
            "rankine_hugoniot": (tt, row["rankine_hugoniot_m_s"] * (tt - t0)),
            "linear": (tt, row["linear_m_s"] * (tt - t0))}


def fig_shock(name: str, row: dict, series: dict, outdir: Path):
    """shock_<name>.png: front position against time (probe arrivals, markers) with the Rankine–Hugoniot
    and the small-strain lines through one intercept; right, the same relative to the small-strain line.
    Returns (file name, figure data)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    lines = front_lines(row, series)
    t, x = series["arrival_s"], series["probe_x_m"]
    t0, lin = lines["t0_s"], row["linear_m_s"]
    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4))
    ax1.plot(t * NS_PER_S, x * NM_PER_M, "o", label=f"measured {row['measured_m_s']:.0f} m/s (fit)")
    for key, style, label in (("rankine_hugoniot", "r-", f"Rankine–Hugoniot {row['rankine_hugoniot_m_s']:.0f} m/s"),
                              ("linear", "k--", f"small strain {lin:.0f} m/s")):
        tt, xx = lines[key]
        ax1.plot(tt * NS_PER_S, xx * NM_PER_M, style, label=label)
        ax2.plot(tt * NS_PER_S, (xx - lin * (tt - t0)) * NM_PER_M, style, label=label)
    ax2.plot(t * NS_PER_S, (x - lin * (t - t0)) * NM_PER_M, "o", label="measured")
    ax1.set_ylabel("front position x (nm)")
    ax2.set_ylabel("x − small-strain line (nm)")
    o = "".join(str(i) for i in row["orientation"])
    eps = row["strain_behind_front"]
    ax1.set_title(f"{name}: [{o}], piston {row['velocity_m_s']:.0f} m/s, ε behind front "
                  + ("not measured" if eps is None else f"{eps:+.4f}") + f" (Hugoniot {row['strain_rankine_hugoniot']:+.4f})",
                  fontsize=9)
    ax2.set_title(f"measured − RH: {100 * row['rankine_hugoniot_rel']:+.2f} %; measured − small strain: "
                  f"{100 * row['linear_rel']:+.2f} %", fontsize=9)
    for ax in (ax1, ax2):
        ax.set_xlabel(f"time (ns): arrivals of the {_front_name(row)}")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fname = f"shock_{name}.png"
    atomic_savefig(fig, Path(outdir) / fname, dpi=120)
    plt.close(fig)
    return fname, lines


def _front_name(row: dict) -> str:
    return {"momentum": "momentum front", "half_amplitude": "half-amplitude point"}.get(
        row.get("front") or "half_amplitude", str(row.get("front")))


def third_order_model_100(targets: dict, nonlinear_reference, strains) -> list[dict] | None:
    """The [100] uniaxial-stress curves of the third-order model (msdem.nonlinear.third_order_uniaxial_stress_100):
    the targets' C11, C12 (Table 1, the second-order constants the fit holds) with experiment's C111, C112,
    C123, and, where the reference names a DFT record (its dft_record), the record's own C11, C12, C111, C112,
    C123 (the DFT curve from its third-order model: the record's uniaxial curves are uniaxial strain, the
    figure's are uniaxial stress). None without a nonlinear reference."""
    from msdem.elasticity import cubic_stiffness_gpa, voigt_stiffness
    from msdem.nonlinear import TOEC_KEYS, cubic_third_order_voigt, load_nonlinear_reference, \
        third_order_uniaxial_stress_100

    if not nonlinear_reference:
        return None
    ref = load_nonlinear_reference(nonlinear_reference)
    exp = ref["experiment"]
    sets = [((targets["C11"], targets["C12"], targets["C44"]), exp["constants_GPa"], "experiment")]
    if ref.get("dft"):
        dft = ref["dft"]
        c2 = dft["second_order_GPa"]
        sets.append(((c2["C11"], c2["C12"], c2["C44"]), dft["constants_GPa"],
                     "DFT record" + ("" if dft["k_converged"] else " (k-checks not all passed)")))
    out = []
    for cubic, c3_gpa, label in sets:
        c3 = cubic_third_order_voigt(*(float(c3_gpa[k]) for k in TOEC_KEYS))
        sig, lat = third_order_uniaxial_stress_100(voigt_stiffness(cubic_stiffness_gpa(*cubic)), c3, strains)
        out.append({"strain": np.asarray(strains, float), "stress_xx_GPa": sig, "lateral_strain": lat,
                    "label": label})
    return out


def fig_crystal_tension(scenes: dict, outdir: Path, model: dict | None = None):
    """crystal_tension.png: σ_xx (left) and lateral strain (right) against strain, the scenes' points
    (markers) on the LAMMPS uniaxial-stress curves (lines, the reference points joined), one colour
    per scene; `model` (third_order_model_100's curves) dashed (experiment's constants) and dotted (the
    DFT record's) beside them where a scene is along [100].
    `scenes` {name: series of crystal_tension_row}. Returns the file name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(1, 2, figsize=(11, 4.2))
    for k, (name, s) in enumerate(scenes.items()):
        c = f"C{k % 10}"
        ref = s["reference"]
        order = np.argsort(ref["strain"])
        o = "".join(str(i) for i in ref["orientation"]) if ref["orientation"] is not None else "?"
        e_ref = ref["strain"][order] * 100
        ax1.plot(e_ref, ref["stress_xx_GPa"][order], "-", color=c, label=f"LAMMPS [{o}]")
        ax1.plot(s["strain"] * 100, s["stress_xx_GPa"], "o", color=c, mfc="none", label=f"{name}")
        ax2.plot(e_ref, ref["lateral_strain"][order] * 100, "-", color=c, label=f"LAMMPS [{o}]")
        ax2.plot(s["strain"] * 100, s["lateral_strain"] * 100, "o", color=c, mfc="none", label=f"{name}")
    if model and any(list(s["reference"]["orientation"] or []) == [1, 0, 0] for s in scenes.values()):
        for m, style in zip(model, ("k--", "k:")):
            ax1.plot(m["strain"] * 100, m["stress_xx_GPa"], style, lw=1, label=f"3rd-order [100], {m['label']}")
            ax2.plot(m["strain"] * 100, m["lateral_strain"] * 100, style, lw=1, label=f"3rd-order [100], {m['label']}")
    ax1.set_ylabel("σ_xx (GPa)")
    ax1.set_title("Uniaxial stress, single crystal: σ_xx against LAMMPS", fontsize=9)
    ax2.set_ylabel("lateral strain (ε_yy + ε_zz)/2 (%)")
    ax2.set_title("Lateral strain against LAMMPS (y, z at zero stress)", fontsize=9)
    for ax in (ax1, ax2):
        ax.set_xlabel("strain ε_xx (%)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    fname = "crystal_tension.png"
    atomic_savefig(fig, Path(outdir) / fname, dpi=120)
    plt.close(fig)
    return fname


def caption(fname: str) -> str | None:
    """The report.md caption of a figure of this module (None for others')."""
    if fname == "crystal_tension.png":
        return ("crystal_tension.png: single-crystal uniaxial stress, σ_xx and the lateral strain against the strain: "
                "the scenes (markers) on the LAMMPS curves (lines) of the same orientation; dashed, along [100], the "
                "third-order model of the targets' C11, C12 and experiment's C111, C112, C123 (McSkimin & Andreatch "
                "1964, room temperature: silicon's own nonlinearity); dotted, the third-order model of the PySCF "
                "record's own C11, C12, C111, C112, C123 (config/reference/silicon_nonlinear_pyscf.json, static "
                "lattice; its k-checks: docs/results.md).")
    if fname.startswith("shock_") and fname.endswith(".png"):
        return (f"{fname}: front position (the scene's front's arrivals at the probe planes) against time, with the "
                "Rankine–Hugoniot and small-strain lines through the measured fit's time intercept; right, the same "
                "relative to the small-strain line.")
    return None


def markdown(rows: dict, series: dict) -> list[str]:
    """The report.md section for the crystal tension and shock rows (by scene name)."""
    ln = []
    tension = {n: r for n, r in rows.items() if "stress_dev_max_GPa" in r}
    shocks = {n: r for n, r in rows.items() if "rankine_hugoniot_m_s" in r}
    if tension:
        ln += ["## Single crystal, finite strain: uniaxial stress against LAMMPS", "",
               "| scene | orientation | elements | strains | max \\|Δσ_xx\\| (GPa) | max \\|Δσ_xx\\|/\\|σ_ref\\| | points "
               "within 0.5 % or 0.05 GPa | max \\|Δ lateral strain\\| | wall (s) |",
               "|---|---|---|---|---|---|---|---|---|"]
        for n, r in tension.items():
            o = "".join(str(i) for i in r["orientation"])
            ln.append(f"| {n} | [{o}] | {r['elements']} | {100 * r['strain_min']:+.1f} … {100 * r['strain_max']:+.1f} % | "
                      f"{r['stress_dev_max_GPa']:.2e} | {100 * r['stress_dev_max_rel']:.3f} % | "
                      f"{r['stress_points_within']} / {r['stress_points']} | {r['lateral_strain_dev_max']:.2e} | "
                      f"{r['wall_s']:.1f} |")
        ln += ["", "Per point (Δσ = scene − LAMMPS at the scene's strain; the LAMMPS curve through its points by a cubic "
               "spline):", ""]
        for n in tension:
            s = series[n]
            ln += [f"{n}:", "", "| strain (%) | σ_xx scene (GPa) | σ_xx LAMMPS (GPa) | Δσ (GPa) | lateral scene (%) | "
                   "lateral LAMMPS (%) |", "|---|---|---|---|---|---|"]
            for e, a, b, d, la, lb in zip(s["strain"], s["stress_xx_GPa"], s["stress_ref_GPa"], s["dev_GPa"],
                                          s["lateral_strain"], s["lateral_ref"]):
                ln.append(f"| {100 * e:+.3f} | {a:.4f} | {b:.4f} | {d:+.5f} | {100 * la:+.4f} | {100 * lb:+.4f} |")
            ln.append("")
        ln += ["The reference: LAMMPS, the same Tersoff set and crystal, x strained, y and z relaxed to zero stress "
               "(fix box/relax), atoms minimized (lammps_reference.json beside each scene). The relative deviation "
               f"is over the points with |σ_ref| ≥ {STRESS_ABS_GPA} GPa; the issue's criterion is |Δσ| ≤ "
               f"max({100 * STRESS_REL:.1f} %·|σ_ref|, {STRESS_ABS_GPA} GPa) at every strain. Figure: crystal_tension.png.",
               ""]
    if shocks:
        ln += ["## Single crystal shocks against Rankine–Hugoniot", "",
               "| scene | orientation | piston (m/s) | front | measured (m/s) | the other front (m/s) | "
               "Rankine–Hugoniot (m/s) | measured/RH − 1 | "
               "RH from lammps_reference.json here (m/s) | small strain (m/s) | measured/small − 1 | ε behind front "
               "(measured) | ε on the Hugoniot | wall (s) |", "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
        for n, r in shocks.items():
            o = "".join(str(i) for i in r["orientation"])
            front = r.get("front") or "half_amplitude"
            other_key = "half_amplitude_m_s" if front == "momentum" else "momentum_front_m_s"
            other = r.get(other_key)
            other = "–" if other is None else f"{other:.1f} ({other_key[:-4].replace('_', ' ')})"
            ln.append(f"| {n} | [{o}] | {r['velocity_m_s']:.0f} | {front.replace('_', ' ')} | {r['measured_m_s']:.1f} | "
                      f"{other} | {r['rankine_hugoniot_m_s']:.1f} | "
                      f"{100 * r['rankine_hugoniot_rel']:+.3f} % | {r['rankine_hugoniot_lammps_m_s']:.1f} | "
                      f"{r['linear_m_s']:.1f} | {100 * r['linear_rel']:+.3f} % | "
                      + ("–" if r["strain_behind_front"] is None else f"{r['strain_behind_front']:+.5f}") + " | "
                      f"{r['strain_rankine_hugoniot']:+.5f} | {r['wall_s']:.1f} |")
        ln += ["", "Rankine–Hugoniot: U_s² = σ_xx(ε)/(ρ0 ε), u_p = U_s|ε|, σ_xx(ε) the LAMMPS uniaxial-strain curve of the "
               "same orientation; 'RH here' solves σ_xx(ε)·ε = ρ0 v² on that curve again from the piston speed v "
               "(a check of the scene's number); the issue's criterion is |measured/RH − 1| ≤ 1 %. Measured: the line fit "
               "of the arrival times at the probe planes of the scene's front ('half amplitude': where the plane-averaged "
               "velocity reaches v0/2; 'momentum': the equivalent-step front P/(ρ0 A v0), P the body's momentum). "
               "Figures: shock_<scene>.png (the lines through the measured fit's time intercept).", ""]
    return ln
