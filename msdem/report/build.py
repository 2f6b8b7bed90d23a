"""The comparison report: results/report/{report.md, summary.json, figures}.

Every number comes from this run's files: targets.json, fit.json, `msdem properties` of the
potential used, the DEM scene summaries (their bounds and theoretical wave speeds, as the scenes
computed them) and their netCDF series, the given rule benchmark TSVs. Optional parts (stability screen,
numerics, time against error) are read only when their file is given.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np

from msdem.config import load_json, load_yaml
from msdem.errors import InputError
from msdem.io_utils import atomic_copy, atomic_savefig, atomic_write_json, atomic_write_text
from msdem.report import fields
from msdem.report import finite_strain as fs
from msdem.report import polycrystal_finite as pf
from msdem.report.fit_transfer import fit_transfer_section
from msdem.scenes.netcdf import open_scene_nc
from msdem.scenes.spec import is_finite_amplitude
from msdem.report.waves import exact_wave_section
from msdem.report.poly_shock import poly_shock_row, poly_shock_section
from msdem.units import NM_PER_M, NS_PER_S

PROPS = ("Ec", "B", "C_prime", "C11", "C12", "C44_0", "C44")
PROP_UNITS = {"Ec": "eV/atom", "B": "GPa", "C_prime": "GPa", "C11": "GPa", "C12": "GPa", "C44_0": "GPa", "C44": "GPa"}
PARAMS = ("A", "B", "lam1", "lam2", "lam3", "beta", "n", "gamma", "c", "d", "costheta0", "R", "D")


def _load(path):
    return load_json(path)


def _fig_tension(scenes: dict, sc: dict, outdir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []
    fig1, ax1 = plt.subplots(figsize=(5.5, 4))
    fig2, ax2 = plt.subplots(figsize=(5.5, 4))
    for name, (summary, nc) in scenes.items():
        ds = open_scene_nc(nc, require=("strain", "stress_xx", "volume_change"))
        eps = ds["strain"].values
        ax1.plot(eps * 100, ds["stress_xx"].values, "o-", label=f"{name} ({summary['elements']} el.)")
        ax2.plot(eps * 100, ds["volume_change"].values * 100, "o-", label=f"{name}")
        ds.close()
    strains = np.concatenate([_load_strain(nc) for _, nc in scenes.values()])
    eps = np.linspace(strains.min(), strains.max(), 10)
    ax1.plot(eps * 100, sc["E_GPa"] * eps, "k--", label=f"linear, self-consistent E = {sc['E_GPa']:.1f} GPa")
    ax2.plot(eps * 100, (1 - 2 * sc["nu"]) * eps * 100, "k--", label=f"linear, self-consistent ν = {sc['nu']:.3f}")
    ax1.set_xlabel("strain (%)")
    ax1.set_ylabel("⟨σ_xx⟩ (GPa)")
    ax1.set_title("Stress–strain (cf. Fig. 3)")
    ax2.set_xlabel("strain (%)")
    ax2.set_ylabel("ΔV/V0 (%)")
    ax2.set_title("Volume–strain (cf. Fig. 4)")
    for fig, ax, fname in ((fig1, ax1, "stress_strain.png"), (fig2, ax2, "volume_strain.png")):
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        fig.tight_layout()
        atomic_savefig(fig, outdir / fname, dpi=120)
        plt.close(fig)
        names.append(fname)
    return names


def _load_strain(nc):
    with open_scene_nc(nc, require=("strain",)) as ds:
        return ds["strain"].values


def _fig_wave(name: str, summary: dict, nc, reference: float, outdir: Path, labels=None) -> str:
    """wave_<name>.png: the node velocities against x at the snapshots with the fronts of the reference
    and theory speeds; `labels` (reference label, theory label, theory speed) in place of the polycrystal's."""
    ref_label, theory_label, theory_speed = labels or ("reference", "theory", summary["theory_m_s"][summary["kind"]])
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    ds = open_scene_nc(nc)
    n = ds.sizes.get("frame_time", 0)
    fig, axes = plt.subplots(1, max(n, 1), figsize=(5 * max(n, 1), 3.5), squeeze=False)
    x = ds["node_x"].values * NM_PER_M if n else None
    t_first = summary["arrival_s"][0] - summary["probe_x_m"][0] / summary["measured_m_s"]
    for k in range(n):
        ax = axes[0, k]
        t = float(ds["frame_time"].values[k])
        ax.plot(x, ds["frame_velocity"].values[k], ".", ms=2, alpha=0.5)
        ax.axvline((t - t_first) * reference * NM_PER_M, color="r", label=f"{ref_label} {reference:.0f} m/s")
        ax.axvline((t - t_first) * theory_speed * NM_PER_M, color="k", ls="--",
                   label=f"{theory_label} {theory_speed:.0f} m/s")
        ax.set_xlabel("x (nm)")
        ax.set_ylabel("velocity (m/s)")
        ax.set_title(f"{name}: t = {t * NS_PER_S:.3f} ns")
        ax.legend(fontsize=7)
    ds.close()
    fig.tight_layout()
    fname = f"wave_{name}.png"
    atomic_savefig(fig, outdir / fname, dpi=110)
    plt.close(fig)
    return fname


