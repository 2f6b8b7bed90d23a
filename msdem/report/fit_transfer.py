"""Report section: the trade-off between the seven targets and the held-out properties.

From fit_extras.json's `heldout_comparison` (`msdem fit-extras`, read into the report's fit record): for the paper's Table 2 set, Tersoff's
Si(B) and Si(C) and the candidates the second stage walked along the exact-fit family, the RMS
relative error of the seven Table 1 targets (at a*) against the held-out score (weighted RMS error
of sc, β-tin, bcc, fcc minus diamond, the (100)/(111) surface energies and the relaxed vacancy
energy, config/reference/silicon_transferability.yaml, and, with fit.manifold.nonlinear_reference, of
the relaxed third-order constants and B′ against experiment). A figure (fit_transfer.png) and tables.

With pareto.json (msdem/fit/pareto.py) the figure adds the trade-off front: the lowest held-out score
found for each weight of the target error, from the best walked exact fit, with its own table and where it reaches
the published sets' scores.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from msdem.io_utils import atomic_savefig

KEYS = ("dE_sc", "dE_beta_tin", "dE_bcc", "dE_fcc", "gamma_100", "gamma_111", "E_vac")


def fit_transfer_section(fit: dict, outdir, pareto: dict | None = None) -> str:
    """Markdown of the section (empty when the fit ran without its second stage)."""
    comp = fit.get("heldout_comparison") or {}
    if not comp:
        return ""
    front = (pareto or {}).get("front") or []
    _figure(comp, Path(outdir) / "fit_transfer.png", front)
    ln = ["", "## Targets against held-out properties (second fit stage)", "",
          "![trade-off](fit_transfer.png)", "",
          "| set | target RMS (%) | held-out score | " + " | ".join(KEYS) + " |",
          "|---|---|---|" + "---|" * len(KEYS)]
    for name, c in comp.items():
        if c.get("walk_start"):
            continue
        cells = " | ".join(f"{c['calc'][k]:.3g}" for k in KEYS)
        ln.append(f"| {name} | {100 * c['target_rms_rel']:.3g} | {c['heldout_score']:.3f} | {cells} |")
    walks = (fit.get("manifold") or {}).get("walks") or []
    for w in walks:
        best = f" (best at step {w['best_step']})" if "best_step" in w else ""
        poly = (f" (polytypes, surfaces, vacancy alone {w['polytype_score_start']:.3f} -> {w['polytype_score']:.3f})"
                if "polytype_score" in w else "")
        ln.append(f"- walk from start {w['start']}: held-out score {w['score_start']:.3f} -> {w['score']:.3f}{best}{poly} in "
                  f"{w['steps']} steps ({w['evaluations']} evaluations, {w['wall_s']:.0f} s), loss {w['loss']:.1e}, "
                  f"family dimension {w['family_dimension']}")
        for b in w.get("variables_at_bound", []):
            ln.append(f"  - its end point has {b['variable']} = {b['value']:.6g} on its fit.bounds bound {b['bound']:.6g}: "
                      "the walk held it there (a finding: the optimum along the family lies beyond the bound)")
    best_walk = min((c["heldout_score"] for n, c in comp.items() if n.startswith("cand")), default=None)
    published = {n: comp[n]["heldout_score"] for n in ("paper", "Si(B)", "Si(C)") if n in comp}
    if best_walk is not None and published:
        best_pub = min(published, key=published.get)
        verdict = ("below" if best_walk < published[best_pub] else "above")
        ln.append(f"- the best walked exact fit scores {best_walk:.3f}, {verdict} the best published set "
                  f"({best_pub}, {published[best_pub]:.3f}, which misses the targets by "
                  f"{100 * comp[best_pub]['target_rms_rel']:.1f} % RMS)")
    ln += nonlinear_lines(fit, comp)
    if front:
        ln += pareto_lines(pareto, comp)
        ln += front_goal_lines(front, _nonlinear_reference(fit))
    return "\n".join(ln) + "\n"


def _nonlinear_reference(fit: dict) -> dict | None:
    """The fit's nonlinear reference (`load_nonlinear_reference` of fit.manifold.nonlinear_reference), or None."""
    from msdem.nonlinear import load_nonlinear_reference

    path = ((fit.get("manifold") or {}).get("settings") or {}).get("nonlinear_reference")
    return load_nonlinear_reference(path) if path else None


