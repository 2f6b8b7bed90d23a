"""The tables (and inline facts) of `msdem docs`: each a function of the parsed sources (see
msdem.report.docs.SOURCES) returning markdown. Formatting only: no number is computed here that a
source does not hold, except ratios and unit changes of its own numbers."""

from __future__ import annotations

import re

from msdem.report.build import THEORY  # the estimate the scenes are compared with
from msdem.report.templates import fmt_value

PROPERTY_ROWS = (("a0", "a0 (Å)", ".4f"), ("Ec", "Ec (eV/atom)", ".4f"), ("B", "B (GPa)", ".2f"),
                 ("C_prime", "C′ (GPa)", ".2f"), ("C11", "C11 (GPa)", ".2f"), ("C12", "C12 (GPa)", ".2f"),
                 ("C44_0", "C44⁰ (GPa)", ".2f"), ("C44", "C44 (GPa)", ".2f"))


def header(*columns: str) -> list[str]:
    """A markdown table's header row and its separator."""
    return ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]


def _tol(t: dict) -> str:
    return f"± {t['abs']:g}" if "abs" in t else f"± {100 * t['rel']:g} %"


def table_baseline(src: dict) -> str:
    """Every quantity of the CI regression baseline with its tolerance."""
    b = src["baseline"]
    rows = header("quantity", "CI value", "regression tolerance")
    from msdem.report.regress import DEFAULT_TOLERANCE, tolerance_for

    for key, value in b["values"].items():
        tol = tolerance_for(key, b.get("tolerances", {})) or DEFAULT_TOLERANCE
        rows.append(f"| `{key}` | {fmt_value(value, '.6g')} | {_tol(tol)} |")
    return "\n".join(rows)


def table_properties(src: dict) -> str:
    """The paper's Table 2 set through `msdem properties`, beside Table 1 (targets, paper's calculated)."""
    props, ref = src["paper_properties"], src["reference"]
    targets, calc = ref["targets"]["values"], ref["paper_calculated"]["values"]
    rows = header("property", "msdem, paper's Table 2 set", "paper, Table 1 calculated", "Table 1 target")
    for key, label, spec in PROPERTY_ROWS:
        c = fmt_value(calc[key], "g") if key in calc else "–"
        rows.append(f"| {label} | {fmt_value(props[key], spec)} | {c} | {fmt_value(targets[key], 'g')} |")
    return "\n".join(rows)


SCENE_KEY = re.compile(r"^scenes\.([^.]+)\.(E_GPa|nu|measured_m_s|theory_m_s|linear_mesh_E_rel|linear_mesh_nu_abs"
                       r"|linear_reference_rel|stress_dev_max_GPa|rankine_hugoniot_m_s|rankine_hugoniot_rel)$")


def _pct(x: float) -> str:
    return fmt_value(100 * x, "+.3f") + " %"