def _rule_times(tsv_files) -> dict:
    """{rule benchmark name: wall s} from the given `benchmark:` TSV files of Snakemake."""
    out = {}
    for tsv in sorted(Path(t) for t in tsv_files):
        with open(tsv) as fh:
            rows = list(csv.DictReader(fh, delimiter="\t"))
        if rows:
            out[tsv.stem] = float(rows[-1]["s"])
    return out


def sample_size_reason(sample: dict) -> str:
    """Why a scene's samples have the size they have (n = dem.sample.cells, 8 n³ atoms)."""
    n, perturb = int(sample["cells"]), float(sample.get("perturb_A", 0.0))
    if n == 1 and perturb == 0.0:
        return ("unperturbed samples at 0 K under each element's homogeneous D keep the lattice periodicity, so "
                "n = 1 gives the stresses of any n ≥ 2 at 1/8 of n = 2's cost (docs/performance.md: the default "
                "against config/reference_run.yaml)")
    if n == 1:
        return (f"perturb_A = {perturb:g} Å cannot break the periodicity of a one-cell sample: n = 1 sees no "
                "Cauchy–Born instability (use n ≥ 2 for that)")
    if perturb == 0.0:
        return (f"n = {n} without a perturbation stays on the homogeneous branch: the same stresses as n = 1 "
                "at 8·n³ atoms (a reference or a test of that equality)")
    return (f"n = {n} with perturb_A = {perturb:g} Å: the samples can leave the homogeneous branch, so "
            "Cauchy–Born instabilities are resolved and counted")


def samples_section(scenes: dict) -> str:
    """report.md: each scene's sample size, relaxation settings and the sample-level flags, with the reason
    for the size."""
    ln = ["", "## Atomic samples", "",
          "| scene | n (atoms) | fmax (eV/Å) | fmax_rel | perturb_A (Å) | coupling | Cauchy–Born instabilities "
          "| cutoff-zone elements | why this n |", "|---|---|---|---|---|---|---|---|---|"]
    for name, s in scenes.items():
        if "sample" not in s:  # a summary written before the scenes recorded their sample settings
            ln.append(f"| `{name}` | not recorded | | | | | | | |")
            continue
        smp, mode = s["sample"], s["coupling"]["mode"]
        rel = "–" if smp.get("fmax_rel") is None else f"{smp['fmax_rel']:g}"
        ln.append(f"| `{name}` | {smp['cells']} ({8 * smp['cells'] ** 3}) | {smp['fmax_eV_A']:g} | {rel} "
                  f"| {smp.get('perturb_A', 0.0):g} | {mode} | {s.get('cauchy_born_instabilities', '–')} "
                  f"| {s.get('cutoff_zone_elements', '–')} | {sample_size_reason(smp)} |")
    from msdem.sample.cauchy_born import report_line

    checks = [f"- `{name}`: {line}" for name, s in scenes.items() if (line := report_line(s))]
    if checks:  # the phonons of the states the elements visited, whatever n is (issue 30)
        ln += ["", "Lattice-dynamical (Cauchy–Born) check of the states the elements visited "
               "(msdem/sample/cauchy_born.py; dem.sample.cauchy_born):", "", *checks]
    return "\n".join(ln) + "\n"


