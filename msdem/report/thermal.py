"""report.md's section on thermal samples (issue 31): E(T) and ν(T) of the polycrystal tension scenes with
thermal samples beside the 0 K scene of the same mesh and grains, each against the self-consistent estimate
of the samples' own constants at that T (with its statistical error) and the same mesh's linear law from them.

A thermal scene's summary carries `thermal` (msdem/scenes/run.py: a(T), the noise check, the samples' own
isothermal C11, C12, C44 at T and what follows from them); its 0 K twin is a tension scene of the same cells,
size and seed with static samples, whose own constants are the potential's relaxed ones (its `bounds`).
"""

from __future__ import annotations

import math

# The temperatures issue 31 asks E(T), nu(T) at; one the run has no row for is named in the section, not dropped
EXPECTED_TEMPERATURES_K = (0.0, 300.0, 900.0)
MISSING_HOW = ("the default config/config.yaml runs them all (tension_poly6_0K, tension_poly6_300K, "
               "tension_poly6_900K): a polycrystal tension scene with temperature_K: T and sample_cells: 2, and its "
               "0 K twin of the same cells, size and seed")


def is_thermal(s: dict) -> bool:
    """A scene summary of thermal samples (dem.sample.temperature_K > 0 for it)."""
    return "thermal" in s


def _twin_key(s: dict) -> tuple:
    return (s.get("elements"), s.get("seed"), s.get("scene_potential", "selected"))


def stated_error(s: dict) -> float:
    """A thermal tension's stated error of E (GPa): the larger of the propagated stress noise and the sweep fit's
    residual error."""
    return max(s.get("E_error_GPa", 0.0), s.get("E_fit_error_GPa", 0.0))


def thermal_rows(scenes: dict) -> dict:
    """{scene: row} of the thermal tension scenes and their 0 K twins (same elements and seed), by temperature."""
    thermal = {n: s for n, s in scenes.items() if is_thermal(s) and s["kind"] == "tension" and "E_GPa" in s}
    if not thermal:
        return {}
    keys = {_twin_key(s) for s in thermal.values()}
    rows = {}
    for n, s in scenes.items():
        if s["kind"] != "tension" or "orientation" in s or "E_GPa" not in s:
            continue
        if n in thermal:
            th = s["thermal"]
            sc, lin = th.get("self_consistent"), th.get("linear_mesh")
            err = stated_error(s)
            row = {"temperature_K": th["temperature_K"], "atoms": th["atoms"], "a_A": th["a_T_A"],
                   "a_error_A": th["a_T_error_A"], "E_GPa": s["E_GPa"], "E_error_GPa": err, "nu": s["nu"],
                   "nu_error": s.get("nu_error"), "noise_to_signal": th["noise_to_signal"],
                   "mean_temperature_K": th["mean_temperature_K"], "wall_s": s["wall_s"]}
            if sc is not None:
                grains = th.get("grain_sampling") or {"E_std_GPa": 0.0, "nu_std": 0.0}
                row.update({"constants_GPa": th["constants_GPa"], "constants_error_GPa": th["constants_error_GPa"],
                            "sc_E_GPa": sc["E_GPa"], "sc_E_error_GPa": sc["E_error_GPa"], "sc_nu": sc["nu"],
                            "sc_nu_error": sc["nu_error"], "linear_mesh_E_GPa": lin["E_GPa"],
                            "linear_mesh_nu": lin["nu"], "grain_E_std_GPa": grains["E_std_GPa"],
                            "grain_nu_std": grains["nu_std"], "grain_E_mean_GPa": grains.get("E_mean_GPa"),
                            "grain_nu_mean": grains.get("nu_mean"),
                            "z_sc": (s["E_GPa"] - sc["E_GPa"]) / math.hypot(err, sc["E_error_GPa"], grains["E_std_GPa"])})
                if s.get("nu_error"):
                    row["z_sc_nu"] = (s["nu"] - sc["nu"]) / math.hypot(s["nu_error"], sc["nu_error"], grains["nu_std"])
            rows[n] = row
        elif not is_thermal(s) and _twin_key(s) in keys:
            sc = s["bounds"]["self_consistent"]
            rows[n] = {"temperature_K": 0.0, "atoms": 8 * s["sample"]["cells"] ** 3, "a_A": s["a0_A"], "a_error_A": 0.0,
                       "E_GPa": s["E_GPa"], "E_error_GPa": None, "nu": s["nu"], "nu_error": None,
                       "sc_E_GPa": sc["E_GPa"], "sc_E_error_GPa": 0.0, "sc_nu": sc["nu"], "sc_nu_error": 0.0,
                       "linear_mesh_E_GPa": s["linear_mesh"]["E_GPa"], "linear_mesh_nu": s["linear_mesh"]["nu"],
                       "wall_s": s["wall_s"]}
    return dict(sorted(rows.items(), key=lambda kv: kv[1]["temperature_K"]))


def missing_temperatures(rows: dict) -> list[float]:
    """EXPECTED_TEMPERATURES_K that no row of `thermal_rows` is at."""
    have = {r["temperature_K"] for r in rows.values()}
    return [t for t in EXPECTED_TEMPERATURES_K if t not in have]


def _pm(value, error, fmt) -> str:
    return f"{value:{fmt}}" if error is None else f"{value:{fmt}} ± {error:{fmt}}"