def table_scenes(src: dict) -> str:
    """The DEM scenes of the baseline by name: measured, the samples against the same mesh with the linear
    law (tension: scenes.<scene>.linear_mesh_E_rel, linear_mesh_nu_abs; waves: linear_reference_rel), the
    self-consistent estimate (bounds.self_consistent for tension, scenes.<scene>.theory_m_s for waves) and
    the paper's reference."""
    values, macro = src["baseline"]["values"], src["reference"]["macroscale"]
    scenes: dict[str, dict] = {}
    for key, value in values.items():
        m = SCENE_KEY.match(key)
        if m:
            scenes.setdefault(m.group(1), {})[m.group(2)] = value
    rows = header("scene", "measured", "samples / same mesh with the linear law − 1 (ν: difference)",
                  "theory (self-consistent)", "paper reference")
    for name, v in scenes.items():
        if "stress_dev_max_GPa" in v:  # a single crystal: against its LAMMPS curve, not the polycrystal
            meas = ", ".join(filter(None, [f"E {v['E_GPa']:.2f} GPa" if "E_GPa" in v else "",
                                           f"ν {v['nu']:.4f}" if "nu" in v else ""])) or "–"
            lin, ref = "–", "–"
            theory = f"LAMMPS σ_xx(ε): max \\|Δσ\\| {fmt_value(v['stress_dev_max_GPa'], '.2e')} GPa"
        elif "rankine_hugoniot_m_s" in v:  # a single-crystal shock: against Rankine–Hugoniot
            meas = f"{v['measured_m_s']:.0f} m/s" if "measured_m_s" in v else "–"
            lin = fmt_value(v["linear_reference_rel"], "+.1e") if "linear_reference_rel" in v else "–"
            theory = f"Rankine–Hugoniot {v['rankine_hugoniot_m_s']:.0f} m/s" + (
                f" ({_pct(v['rankine_hugoniot_rel'])})" if "rankine_hugoniot_rel" in v else "")
            ref = "–"
        elif "E_GPa" in v or "nu" in v:
            meas = ", ".join(filter(None, [f"E {v['E_GPa']:.2f} GPa" if "E_GPa" in v else "",
                                           f"ν {v['nu']:.4f}" if "nu" in v else ""]))
            lin = ", ".join(filter(None, [f"E {fmt_value(v['linear_mesh_E_rel'], '+.1e')}"
                                          if "linear_mesh_E_rel" in v else "",
                                          f"ν {fmt_value(v['linear_mesh_nu_abs'], '+.1e')}"
                                          if "linear_mesh_nu_abs" in v else ""])) or "–"
            theory = (f"E {values[f'bounds.{THEORY}.E_GPa']:.2f} GPa, "
                      f"ν {values[f'bounds.{THEORY}.nu']:.4f}")
            ref = f"E {macro['polycrystal_E_GPa']['value']:g} GPa, ν {macro['polycrystal_nu']['value']:g}"
        else:
            meas = f"{v['measured_m_s']:.0f} m/s" if "measured_m_s" in v else "–"
            lin = fmt_value(v["linear_reference_rel"], "+.1e") if "linear_reference_rel" in v else "–"
            theory = f"{v['theory_m_s']:.0f} m/s" if "theory_m_s" in v else "–"
            speed = macro["sound_speed_m_s"].get(name)  # the wave scenes are named after their kind
            ref = f"{speed['value']:g} m/s" if speed else "–"
        rows.append(f"| `{name}` | {meas} | {lin} | {theory} | {ref} |")
    return "\n".join(rows)


GRAIN_ESTIMATES = (("voigt", "Voigt"), ("hs_upper", "Hashin–Shtrikman upper"),
                   ("self_consistent", "self-consistent"), ("hill", "Hill"),
                   ("hs_lower", "Hashin–Shtrikman lower"), ("reuss", "Reuss"))


def table_grains(src: dict) -> str:
    """E and ν of the grain-convergence study (benchmarks/grain_convergence.py) against elements per grain,
    mean ± standard deviation over seeds, then the estimates of the same cubic constants."""
    g = src["grain_convergence"]
    sc = g["estimates"][THEORY]["E_GPa"]
    rows = header("elements per grain", "grains (mean)", "E (GPa), mean ± sd", "E / E_self-consistent − 1",
                  "ν, mean ± sd")
    for r in g["rows"]:
        rows.append(f"| {r['elements_per_grain']:.1f} | {r['grains_mean']:.0f} | {r['E_GPa_mean']:.2f} ± "
                    f"{r['E_GPa_std']:.2f} | {_pct(r['E_rel_self_consistent'])} | {r['nu_mean']:.4f} ± "
                    f"{r['nu_std']:.4f} |")
    for key, label in GRAIN_ESTIMATES:
        e = g["estimates"][key]
        rows.append(f"| {label} | – | {e['E_GPa']:.2f} | {_pct(e['E_GPa'] / sc - 1.0)} | {e['nu']:.4f} |")
    return "\n".join(rows)


def _rate(x: float) -> str:
    mantissa, exp = f"{x:.2e}".split("e")
    return f"{mantissa}e{int(exp)} atom-steps/s"


def _meta(rec: dict) -> str:
    return (f"{rec['date']}, {rec['cpu_count']} CPUs, load average {rec['load_avg_1min_before']:.1f} before "
            f"and {rec['load_avg_1min_after']:.1f} after the run")