def front_goal_lines(front: list[dict], ref: dict | None) -> list[str]:
    """Issue 29's goals (the nonlinear reference's `goals`) along the trade-off front: per point β₁₀₀, C144, the
    six constants' RMS deviation from experiment and their signs, and the polytype score; then, per goal, the
    points that meet it and whether one meets them all (the price of the goals in target error)."""
    from msdem.nonlinear import compare_with_experiment, nonlinear_verdict

    goals = ((ref or {}).get("experiment") or {}).get("goals")
    if not goals or not front or "beta_100" not in front[0] or "C111" not in front[0]["calc"]:
        return []
    lo, hi = goals["beta_100"]
    rows, meets = [], {"beta": [], "rms": [], "signs": [], "poly": []}
    for i, p in enumerate(front):
        c = {**p["calc"], "beta_100": p["beta_100"]}
        rms = compare_with_experiment(c, ref["experiment"])["rms_GPa"]
        signs = not [r for r in nonlinear_verdict(c, ref) if not r.startswith("beta")]
        ok = {"beta": lo <= p["beta_100"] <= hi, "rms": rms <= goals["rms_GPa"], "signs": signs,
              "poly": p["polytype_score"] <= goals["polytype_score"]}
        for k, v in ok.items():
            if v:
                meets[k].append(i)
        rows.append(f"| front {i} | {100 * p['target_rms_rel']:.3g} | {p['beta_100']:.2f} | {c['C144']:.0f} | "
                    f"{rms:.0f} | {'yes' if signs else 'no'} | {p['polytype_score']:.3f} | "
                    + ("all" if all(ok.values()) else ", ".join(k for k, v in ok.items() if not v) + " missed") + " |")
    names = {"beta": f"β₁₀₀ in [{lo:g}, {hi:g}]", "rms": f"RMS from experiment <= {goals['rms_GPa']:g} GPa",
             "signs": f"experiment's signs (within {ref['sign_tolerance_GPa']:g} GPa)",
             "poly": f"polytype score <= {goals['polytype_score']:g}"}
    ln = ["", "#### Issue 29's goals along the front", "",
          "The goals of the nonlinear reference (" + "; ".join(names.values()) + ") at each front point (β₁₀₀ from "
          "the point's own C11 and relaxed C111):", "",
          "| point | target RMS (%) | β₁₀₀ | C144 | RMS vs exp. (GPa) | signs | polytype score | goals |",
          "|---|---|---|---|---|---|---|---|", *rows, ""]
    for k, idx in meets.items():
        if idx:
            ln.append(f"- {names[k]}: front points {', '.join(map(str, idx))} (from target RMS "
                      f"{100 * front[idx[0]]['target_rms_rel']:.3g} %)")
        else:
            ln.append(f"- {names[k]}: no front point (up to target RMS {100 * front[-1]['target_rms_rel']:.3g} %)")
    together = [i for i in range(len(front)) if all(i in v for v in meets.values())]
    ln.append(f"- all together: front point {together[0]}, at target RMS {100 * front[together[0]]['target_rms_rel']:.3g} %"
              if together else "- all together: **no front point** holds every goal at once: the Tersoff form with "
              "these entries cannot meet them together along this front; the goal is then what the front reaches "
              "(the rows above)")
    return ln