def _wave_figures(n, s, nc, result, finite_row, reference_m_s, outdir) -> list[str]:
    """A wave scene's figures: a single-crystal shock's own (finite_row) or the speed against
    `reference_m_s`, then the velocity on the body at the snapshots (Figs 5–7)."""
    if finite_row is not None:  # a single-crystal shock: its own speeds, not the polycrystal's
        out = [fs.fig_shock(n, result, finite_row, outdir)[0],
               _fig_wave(n, s, nc, result["rankine_hugoniot_m_s"], outdir,
                         ("Rankine–Hugoniot", "small strain", result["linear_m_s"]))]
    else:
        out = [_fig_wave(n, s, nc, reference_m_s, outdir)]
    field = fields.fig_field(n, s, nc, outdir)
    return out + ([field] if field else [])


def _figure_pool(workers: int):
    """Processes for figures: forked where the platform can and no thread pool of JAX's is running in this
    process (`msdem report` imports no JAX; a caller that did, a test session, spawns), else spawned."""
    import multiprocessing as mp
    import sys
    from concurrent.futures import ProcessPoolExecutor

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot  # noqa: F401  - imported before the fork

    fork = "fork" in mp.get_all_start_methods() and "jax" not in sys.modules
    return ProcessPoolExecutor(workers, mp_context=mp.get_context("fork" if fork else "spawn"))