def table_benchmarks(src: dict) -> str:
    """Throughput benchmarks, msdem beside LAMMPS in the same run."""
    rows = header("benchmark", "msdem", "LAMMPS (same run, 1 thread)", "ratio msdem / LAMMPS", "recorded")
    r = src["bench_tersoff"]
    b = r["result"]
    rows.append(f"| `{r['command']}`: NVE, {b['atoms']} atoms, {b['steps']} steps, 1 thread | "
                f"{_rate(b['msdem_atom_steps_per_s'])} | {_rate(b['lammps_atom_steps_per_s'])} "
                f"| {b['ratio']:.2f} | {_meta(r)} |")
    r = src["bench_samples"]
    b = r["result"]
    rows.append(f"| `{r['command']}`: {b['samples']} × {b['atoms_per_sample']}-atom samples, FIRE, "
                f"{b['threads']} thread{'s' if b['threads'] != 1 else ''}, mean {b['mean_fire_steps']:.0f} FIRE steps | "
                f"{_rate(b['msdem_atom_steps_per_s'])} | {_rate(b['lammps_atom_steps_per_s'])} "
                f"| {b['ratio']:.2f} | {_meta(r)} |")
    return "\n".join(rows)


def table_fit(src: dict) -> str:
    """Fit throughput and the multistart per seed."""
    r = src["bench_fit"]
    b = r["result"]
    rate = b["loss_grad_evals_per_s_one_process"]
    rows = [f"`{r['command']}` ({_meta(r)}): loss + gradient, one process: forward mode "
            f"{rate['forward']:.0f}/s, reverse mode {rate['reverse']:.0f}/s.", "",
            *header("seed", "starts", "workers", "wall (s)", "best loss", "exact starts", "evaluations/s")]
    for run in b["runs"]:
        rows.append(f"| {run['seed']} | {b['starts']} | {b['workers']} | {run['wall_s']:.1f} | {run['best_loss']:.2e} "
                    f"| {run['exact_starts']} | {run['evaluations_per_s']:.0f} |")
    return "\n".join(rows)


def _err(group: dict | None) -> str:
    if not group:
        return "–"
    if group["refused"]:
        return "refused (" + ", ".join(group["refused"]) + ")"
    return f"{100 * group['max_error_rel']:.3f} %"


def _speed(group: dict | None) -> str:
    return f"{group['speedup']:.1f}×" if group and group["speedup"] is not None else "–"


def _ratio(v) -> str:
    return "–" if v is None else f"{v:.1f}×"


def _pct_or_dash(v) -> str:
    return "–" if v is None else f"{100 * v:.3f} %"


def _time_vs_error_modes(b: dict) -> list[str]:
    """One row per mode: largest errors against both `full` references, speed-ups, the floor ratio."""
    rows = header("mode", "small strain: max error", "finite: max error vs tight full", "vs pipeline's full",
                  "speed-up vs tight full", "vs pipeline's full", "wall / linear-law floor per element-step "
                  "(costliest finite scene)", "same, CPU time", "finite: relaxations")
    for m in b["modes"]:
        sm, fi = m.get("small"), m.get("finite") or {}
        rows.append(f"| `{m['name']}` | {_err(sm)} | {_pct_or_dash(fi.get('max_error_rel'))} "
                    f"| {_pct_or_dash(fi.get('max_error_rel_pipeline'))} | {_ratio(fi.get('speedup'))} "
                    f"| {_ratio(fi.get('speedup_vs_pipeline'))} | {_ratio(fi.get('max_floor_ratio'))} "
                    f"| {_ratio(fi.get('max_floor_ratio_cpu'))} | {fi.get('relaxations', '–')} |")
    return rows


def _time_vs_error_floor(b: dict) -> list[str]:
    """Per finite-strain scene: the floor (µs per element-step, linear law) and each mode's ratio to it."""
    finite = [n for n, sc in b["scenes"].items() if sc["finite"]]
    linear = next((m for m in b["modes"] if m["name"] == "linear"), None)
    if linear is None or not finite:
        return []
    rows = header("mode", *(f"`{n}` ({linear['scenes'][n]['elements']} elements, floor "
                            f"{linear['scenes'][n]['wall_per_element_step_us']:.1f} µs)" for n in finite))
    for m in b["modes"]:
        if m["name"] == "linear":
            continue
        rows.append(f"| `{m['name']}` | " + " | ".join(_ratio(m.get("floor_ratio", {}).get(n)) for n in finite) + " |")
    return rows