def nonlinear_lines(fit: dict, comp: dict) -> list[str]:
    """The relaxed third-order constants, B′ and β₁₀₀ of every set against experiment (the fit's
    nonlinear reference), with each set's RMS deviation and the screen's verdict on its nonlinearity."""
    from msdem.nonlinear import TOEC_KEYS, nonlinear_verdict

    sets = {n: c["nonlinear"] for n, c in comp.items() if c.get("nonlinear")}
    ref = _nonlinear_reference(fit) if sets else None
    if ref is None:
        return []
    exp = ref["experiment"]
    dft = ref.get("dft")
    against = (f"Against experiment ({exp['source']}, {exp.get('temperature_K', '?')} K; adiabatic, Brugger) and DFT "
               f"({dft['source']}; k-check {'passed' if dft['k_converged'] else 'failed'}): a constant contradicting "
               "both in sign rejects the set. " if dft else
               f"Against experiment ({exp['source']}, {exp.get('temperature_K', '?')} K; adiabatic, Brugger): no DFT "
               "nonlinear record is named (the reference's dft_record), so experiment is the only reference. ")
    ln = ["", "### Third-order elasticity of the sets (relaxed, at each set's own a0; GPa)", "",
          against + "Each set's constants by "
          "central differences of the exact stress along the relaxation path (msdem.nonlinear.elastic_constants_fast, "
          "held to the exact JAX derivatives by tests/properties/test_nonlinear.py). β₁₀₀ = −(3C11 + C111)/C11 > 0: "
          "compressive [100] waves steepen into shocks.", "",
          *curve_lines(ref),
          "| set | " + " | ".join(TOEC_KEYS) + " | B′ | β₁₀₀ | RMS vs exp. | curve score | polytype score | held-out score "
          "| verdict |",
          "|---|" + "---|" * (len(TOEC_KEYS) + 8)]
    e = exp["constants_GPa"]
    beta_exp = -(3.0 * exp["C11_GPa"] + e["C111"]) / exp["C11_GPa"]
    ln.append("| experiment | " + " | ".join(f"{e[k]:.0f}" for k in TOEC_KEYS) + f" | {exp['B_prime']:.2f} | "
              f"{beta_exp:.2f} | – | – | – | – | – |")
    if dft:
        d, bp = dft["constants_GPa"], dft["B_prime"]
        rms_dft = float(np.sqrt(np.mean([(d[k] - e[k]) ** 2 for k in TOEC_KEYS])))
        ln.append("| DFT (static lattice) | " + " | ".join(f"{d[k]:.0f}" for k in TOEC_KEYS) + " | "
                  + (f"{bp:.2f}" if bp is not None else "–") + f" | – | {rms_dft:.0f} | – | – | – | – |")
    for name, c in sets.items():
        rms = float(np.sqrt(np.mean([(c[k] - e[k]) ** 2 for k in TOEC_KEYS])))
        reasons = nonlinear_verdict(c, ref)
        verdict = "; ".join(r.split(":")[0] for r in reasons) if reasons else "agrees in sign"
        ln.append(f"| {name} | " + " | ".join(f"{c[k]:.0f}" for k in TOEC_KEYS) + f" | {c['B_prime']:.2f} | "
                  f"{c['beta_100']:.2f} | {rms:.0f} | "
                  + (f"{comp[name]['curve_score']:.3f}" if "curve_score" in comp[name] else "–")
                  + f" | {comp[name].get('polytype_score', float('nan')):.3f} | "
                  f"{comp[name]['heldout_score']:.3f} | {verdict} |")
    return ln


def curve_lines(ref: dict) -> list[str]:
    """What the held-out score takes from the DFT record's uniaxial curves (the reference's score.curves)."""
    pts = {k: r for k, r in ref["entries"].items() if "direction" in r}
    if not pts and not ref.get("curves_missing"):
        return []
    dirs = sorted({r["direction"] for r in pts.values()})
    text = ("The held-out score also takes the nonlinear part σ_nn(ε) − M ε of the DFT record's uniaxial-strain "
            "curves (M the uniaxial modulus of each side's own C11, C12, C44): "
            + "; ".join(f"[{d}] at ε = " + ", ".join(f"{100 * r['strain']:+.1f}" for r in pts.values()
                                                   if r["direction"] == d) + " %, scale "
                        f"{next(r['scale'] for r in pts.values() if r['direction'] == d):.2f} GPa" for d in dirs)
            + "; each curve weighs as one constant. The curve score is the RMS of (calc − DFT)/scale over those points.")
    if ref.get("curves_missing"):
        text += (" Not scored: the record has no curve along " + ", ".join(f"[{d}]" for d in ref["curves_missing"])
                 + " yet.")
    return [text, ""]