def build_report(targets_path, fit_path, properties_path, reference_path, scene_dirs, outdir,
                 rule_times=(), convergence_png=None, stability_md=None,
                 numerics_json=None, time_vs_error_json=None, fit_extras_path=None,
                 pareto_json=None, workers: int = 1) -> dict:
    """report.md, report_page.html, summary.json and the figures in `outdir`; `workers` > 1: the waves'
    figures drawn in workers − 1 processes beside this one (the same files)."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    targets = _load(targets_path)["values"]
    fit = _load(fit_path)
    if fit_extras_path:  # `msdem fit-extras`: the Fig. 2 and held-out comparisons, read as fit.json's keys
        fit.update(_load(fit_extras_path))
    props = _load(properties_path)
    ref = load_yaml(reference_path, "reference file")
    macro = ref["macroscale"]
    paper_calc = ref["paper_calculated"]["values"]
    scenes = {}
    for d in scene_dirs:
        s = _load(Path(d) / "summary.json")
        if not (isinstance(s, dict) and isinstance(s.get("scene"), str)):
            raise InputError(f"{Path(d) / 'summary.json'}: not a scene summary (expected an object with a 'scene' name)")
        scenes[s["scene"]] = (s, Path(d) / f"{s['scene']}.nc")
    if not scenes:
        raise InputError("--scenes: no scene folder given (the report's macroscale part needs at least one)")
    # thermal scenes whose samples' crystal did not hold at their T: named in the thermal section, nothing to plot
    not_held = {n: s for n, (s, _) in scenes.items() if "not_held" in s}
    scenes = {n: v for n, v in scenes.items() if n not in not_held}
    if not scenes:
        raise InputError(f"--scenes: every scene's crystal failed to hold ({', '.join(not_held)}): nothing to report")
    # the scenes share the potential (its bounds and wave speeds), but for those that name the paper's set
    own = [s for s, _ in scenes.values() if s.get("scene_potential", "selected") == "selected" and "thermal" not in s] or [
        next(iter(scenes.values()))[0]]
    first = own[0]
    for name, (s, _) in scenes.items():
        if s.get("scene_potential", "selected") != first.get("scene_potential", "selected"):
            continue
        if "thermal" in s:  # its wave speeds use the density at a(T): its own section (msdem/report/thermal.py)
            continue
        if s["bounds"] != first["bounds"] or s["theory_bounds_m_s"] != first["theory_bounds_m_s"]:
            raise InputError(f"{name}: its bounds differ from {first['scene']}'s (scenes of different potentials)")
    bounds, theory, density = first["bounds"], first["theory_bounds_m_s"], first["density_kg_m3"]
    hill = bounds["hill"]
    results = {}  # by scene name: a scene kind may appear several times
    finite = {}  # single-crystal finite-strain scenes (msdem/report/finite_strain.py): name -> plotted series
    for n, (s, nc) in scenes.items():
        row = {"kind": s["kind"], "elements": s["elements"], "wall_s": s["wall_s"]}
        if fs.is_crystal_tension(s) or fs.is_shock(s):
            row, finite[n] = (fs.crystal_tension_row if s["kind"] == "tension" else fs.shock_row)(s, nc.parent)
        elif s["kind"] == "tension":
            row.update({k: s[k] for k in ("E_GPa", "nu", "lateral_stress_max_GPa")})
            if "thermal" in s:  # thermal samples: their own section (msdem/report/thermal.py)
                row["temperature_K"] = s["thermal"]["temperature_K"]
            row["linear_mesh"] = s["linear_mesh"]
            row["linear_mesh_E_rel"] = s["E_GPa"] / s["linear_mesh"]["E_GPa"] - 1.0  # the samples against C_e
            row["linear_mesh_nu_abs"] = s["nu"] - s["linear_mesh"]["nu"]
        else:
            row.update({"measured_m_s": s["measured_m_s"], "theory_m_s": theory[THEORY][s["kind"]],
                        "reference_m_s": macro["sound_speed_m_s"][s["kind"]]["value"],
                        "linear_reference_m_s": s["linear_reference_m_s"],
                        "linear_reference_rel": s["linear_reference_rel"], "velocity_m_s": s["velocity_m_s"],
                        "strain_behind_front": s["strain_behind_front"], "front": s["front"]})
            row.update(poly_shock_row(s))  # a polycrystal wave's static reference (msdem/report/poly_shock.py)
        results[n] = row
    figures = []
    # the waves' figures (over half the report's time), in workers − 1 processes while this one draws the rest
    waves = [(n, s, nc, results[n], finite.get(n), macro["sound_speed_m_s"][s["kind"]]["value"]
              if n not in finite else None, outdir) for n, (s, nc) in scenes.items() if s["kind"] != "tension"]
    pool = _figure_pool(workers - 1) if workers > 1 and waves else None
    wave_figures = [pool.submit(_wave_figures, *w) for w in waves] if pool else None
    tension_scenes = {n: v for n, v in scenes.items() if v[0]["kind"] == "tension" and n not in finite
                      and "thermal" not in v[0]}
    if tension_scenes:
        figures += _fig_tension(tension_scenes, bounds[THEORY], outdir)
    crystal = {n: finite[n] for n, (s, _) in scenes.items() if n in finite and s["kind"] == "tension"}
    if crystal:
        span = np.concatenate([np.asarray(v["reference"]["strain"], float) for v in crystal.values()])
        model = fs.third_order_model_100(targets, ((fit.get("manifold") or {}).get("settings") or {})
                                         .get("nonlinear_reference"), np.linspace(span.min(), span.max(), 41))
        figures.append(fs.fig_crystal_tension(crystal, outdir, model))
    poly_finite = {n: s for n, (s, _) in scenes.items() if pf.is_finite_polycrystal(s)}
    if poly_finite:  # the polycrystal beyond linearity, beside the single crystals (issue 18)
        figures.append(pf.fig_finite_polycrystal(poly_finite, {n: scenes[n][0] for n in crystal}, outdir))
    if convergence_png:
        atomic_copy(convergence_png, outdir / "convergence.png")
        figures.append("convergence.png")
    summary = {
        "potential": props.get("potential"),
        "properties": {k: props[k] for k in ("a0", "Ec", "B", "C_prime", "C11", "C12", "C44_0", "C44")},
        "hill": {"E_GPa": hill["E_GPa"], "nu": hill["nu"], "G_GPa": hill["G_GPa"], "B_GPa": hill["B_GPa"]},
        "bounds": bounds,
        "density_kg_m3": density,
        "scenes": results,
        "fit": {"loss": fit["loss"], "rms_rel_error": fit["rms_rel_error"], "paper_loss": fit["paper_loss"],
                "paper_rms_rel_error": fit["paper_rms_rel_error"]},
        "rule_wall_s": _rule_times(rule_times),
    }
    pareto = _load(pareto_json) if pareto_json else None  # the trade-off front (msdem/fit/pareto.py)
    if pareto and pareto.get("front"):
        f, x = pareto["front"], pareto["crossing"].get("Si(C)") or {}
        summary["fit"]["pareto"] = {"points": len(f), "exact_heldout_score": f[0]["heldout_score"],
                                    "best_heldout_score": min(p["heldout_score"] for p in f),
                                    "max_target_rms_rel": f[-1]["target_rms_rel"],
                                    "SiC_crossing_target_rms_rel": x.get("target_rms_rel"),
                                    "check_failures": len(pareto["checks"]["failures"])}
    summary["exact_waves"], waves_md = exact_wave_section({n: s for n, (s, _) in scenes.items()}, outdir)
    from msdem.report.thermal import thermal_section

    thermal_rows, thermal_md = thermal_section({n: s for n, (s, _) in scenes.items()}, not_held)
    if thermal_rows:
        summary["thermal"] = thermal_rows
    if not_held:
        summary["thermal_not_held"] = {n: s["not_held"] for n, s in not_held.items()}
    if pool:
        try:
            for f in wave_figures:
                figures += f.result()
        finally:
            pool.shutdown(cancel_futures=True)
    else:
        for w in waves:
            figures += _wave_figures(*w)
    atomic_write_json(outdir / "summary.json", summary)
    text = _markdown(summary, targets, fit, props, paper_calc, macro, theory, figures,
                     fs.markdown({n: results[n] for n in finite}, finite), poly_finite)
    text += samples_section({n: s for n, (s, _) in scenes.items()})
    text += thermal_md  # thermal samples: E(T), nu(T) (msdem/report/thermal.py)
    text += waves_md  # single-crystal waves against the exact 1-D solution (msdem/report/waves.py)
    text += poly_shock_section({n: s for n, (s, _) in scenes.items()})  # polycrystal waves (msdem/report/poly_shock.py)
    text += _extras(stability_md, numerics_json, time_vs_error_json)
    text += fit_transfer_section(fit, outdir, pareto)  # issue 19: targets against held-out properties
    atomic_write_text(outdir / "report.md", text)
    atomic_write_text(outdir / "report_page.html", markdown_html(text, outdir))  # report.html: snakemake --report's
    return summary


HTML_STYLE = ("body{font-family:sans-serif;max-width:75em;margin:2em auto;padding:0 1em}"
              "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #bbb;padding:.2em .5em}"
              "th{background:#eee}img{max-width:100%}")


def markdown_html(text: str, folder) -> str:
    """report.md as one self-contained HTML page: its tables as HTML tables, its figures (files in
    `folder`) embedded as data URIs, so the page reads alone and inside `snakemake --report`."""
    import base64
    import html

    from markdown_it import MarkdownIt

    md = MarkdownIt("commonmark", {"html": False}).enable("table")
    tokens = md.parse(text)
    for tok in tokens:
        for child in tok.children or ():
            src = child.attrGet("src") if child.type == "image" else None
            if src and (Path(folder) / src).is_file():
                data = base64.b64encode((Path(folder) / src).read_bytes()).decode()
                child.attrSet("src", f"data:image/png;base64,{data}")
    title = html.escape(text.splitlines()[0].lstrip("# ")) if text else "msdem report"
    body = md.renderer.render(tokens, md.options, {})
    return (f"<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{title}</title>"
            f"<style>{HTML_STYLE}</style></head>\n<body>\n{body}</body></html>\n")


THEORY = "self_consistent"  # the estimate the measured wave speeds are compared with


def _finite_amplitude_table(rows: dict, theory: dict) -> list[str]:
    """report.md: the polycrystal waves driven at finite amplitude (msdem.scenes.spec.is_finite_amplitude),
    apart from the small-strain speeds they are not comparable with."""
    lines = []
    for name, w in rows.items():
        if w["kind"] == "tension" or "orientation" in w or not is_finite_amplitude(w):
            continue
        strain = "–" if w["strain_behind_front"] is None else f"{w['strain_behind_front']:.3e}"
        lines.append(f"| {name} ({w['elements']} el.) | {w['kind']} | {w['velocity_m_s']:.0f} | {w['front']} "
                     f"| {w['measured_m_s']:.0f} | {w['linear_reference_m_s']:.0f} "
                     f"({100 * w['linear_reference_rel']:+.3f} %) | {theory[THEORY][w['kind']]:.0f} | {strain} "
                     f"| {w['wall_s']:.1f} |")
    header = ("| scene | kind | drive (m/s) | front timed by | measured (m/s) | same mesh, linear law (m/s) "
              "| small-strain self-consistent (m/s) | strain behind the front | wall (s) |")
    note = ("Driven beyond the small-strain regime: the front runs at the speed of the strained crystal, not at the "
            "small-amplitude speed of the table above, so the paper's small-strain references do not apply; the "
            "linear-law rerun gives the small-amplitude speed of the same mesh.")
    return ["## Macroscale: polycrystal waves at finite amplitude", "", header, "|---" * 9 + "|", *lines, "", note,
            ""] if lines else []


def _extras(stability_md, numerics_json, time_vs_error_json) -> str:
    ln = []
    if stability_md:
        body = Path(stability_md).read_text().split("\n", 1)[1]
        ln += ["", "## Stability screen (LAMMPS, phonopy, transferability)", body.replace("\n## ", "\n### ")]
    if numerics_json:
        st = _load(numerics_json)
        ln += ["", "## Numerical stability stress tests", "", "| dt / dt_CFL | outcome |", "|---|---|"]
        for r in st["cfl_sweep"]:
            ln.append(f"| {r['factor']:.2f} | " + (f"stable, energy ratio {r['energy_ratio']:.3f} after {r['steps']} steps"
                                                   if r["stable"] else f"stopped: {r['message']}") + " |")
        lin, smp, ls = st["long_run_linear"], st["long_run_samples"], st["large_strain"]
        ln += ["", f"- linear law, {lin['steps']} macro steps: max |ΔE/E0| {lin['max_abs_rel_energy_error']:.2e}, "
               f"drift {lin['drift_first_to_last_tenth']:+.2e}",
               f"- atomic samples ({smp['elements']} elements, {smp['steps']} steps, fmax {smp['fmax_eV_A']:g} eV/Å): "
               f"max |ΔE/E0| {smp['max_abs_rel_energy_error']:.2e}, drift {smp['drift_first_to_last_tenth']:+.2e}, "
               f"{smp['unconverged_relaxations']} relaxations not converged",
               f"- large strain ([100] uniaxial strain of one sample): softening limit at strain "
               f"{ls['softening_limit_strain']:.2f}, stress {ls['softening_limit_stress_GPa']:.1f} GPa; "
               f"{ls['unconverged_relaxations']} relaxations not converged; {ls['behaviour']}"]
    if time_vs_error_json:
        tv = _load(time_vs_error_json)
        ln += ["", "## Run time against error (benchmarks/time_vs_error.py)", "",
               "| mode | wall (s) | speed-up | E | ν | plate | rod | shear |", "|---|---|---|---|---|---|---|---|"]
        for r in tv["modes"]:
            e = r["error_rel"]
            ln.append(f"| {r['name']} | {r['wall_s']:.1f} | {r['speedup']:.1f} | " +
                      " | ".join(f"{100 * e[k]:.3f} %" for k in ("E", "nu", "plate", "rod", "shear")) + " |")
    return "\n".join(ln) + ("\n" if ln else "")


def _markdown(summary, targets, fit, props, paper_calc, macro, theory, figures, finite_lines=(),
              poly_finite=None) -> str:
    from msdem.tersoff.params import PAPER_TABLE2

    ln = ["# msdem report: polycrystalline silicon from ab initio targets", ""]
    ln += [f"Potential used by the discrete elements: `{summary['potential']}`.", ""]
    ln += ["## Table 1: diamond properties", "",
           "| property | target | paper (calculated) | ours, best by loss, at a* | ours, used potential, at its a0 |", "|---|---|---|---|---|"]
    ln.append(f"| a (Å) | {targets['a0']:.4f} | – | – | {props['a0']:.4f} |")
    for k in PROPS:
        ln.append(f"| {k} ({PROP_UNITS[k]}) | {targets[k]:.2f} | {paper_calc[k]:.2f} | {fit['properties'][k]:.3f} "
                  f"| {props[k]:.3f} |")
    ln += ["", f"Loss (eq. 13) {fit['loss']:.3e}, RMS relative error {100 * fit['rms_rel_error']:.2e} %; the paper's "
           f"Table 2 set under the same loss: {fit['paper_loss']:.3e}, {100 * fit['paper_rms_rel_error']:.2f} %.", ""]
    from msdem.tersoff.params import TersoffParams

    used = TersoffParams.from_lammps(summary["potential"])
    ln += ["## Table 2: parameters", "",
           "| parameter | paper | ours: selected by the stability screen (used) | ours: best by loss |", "|---|---|---|---|"]
    for k in PARAMS:
        ln.append(f"| {k} | {getattr(PAPER_TABLE2, k):.6g} | {getattr(used, k):.6g} | {fit['parameters'][k]:.6g} |")
    ln += ["", "β and γ enter the energy only through βγ (paper: βγ = "
           f"{PAPER_TABLE2.beta * PAPER_TABLE2.gamma:.6g}); ours hold γ = 1. The exact fits form a family "
           f"({fit['family']['distinct_exact_candidates']} distinct exact candidates from {fit['family']['starts']} "
           "starts); the stability screen picks among them by transferability.", ""]
    ln += ["## Macroscale: polycrystal", ""]
    b = summary["bounds"]
    ln += ["| quantity | measured | same mesh, linear law | self-consistent | HS lower – upper | Hill | Voigt – Reuss "
           "| paper reference | wall (s) |", "|---|---|---|---|---|---|---|---|---|"]
    for name, t in summary["scenes"].items():
        if t["kind"] != "tension" or "orientation" in t or "temperature_K" in t:  # single crystals, thermal: their own
            continue
        lin = t["linear_mesh"]
        ln.append(f"| E (GPa), {name} ({t['elements']} el.) | {t['E_GPa']:.2f} | {lin['E_GPa']:.2f} | "
                  f"{b[THEORY]['E_GPa']:.2f} | {b['hs_lower']['E_GPa']:.2f} – {b['hs_upper']['E_GPa']:.2f} | "
                  f"{b['hill']['E_GPa']:.2f} | {b['voigt']['E_GPa']:.2f} – {b['reuss']['E_GPa']:.2f} | "
                  f"{macro['polycrystal_E_GPa']['value']:.0f} | {t['wall_s']:.1f} |")
        ln.append(f"| ν, {name} | {t['nu']:.4f} | {lin['nu']:.4f} | {b[THEORY]['nu']:.4f} | "
                  f"{b['hs_lower']['nu']:.4f} – {b['hs_upper']['nu']:.4f} | {b['hill']['nu']:.4f} | "
                  f"{b['voigt']['nu']:.4f} – {b['reuss']['nu']:.4f} | {macro['polycrystal_nu']['value']:.2f} | |")
    for name, w in summary["scenes"].items():
        if w["kind"] == "tension" or "orientation" in w or is_finite_amplitude(w):  # those: their own tables
            continue
        k = w["kind"]
        ln.append(f"| {k} speed (m/s), {name} ({w['elements']} el.) | {w['measured_m_s']:.0f} | "
                  f"{w['linear_reference_m_s']:.0f} ({100 * w['linear_reference_rel']:+.3f} %) | "
                  f"{theory[THEORY][k]:.0f} | {theory['hs_lower'][k]:.0f} – {theory['hs_upper'][k]:.0f} | "
                  f"{theory['hill'][k]:.0f} | {theory['voigt'][k]:.0f} – {theory['reuss'][k]:.0f} | "
                  f"{w['reference_m_s']:.0f} | {w['wall_s']:.1f} |")
    ln += ["", f"Density of the samples: {summary['density_kg_m3']:.1f} kg/m³ (reference "
           f"{macro['density_kg_m3']['value']:.0f} kg/m³). Theory from our fitted cubic constants: the self-consistent "
           "(Hershey–Kröner) estimate, the Hashin–Shtrikman bounds, Hill and the Voigt–Reuss bounds of a random "
           "polycrystal (msdem/polycrystal.py; plate √((B+4G/3)/ρ), rod √(E/ρ), shear √(G/ρ)). 'Same mesh, linear "
           "law': for tension the static homogenization of the scene's own mesh and orientations with each element's "
           "rotated cubic C (msdem/dem/homogenize.py), for waves the same run (mesh, orientations, time step, drive) "
           "with that linear law in place of the samples: the answer this discretization must give; the "
           "difference is what the atomic samples add (nonlinearity at the wave's strain, relaxation error).", ""]
    lin = {n: t["linear_mesh"]["E_GPa"] for n, t in summary["scenes"].items()
           if t["kind"] == "tension" and "orientation" not in t and "temperature_K" not in t}
    above = sorted(n for n, e in lin.items() if e > b["hs_upper"]["E_GPa"])
    if above:
        ln += [f"The same-mesh linear E of {', '.join(above)} lies above the Hashin–Shtrikman upper bound "
               f"({b['hs_upper']['E_GPa']:.2f} GPa): a constant-strain tetrahedron per grain constrains the grains "
               "more than a real aggregate does, the discretization's stiffening, not the potential's "
               "(benchmarks/grain_convergence.py: it falls towards the self-consistent value as grains span more "
               "elements).", ""]
    ln += _finite_amplitude_table(summary["scenes"], theory)
    ln += list(finite_lines)
    ln += pf.markdown(poly_finite or {})
    ln += ["## Figures", ""]
    for f in figures:
        ln += [f"![{f}]({f})", ""]
        caption = fields.caption(f) or fs.caption(f) or pf.caption(f)  # msdem/report/{fields, finite_strain, ...}.py
        ln += [caption, ""] if caption else []
    if summary["rule_wall_s"]:
        ln += ["## Run times of the rules (s)", "", "| rule | wall (s) |", "|---|---|"]
        ln += [f"| {k} | {v:.1f} |" for k, v in summary["rule_wall_s"].items()]
    return "\n".join(ln) + "\n"