def _time_vs_error_huge(b: dict) -> list[str]:
    h = b.get("huge")
    if not h:
        return []
    rows = header("run", "elements", "macro steps", "wall (s)", "µs per element-step", "peak memory (MB)",
                  "relaxations", "front speed (m/s)")
    for name, r in h["runs"].items():
        rows.append(f"| `{name}` | {r['elements']} | {r['macro_steps']} | {r['process_wall_s']:.0f} "
                    f"| {r['wall_per_element_step_us']:.1f} | {r['peak_rss_MB']:.0f} | {r.get('relaxations', 0)} "
                    f"| {r['values'].get('speed_m_s', float('nan')):.1f} |")
    rows += ["", "Process wall and CPU time include start-up, numba's cache load and the law's set-up; "
             + ", ".join(f"`{name}`: CPU {r['cpu_s']:.0f} s" for name, r in h["runs"].items()) + "."]
    if h.get("floor_ratio") is not None:
        rows += ["", f"Per element-step over the same mesh with the linear law: {h['floor_ratio']:.1f}× in wall time"
                 + (f", {h['floor_ratio_cpu']:.1f}× in CPU time (stepping only)" if h.get("floor_ratio_cpu") else "")
                 + "."]
    return rows


def table_time_vs_error(src: dict) -> str:
    """benchmarks/time_vs_error.py: the scenes with their amplitude, then every mode's largest errors
    against `full` at the tight reference and at the pipeline's settings, its speed-ups and its cost over
    the linear-law floor, per finite-strain scene; the 10^5-element shock; the verdicts."""
    r = src["time_vs_error"]
    b = r["result"]
    ref = b["modes"][0]
    rows = [f"`{r['command']}` ({_meta(r)}); potential `{b['potential']}`; reference `{b['reference']}` at "
            f"{b['reference_fmax_eV_A']:g} eV/Å, numba warmed up before timing ({b['warm_up_s']:.0f} s).", "",
            *header("scene", "kind", "amplitude (strain)", "drive (m/s)", "finite strain", "full: wall (s)",
                    "full: relaxations")]
    for name, sc in b["scenes"].items():
        res = ref["scenes"][name]
        drive = f"{sc['amplitude']['velocity_m_s']:g}" if "velocity_m_s" in sc["amplitude"] else "–"
        rows.append(f"| `{name}` | {sc['kind']} | {sc['amplitude']['strain']:.2g} | {drive} | "
                    f"{'yes' if sc['finite'] else 'no'} | {res['wall_s']:.1f} | {res['relaxations']} |")
    floor_rows = [m for m in b["modes"] if m["name"] == "linear"]
    tries = {len(s.get("run_s_tries", [0])) for m in floor_rows for s in m["scenes"].values()}
    tries_text = " or ".join(str(t) for t in sorted(tries)) or "1"
    rows += ["", *_time_vs_error_modes(b), "", "Wall time per element-step over the linear-law floor, per "
             f"finite-strain scene (the floor: the fastest of {tries_text} runs of the same mesh with the linear law):",
             "",
             *_time_vs_error_floor(b)]
    huge = _time_vs_error_huge(b)
    if not huge and "time_vs_error_huge" in src:
        e = src["time_vs_error_huge"]
        huge = [f"`{e['command']}` ({_meta(e)}); potential `{e['result']['potential']}`, "
                f"{e['result']['threads']} numba threads:", "", *_time_vs_error_huge(e["result"])]
    if huge:
        rows += ["", "The 10⁵-element polycrystal shock at 300 m/s (each run its own process):", "", *huge]
    rows += ["", f"Verdict: {b['verdict']['statement']}."]
    for key, label in (("time_vs_error_big", "the pipeline's meshes (--big)"),
                       ("time_vs_error_si_tersoff", "LAMMPS's Si.tersoff"),
                       ("time_vs_error_selected", "the selected set")):
        if key in src:
            e = src[key]
            eb = e["result"]
            rows += ["", f"Same benchmark, {label}: `{e['command']}` ({_meta(e)}); potential `{eb['potential']}`.", "",
                     *_time_vs_error_modes(eb), "", *_time_vs_error_floor(eb), "",
                     f"Verdict: {eb['verdict']['statement']}."]
    return "\n".join(rows)