def pareto_lines(pareto: dict, comp: dict) -> list[str]:
    """The front's table and what it shows (msdem/fit/pareto.py)."""
    front = pareto["front"]
    st = pareto["start"]
    ln = ["", "### The trade-off front (results/fit/pareto.json)", "",
          f"From the best walked exact fit ({st['candidate']}, held-out score {st['heldout_score']:.3f} as the screen "
          "computes it): held-out error + w × (mean square relative error of the seven targets) minimized by "
          "L-BFGS-B for falling w, each from the previous point, a0 held at a*. Each point recomputed "
          "independently (numba central differences for the targets, global volume scans and a fresh vacancy "
          "relaxation at the set's own a0): largest difference "
          + ", ".join(f"{k} {v:.1e}" for k, v in pareto["checks"]["independent_max_abs_diff"].items()) + ".", "",
          "| set | w | target RMS (%) | held-out score | " + " | ".join(KEYS) + " |",
          "|---|---|---|---|" + "---|" * len(KEYS)]
    for i, p in enumerate(front):
        cells = " | ".join(f"{p['calc'][k]:.3g}" for k in KEYS)
        w = "∞" if p["weight"] is None else f"{p['weight']:.3g}"
        ln.append(f"| front {i} | {w} | {100 * p['target_rms_rel']:.3g} | {p['heldout_score']:.3f} | {cells} |")
    for name, c in pareto["published"].items():
        cells = " | ".join(f"{c['calc'][k]:.3g}" for k in KEYS)
        ln.append(f"| {name} | – | {100 * c['target_rms_rel']:.3g} | {c['heldout_score']:.3f} | {cells} |")
    ln.append("")
    for p in pareto.get("dominated", []):
        ln.append(f"- dropped from the front (dominated by a point of a smaller weight: L-BFGS-B stopped at its "
                  f"iteration cap short of this weight's optimum): w = {p['weight']:.3g}, target RMS "
                  f"{100 * p['target_rms_rel']:.2f} %, held-out score {p['heldout_score']:.3f}")
    if st.get("note"):
        ln.append(f"- the walk itself recorded {st['walk_recorded_score']:.3f} for {st['candidate']}: {st['note']}")
    exact = front[0]["heldout_score"]
    for name, x in pareto["crossing"].items():
        c = pareto["published"][name]
        at = pareto["score_at_published_rms"][name]
        if x["reached"]:
            how = (f"the front reaches {name}'s held-out score {c['heldout_score']:.3f} at target RMS "
                   f"{100 * x['target_rms_rel']:.2f} % (interpolated; front point {x['point']}: "
                   f"{100 * x['point_target_rms_rel']:.2f} %, score {x['point_score']:.3f})")
        else:
            how = (f"the front does not reach {name}'s held-out score {c['heldout_score']:.3f} up to target RMS "
                   f"{100 * x['at_max_rms']:.1f} % (lowest {x['best_score']:.3f})")
        short = (f" (its lowest: the front ends at {100 * front[-1]['target_rms_rel']:.1f} %)"
                 if front[-1]["target_rms_rel"] < c["target_rms_rel"] else "")
        ln.append(f"- {how}; at {name}'s own target RMS ({100 * c['target_rms_rel']:.1f} %) the front scores "
                  f"{at:.3f}{short}")
    sic = pareto["published"].get("Si(C)")
    if sic:
        ln.append(f"- exact on the seven targets the held-out score is {exact:.3f}, "
                  f"{exact - sic['heldout_score']:+.3f} from Si(C)'s {sic['heldout_score']:.3f}")
    for f in pareto["checks"]["failures"]:
        ln.append(f"- **check failed**: {f}")
    return ln


def _figure(comp: dict, path: Path, front=()) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 4))
    for name, c in comp.items():
        x = max(100 * c["target_rms_rel"], 1e-9)
        if c.get("walk_start"):
            ax.plot(x, c["heldout_score"], "o", mfc="none", color="0.5")
        elif name.startswith("cand"):
            ax.plot(x, c["heldout_score"], "o", color="C0")
            ax.annotate(name, (x, c["heldout_score"]), fontsize=7)
        else:
            ax.plot(x, c["heldout_score"], "s", color="C3")
            ax.annotate(name, (x, c["heldout_score"]), fontsize=8)
    if front:
        xs = [max(100 * p["target_rms_rel"], 1e-9) for p in front]
        ax.plot(xs, [p["heldout_score"] for p in front], "-o", ms=3, color="C2", label="trade-off front")
        if "Si(C)" in comp:
            ax.axhline(comp["Si(C)"]["heldout_score"], ls=":", color="C3", lw=1)
        ax.legend(fontsize=8)
    ax.set_xscale("symlog", linthresh=0.1)
    ax.set_xlim(left=0.0)
    ax.set_yscale("log")  # walk starts (~5), the paper's set (~2.6) and the front (0.1-0.4) on one axis
    ax.set_xlabel("RMS relative error of the seven targets (%)")
    ax.set_ylabel("held-out score (weighted RMS error)")
    ax.set_title("Targets against held-out properties (open: walk starts)")
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    atomic_savefig(fig, path, dpi=120)
    plt.close(fig)