def thermal_section(scenes: dict, not_held: dict | None = None) -> tuple[dict, str]:
    """(summary.json's `thermal` block, the report's markdown) of `thermal_rows`; empty when there is none.
    `not_held`: the summaries of thermal scenes whose samples' crystal did not hold at their T (msdem.scenes.run),
    named with their reason."""
    rows = thermal_rows(scenes)
    not_held = not_held or {}
    if not any(r["temperature_K"] > 0 for r in rows.values()) and not not_held:
        return {}, ""
    ln = ["", "## Thermal samples: E(T) and ν(T)", "",
          "Polycrystal tension with thermal samples (msdem/sample/thermal_backend.py: BAOAB Langevin MD of each "
          "element's sample at the zero-stress lattice parameter a(T), one MD window per macro step, the time-"
          "averaged eq. 9 stress with its kinetic term, the microstate carried over) beside the same mesh and "
          "grains at 0 K. Each against the self-consistent estimate of the samples' own constants at that T "
          "(isothermal C11, C12, C44 of the same samples from ±strain central differences, "
          "msdem/sample/thermal_constants.py; at 0 K the relaxed constants) and the same mesh's linear law from "
          "them. The errors are statistical (1σ): the scene's E error is the larger of the stress noise "
          "propagated to the fit and the fit's residual error. A finite random polycrystal is one draw of its "
          "grains' orientations: 'grain sampling' is the mean ± spread of the same mesh's linear law with C(T) over "
          "other draws (the spread: its error against the self-consistent estimate of an infinite one; the mean's "
          "offset from that estimate: the mesh's own bias, one element per grain). z = (E − E_sc) / "
          "the three combined (the samples' own error alone shows against the same mesh's linear law).", "",
          "| T (K) | scene | atoms | a(T) (Å) | E (GPa) | E same mesh, C(T) | E self-consistent, C(T) | "
          "grain sampling (E, ν) | z | ν | ν same mesh | ν self-consistent | z (ν) | C11, C12, C44 at T (GPa) | "
          "noise/signal | wall (s) |",
          "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for n, r in rows.items():
        consts = ("0 K relaxed" if r["temperature_K"] == 0 else
                  ", ".join(_pm(r["constants_GPa"][k], r["constants_error_GPa"][k], ".1f") for k in ("C11", "C12", "C44"))
                  if "constants_GPa" in r else "not measured")
        z = f"{r['z_sc']:+.2f}" if "z_sc" in r else "–"
        z_nu = f"{r['z_sc_nu']:+.2f}" if "z_sc_nu" in r else "–"
        grains = (f"{r['grain_E_mean_GPa']:.2f} ± {r['grain_E_std_GPa']:.2f}, {r['grain_nu_mean']:.4f} ± "
                  f"{r['grain_nu_std']:.4f}" if r.get("grain_E_std_GPa") else "–")
        sc_e = _pm(r["sc_E_GPa"], r["sc_E_error_GPa"] or None, ".2f") if "sc_E_GPa" in r else "–"
        sc_nu = _pm(r["sc_nu"], r["sc_nu_error"] or None, ".4f") if "sc_nu" in r else "–"
        lin_e = f"{r['linear_mesh_E_GPa']:.2f}" if "linear_mesh_E_GPa" in r else "–"
        lin_nu = f"{r['linear_mesh_nu']:.4f}" if "linear_mesh_nu" in r else "–"
        a = _pm(r["a_A"], r["a_error_A"] or None, ".5f")
        ns = f"{r['noise_to_signal']:.3f}" if "noise_to_signal" in r else "–"
        ln.append(f"| {r['temperature_K']:g} | `{n}` | {r['atoms']} | {a} | {_pm(r['E_GPa'], r['E_error_GPa'], '.2f')} "
                  f"| {lin_e} | {sc_e} | {grains} | {z} | {_pm(r['nu'], r['nu_error'], '.4f')} | {lin_nu} | {sc_nu} "
                  f"| {z_nu} | {consts} | {ns} | {r['wall_s']:.1f} |")
    for n, s in not_held.items():
        nh = s["not_held"]
        ln += ["", f"**Not held at {nh['temperature_K']:g} K** (`{n}`, {nh['atoms']}-atom samples): the potential's "
               f"crystal has no zero-stress lattice parameter there, so the scene did not run: {nh['reason']}"]
    held_t = {s["not_held"]["temperature_K"] for s in not_held.values()}
    missing = [t for t in missing_temperatures(rows) if t not in held_t]
    if missing:
        ln += ["", f"**No row at {', '.join(f'{t:g}' for t in missing)} K**: this run has no polycrystal tension "
               f"scene there beside its 0 K twin ({MISSING_HOW})."]
    ln += ["", "The thermostatted samples under quasi-static tension give isothermal moduli, which is what "
           "quasi-static tension measures. A wave scene of thermal samples is thermostatted too, so its samples' "
           "stress is isothermal where an undamped crystal's wave is adiabatic: the adiabatic bulk modulus exceeds "
           "the isothermal one by T α_V² B_T² / c_V (α_V the volume expansion coefficient, c_V the heat capacity "
           "per volume), and the shear constants C44 and C′ are the same in both."]
    return rows, "\n".join(ln) + "\n"