def table_default_vs_reference(src: dict) -> str:
    """Each headline number of the default scenes beside the tight full-coupling reference
    (benchmarks/default_vs_reference.py), with both scene wall times."""
    r = src["default_vs_reference"]
    b = r["result"]
    rows = [f"`{r['command']}` ({_meta(r)}):", "",
            *header("scene", "quantity", "default", "reference", "default / reference − 1", "wall default (s)",
                    "wall reference (s)")]
    for row in b["rows"]:
        rows.append(f"| `{row['scene']}` | `{row['quantity']}` | {row['default']:.6g} | {row['reference']:.6g} "
                    f"| {fmt_value(row['rel'], '+.2e')} | {row['default_wall_s']:.1f} | {row['reference_wall_s']:.1f} |")
    rows += ["", f"Largest |default / reference − 1|: {fmt_value(b['max_abs_rel'], '.2e')} (bound "
             f"{fmt_value(b['tolerance_rel'], 'g')}: {'met' if b['within'] else 'NOT met'}); scene wall time "
             f"{b['default_scene_wall_s']:.0f} s (default) against {b['reference_scene_wall_s']:.0f} s (reference)."]
    return "\n".join(rows)


def _regress_line(c: dict) -> str:
    rel = "–" if c["max_rel_deviation"] is None else (
        f"{fmt_value(c['max_rel_deviation'], '.1e')} (`{c['max_rel_deviation_key']}`)")
    frac = "–" if c["max_tolerance_fraction"] is None else (
        f"{fmt_value(c['max_tolerance_fraction'], '.2g')} (`{c['max_tolerance_fraction_key']}`)")
    verdict = "all within tolerance" if c["passed"] else "NOT within tolerance: " + ", ".join(c["not_ok"])
    return f"{c['within_tolerance']} of {c['quantities']} quantities within tolerance ({verdict}) | {rel} | {frac} |"


def table_slurm_run(src: dict) -> str:
    """tests/cluster/slurm_local.sh: the CI-sized pipeline through a one-node Slurm, its versions, jobs and
    wall time, and `msdem regress` of its summary against a local run and against the committed baseline."""
    r = src["slurm_local"]
    local = f"{r['local_wall_s']} s ({r['local_wall_s'] / 60:.0f} min)" if r["local_wall_s"] is not None else "not run (LOCAL_SUMMARY)"
    ranks = ", ".join(f"`{name}` {sc['mpi_ranks']}" for name, sc in r["scenes"].items())
    rows = [f"Run of {r['date_utc']} (commit `{r['commit'][:10]}`), {r['slurm']}, Snakemake {r['snakemake']}, "
            f"snakemake-executor-plugin-slurm {r['executor_plugin']}; one node of {r['node_cpus']} CPUs, "
            f"`MpiDefault={r['mpi_default']}`, {r['jobs_at_once']} jobs queued at once; "
            f"{'a fresh copy of the tree, one invocation' if r['fresh_copy'] else 'continued (RESUME=1)'}; "
            f"load average {' '.join(r['load_average_at_start'])} at the start and "
            f"{' '.join(r['load_average_at_end'])} at the end (the machine shared: times inflated).", "",
            f"- Slurm jobs submitted: {r['jobs_submitted']}; the Slurm run's wall time "
            f"{r['slurm_wall_s']} s ({r['slurm_wall_s'] / 60:.0f} min); the local run's (`--cores 2`) {local}.",
            f"- DEM scenes: `{r['dem_launcher']} ...`; MPI ranks per scene: {ranks}.", "",
            *header("Slurm run's summary against", "regression result", "largest relative deviation",
                    "largest deviation / tolerance"),
            f"| the local run (committed tolerances) | {_regress_line(r['vs_local'])}",
            f"| tests/regression/baseline.json | {_regress_line(r['vs_baseline'])}"]
    return "\n".join(rows)


def table_halo_scaling(src: dict) -> str:
    """benchmarks/scaling.py --halo-only: bytes and seconds in communication per step and rank of the
    halo path beside the allreduce path at two mesh sizes, strong and weak scaling, and the model's
    communication share at every projected point (from the measured inputs, not a measurement)."""
    r = src["scaling_halo"]
    rows = [f"Measured on {r['cpu_count']} cores, load average {r['load_avg_1min']:.0f} (1 min) during the run, "
            f"{r['steps']} macro steps per case: {r['note']}.", "",
            *header("cells", "elements", "ranks", "exchange", "bytes/step/rank", "halo s/step", "reductions s/step")]
    for c in r["bytes_vs_mesh"]:
        sent = max(c["halo_bytes_per_step_per_rank"]) if c["exchange"] == "halo" else c["reduced_bytes_per_step_per_rank"]
        rows.append(f"| {'×'.join(map(str, c['cells']))} | {c['elements']} | {c['ranks']} | {c['exchange']} | "
                    f"{sent:.0f} | {c['halo_s_per_step']:.3g} | {c['reduce_s_per_step']:.3g} |")
    rows += ["", *header("scaling", "ranks", "elements", "s/step")]
    for kind in ("strong", "weak"):
        rows += [f"| {kind} | {c['ranks']} | {c['elements']} | {c['s_per_step']:.3g} |" for c in r[kind]]
    fit = r["p2p_fit"]
    rows += ["", f"Point-to-point here: latency {1e3 * fit['latency_s']:.2g} ms, bandwidth {fit['bandwidth_B_s'] / 1e9:.2g} GB/s; "
             f"samples {1e3 * r['sample_element_step_s']:.3g} ms per element-step, DEM bookkeeping "
             f"{1e6 * r['bookkeeping']['element_s']:.3g} µs per element-step.", "",
             *header("projection (model): network", "elements/rank", "ranks", "halo comm share",
                     "allreduce comm share")]
    for net, pts in r["projection"].items():
        for q in pts:
            rows.append(f"| {net.replace('_', ' ')} | {q['elements_per_rank']:.0e} | {q['ranks']:.0e} | "
                        f"{100 * q['comm_share']:.3g} % | {100 * q['allreduce_comm_share']:.3g} % |")
    a = r["assumed_network"]
    rows += ["", f"Assumed network: {a['latency_us']:g} µs latency, {a['bandwidth_GB_s']:g} GB/s; this machine's: the "
             "point-to-point fit above. GPU per-element time: "
             f"{'not measured' if r['gpu_element_step_s'] is None else format(r['gpu_element_step_s'], '.3g') + ' s'}."]
    return "\n".join(rows)


def table_pipeline_time(src: dict) -> str:
    """benchmarks/pipeline_time.py: `snakemake --cores N all` on fresh clones of each commit, one after
    the other in one run, with the milestones from Snakemake's log (seconds from the first job)."""
    return _pipeline_rows(src["pipeline_time"])


def table_pipeline_time_cold(src: dict) -> str:
    """The same with `--cold`: each commit's run with an empty JAX cache of its own (a fresh machine)."""
    return _pipeline_rows(src["pipeline_time_cold"])


def _pipeline_rows(r: dict) -> str:
    rows = header("commit", "`all` wall (s)", "fit done (s)", "best.tersoff (s)", "the paper's six scenes done (s)",
                  "last job (s)", "JAX cache entries before")
    for run in r["result"]["runs"]:
        m = run["milestones_s"]
        cell = lambda v: "–" if v is None else f"{v:.0f}"  # noqa: E731
        rows.append(f"| `{run['commit'][:7]}` {run['subject'][:48]}… | {run['wall_s']:.0f} | {cell(m['fit'])} "
                    f"| {cell(m['best_tersoff'])} | {cell(m['paper_scenes'])} | {cell(m['all'])} "
                    f"| {run['jax_cache_entries_before']} |")
    return "\n".join(rows)



def table_dft_nonlinear(src: dict) -> str:
    """The PySCF nonlinear record (config/reference/silicon_nonlinear_pyscf.json, `msdem nonlinear-references`):
    each second- and third-order constant with its step and k changes beside experiment, B′, the uniaxial
    curves it holds (main and check mesh) and its cost; what the record has not reached is named."""
    r, e = src["dft_nonlinear"], src["nonlinear_experiment"]
    n = r["settings"]["kmesh"][0]
    toec = r.get("toec", {})
    fine = r["settings"].get("kmesh_fine", [None])[0]
    tn = r["settings"].get("toec_kmesh", [n])[0]  # the constants' own meshes, where they differ from the curves'
    tf = r["settings"].get("toec_kmesh_fine", [fine])[0]
    cols = ["constant (GPa)", f"DFT {tn}³", "step change h2 − h1"]
    if "k_change_GPa" in toec:
        cols.append(f"k change {tn}³ − {tn - 2}³")
    if "k_change_fine_GPa" in toec:
        cols.append(f"k change {tf}³ − {tn}³")
    cols.append("experiment (room temperature)")
    rows = header(*cols)
    vals = {**toec.get("second_order_GPa", {}), **toec.get("values_GPa", {})}
    for k in ("C11", "C12", "C44", "C111", "C112", "C123", "C144", "C155", "C456"):
        if k not in vals:
            continue
        cells = [k, f"{vals[k]:.1f}", f"{toec['step_change_GPa'][k]:+.1f}" if "step_change_GPa" in toec else "–"]
        cells += [f"{toec[c][k]:+.1f}" for c in ("k_change_GPa", "k_change_fine_GPa") if c in toec]
        exp = e["constants_GPa"].get(k, e.get("C11_GPa") if k == "C11" else None)
        cells.append("–" if exp is None else f"{exp:.0f}")
        rows.append("| " + " | ".join(cells) + " |")
    out = ["\n".join(rows)]
    if "B_prime" in r:
        b = r["B_prime"]
        out.append(f"B′: {b['energy_fit']:.2f} from E(V) (Birch–Murnaghan, the targets' fit), {b['pressure_fit']:.2f} "
                   f"from P(V), {b['identity_from_toec']:.2f} from the constants' identity; k change "
                   f"{b['k_change']['energy_fit']:+.3f} (tolerance {r['settings']['k_tol_B_prime']:g}); experiment "
                   f"{e['B_prime']:g}.")
    for d in ("100", "111", "110"):
        c = r.get(f"uniaxial_{d}")
        if c is None:
            continue
        chk = dict(zip(c["check"]["strain"], c["check"]["sigma_nn_GPa"]))
        rows = header("ε", *(f"{x:+.3f}" for x in c["main"]["strain"]))
        rows.append(f"| σ_nn {n}³ (GPa) | " + " | ".join(f"{v:.3f}" for v in c["main"]["sigma_nn_GPa"]) + " |")
        if "entropy_kB" in c["main"]:  # smeared occupations: where S jumps by orders of magnitude the gap has closed
            rows.append(f"| S {n}³ (k_B per cell) | " + " | ".join(f"{v:.1e}" for v in c["main"]["entropy_kB"]) + " |")
        rows.append(f"| σ_nn {n - 2}³ (GPa) | " + " | ".join(f"{chk[x]:.3f}" if x in chk else "–"
                                                          for x in c["main"]["strain"]) + " |")
        if "fine" in c:
            fin = dict(zip(c["fine"]["strain"], c["fine"]["sigma_nn_GPa"]))
            rows.append(f"| σ_nn {fine}³ (GPa) | " + " | ".join(f"{fin[x]:.3f}" if x in fin else "–"
                                                              for x in c["main"]["strain"]) + " |")
        dk = c.get("k_change_fine_GPa", c["k_change_GPa"])
        against = f"{fine}³ − {n}³" if "k_change_fine_GPa" in c else f"{n}³ − {n - 2}³"
        out.append(f"Uniaxial strain along [{d}] (F = I + ε n⊗n, Cauchy σ_nn):\n\n" + "\n".join(rows) + "\n\n"
                   + f"k change {against}: " + ", ".join(f"{v:+.3f} GPa at ε = {k}" for k, v in dk.items())
                   + f" (tolerance {r['settings']['k_tol_curve_GPa']:g} GPa)."
                   + (f" Against the record's constants to third order (|ε| ≤ {ac['max_strain']:g}): "
                      + ", ".join(f"{v['difference_GPa']:+.3f} GPa at ε = {k}" for k, v in ac["points"].items())
                      + f" ({'within' if ac['ok'] else 'beyond'} {ac['tol_GPa']:g} GPa)."
                      if (ac := c.get("against_constants")) else ""))
    flags = ", ".join(f"{k[5:]} {'passes' if v else 'fails'}" for k, v in r.items() if k.startswith("k_ok_"))
    cost = r["cost"]
    missing = [*r["left"], *(f"uniaxial_{d}" for d in ("100", "111", "110")
                             if f"uniaxial_{d}" not in r and f"uniaxial_{d}" not in r["left"]),
               *(() if "eos" in r or "eos" in r["left"] else ("eos",))]
    out.append(f"k-checks: {flags}. Not yet computed: {', '.join(missing) or 'nothing'}. Cost: {cost['scf_used']} SCFs "
               f"with their analytic stress, {cost['scf_used_cpu_s'] / 3600:.2f} CPU hours (one core), from the SCF cache.")
    return "\n\n".join(out)


def table_thermal_seeds(src: dict) -> str:
    """benchmarks/thermal_scene.py --seeds: the thermal tension and its 0 K twin once per seed (grain orientations
    and the samples' streams), E and ν against the same mesh's linear law and the self-consistent estimate from
    the samples' own constants; z the difference over the stated error (combined with the estimate's)."""
    import math

    seeds = src["thermal_scene_seeds"]["result"]["seeds"]
    rows = header("seed", "E 0 K (GPa)", "T (K)", "E (GPa)", "same mesh, own C", "(E − same mesh)/error",
                  "self-consistent", "z", "ν", "ν same mesh", "ν self-consistent", "(ν − same mesh)/error")
    for seed, run in seeds.items():
        cold = run["rows"].get("tension_poly6_0K")
        for name, r in run["rows"].items():
            if r["temperature_K"] == 0:
                continue
            zm = (r["E_GPa"] - r["linear_mesh_E_GPa"]) / r["E_error_GPa"]
            zn = (r["nu"] - r["linear_mesh_nu"]) / r["nu_error"]
            z = (r["E_GPa"] - r["sc_E_GPa"]) / math.hypot(r["E_error_GPa"], r["sc_E_error_GPa"])
            rows.append(f"| {seed} | {cold['E_GPa']:.2f} | {r['temperature_K']:g} | {r['E_GPa']:.2f} ± "
                        f"{r['E_error_GPa']:.2f} | {r['linear_mesh_E_GPa']:.2f} | {zm:+.2f} | {r['sc_E_GPa']:.2f} ± "
                        f"{r['sc_E_error_GPa']:.2f} | {z:+.2f} | {r['nu']:.4f} ± {r['nu_error']:.4f} | "
                        f"{r['linear_mesh_nu']:.4f} | {r['sc_nu']:.4f} | {zn:+.2f} |")
        for name, why in run["refused"].items():
            rows.append(f"| {seed} | – | – | refused: {why} | | | | | | | | |")
    return "\n".join(rows)


TABLES = {"dft_nonlinear": table_dft_nonlinear, "thermal_seeds": table_thermal_seeds, "baseline": table_baseline, "default_vs_reference": table_default_vs_reference,
          "properties": table_properties, "scenes": table_scenes,
          "grains": table_grains, "benchmarks": table_benchmarks, "fit": table_fit,
          "time_vs_error": table_time_vs_error, "slurm_run": table_slurm_run,
          "halo_scaling": table_halo_scaling, "pipeline_time": table_pipeline_time,
          "pipeline_time_cold": table_pipeline_time_cold}


def fact_polytype_core_hours(src: dict) -> str:
    """The core-hours the polytype references rest on from an empty cache (their record's SCF seconds;
    one single-threaded process per SCF)."""
    return f"{src['polytypes']['scf_used_s'] / 3600:.1f}"


def fact_dft_toec_k_check(src: dict) -> str:
    """The state of the PySCF record's k-check of its third-order constants, in words: the deciding change
    (the finer mesh against the constants' own where the record has it, else the constants' mesh against its
    check mesh, an upper estimate), the constants beyond the tolerance, and the finer mesh's check where it is
    still to come."""
    r = src["dft_nonlinear"]
    st, toec = r["settings"], r["toec"]
    tn = st.get("toec_kmesh", st["kmesh"])[0]
    tf = st.get("toec_kmesh_fine", st.get("kmesh_fine", [None]))[0]
    tol = st["k_tol_GPa"]
    fine = "k_change_fine_GPa" in toec
    dk = toec["k_change_fine_GPa" if fine else "k_change_GPa"]
    against = f"from {tn}³ to {tf}³" if fine else f"from {tn - 2}³ to {tn}³"
    bad = {k: v for k, v in dk.items() if abs(v) > tol}
    worst = max(dk, key=lambda k: abs(dk[k]))
    words = (f"its constants come from the {tn}³ mesh; {against} " +
             (", ".join(f"{k} moves by {fmt_value(v, '+.1f')} GPa" for k, v in bad.items()) + f" (tolerance {tol:g}; the other "
              "constants pass)" if bad else f"every constant moves by at most {abs(dk[worst]):.1f} GPa ({worst}; "
              f"tolerance {tol:g}): the k-check passes"))
    if not fine and tf:
        words += f"; the {tf}³ check, which decides, is not yet computed"
    return words


FACTS = {"polytype_core_hours": fact_polytype_core_hours, "dft_toec_k_check": fact_dft_toec_k_check}
