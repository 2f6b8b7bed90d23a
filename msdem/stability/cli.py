"""Sub-commands of the stability screen (registered into `msdem` by msdem/cli.py).

    msdem stability-md POTENTIAL --bc {xyz,xy,x,none} --output run.json [--run-name hot] [--config effective.yaml]
          [--name NAME] [--element EL] [--steps 10000] [--dt-fs 1.0] [--temperature 300] [--seed 1]
          [--cells 4] [--thermo-every 100] [--max-drift 1e-3] [--max-lost 0] [--min-fourfold 0.98]
          [--coordination-factor 1.2] [--interior-depth 0.5] [--max-rms 0.3] [--symprec 1e-3]
          [--timeout SECONDS] [--no-isolate]
    msdem stability-phonons POTENTIAL --output ph.json [--name NAME] [--element EL]
          [--supercell 3] [--displacement 0.01] [--points 51] [--mesh 8] [--min-frequency -0.05]
          [--no-born] [--bands-netcdf bands.nc]
    msdem transferability POTENTIAL --output tr.json [--name NAME] [--element EL] [--config effective.yaml]
          [--reference config/reference/silicon_transferability.yaml] [--allow-negative-vacancy]
    msdem stability-candidates --config effective.yaml --fit-candidates candidates.json --fit fit.json
          --output cands.json
    msdem stability-select --candidates cands.json --runs DIR_OR_FILE [DIR_OR_FILE ...]
          --output-potential best.tersoff --summary summary.json [--summary-md summary.md]
          [--config effective.yaml] [--loss-tolerance 0.0] [--loss-tolerance-abs 1e-10] [--lazy | --no-lazy]
    msdem stability-next --candidates cands.json --runs DIR_OR_FILE [DIR_OR_FILE ...] --output step.json
          [--config effective.yaml] [--loss-tolerance 0.0] [--loss-tolerance-abs 1e-10]
    msdem stability-properties --summary summary.json --runs DIR_OR_FILE [...] --output best.json

A flag that mirrors a config key (stability.*, fit.manifold.reference) defaults to the schema's
value (msdem/schemas/config.schema.yaml); `--config FILE` takes the config's instead, and a flag
given on the command line wins over both.

`--name` (default: the potential file's stem) ties the records of one candidate together; the
names in candidates.json must match. The three per-candidate commands always write their
record and exit 0 once the potential file could be read, whatever the verdict ("passed",
"failed", "unstable": a broken candidate is data, and Snakemake runs candidates × BCs as
independent jobs); a potential whose numbers are not physical (TersoffParams.validate) gets an
"unstable" record too. A missing potential file or a bad argument exits 2. `stability-select`
exits 0 with a winner, 1 (summaries still written) without one.
"""

from __future__ import annotations

import argparse
import logging
from pathlib import Path

from msdem.config import add_setting
from msdem.errors import InputError

log = logging.getLogger(__name__)


def _read_candidate(args):
    """(params or None, record stub for an unreadable set) — missing file is an InputError."""
    from msdem.stability import SCHEMA_VERSION, UNSTABLE, candidate_name, load_params

    path = Path(args.potential)
    if not path.is_file():
        raise InputError(f"{path}: potential file not found")
    name = candidate_name(path, args.name)
    try:
        return load_params(path, args.element), name, None
    except InputError as exc:
        stub = {"kind": None, "schema_version": SCHEMA_VERSION, "candidate": name, "potential": str(path),
                "params": None, "checks": {}, "status": UNSTABLE, "reasons": [f"potential: {exc}"]}
        return None, name, stub


def _write(args, record) -> int:
    from msdem.io_utils import atomic_write_json
    from msdem.stability import sanitize

    record = sanitize(record)
    atomic_write_json(args.output, record)
    head = f"{record['candidate']} {record['kind']}" + (f" {record['bc']}" if record.get("bc") else "")
    log.info("%s: %s%s -> %s", head, record["status"],
             "" if not record["reasons"] else " (" + "; ".join(record["reasons"]) + ")", args.output)
    return 0


def cmd_md(args) -> int:
    from msdem.stability.md import MDSettings, MDThresholds, run_stability_md

    params, name, stub = _read_candidate(args)
    settings = MDSettings(steps=args.steps, dt_fs=args.dt_fs, temperature_K=args.temperature, seed=args.seed,
                          n_cells=args.cells, thermo_every=args.thermo_every,
                          thermalize_fraction=args.thermalize_fraction).validate()
    th = MDThresholds(max_drift_eV_atom=args.max_drift, max_temperature_rel=args.max_temperature_rel,
                      max_lost_atoms=args.max_lost,
                      min_fourfold_fraction=args.min_fourfold, coordination_factor=args.coordination_factor,
                      interior_depth_a0=args.interior_depth, max_rms_displacement_A=args.max_rms,
                      symprec_A=args.symprec)
    if stub is not None:
        stub.update(kind="stability-md", bc=args.bc, run=args.run_name or args.bc)
        return _write(args, stub)
    record = run_stability_md(params, args.bc, settings, th, name=name, potential=args.potential,
                              isolate=not args.no_isolate, timeout_s=args.timeout, run_name=args.run_name)
    return _write(args, record)


def cmd_phonons(args) -> int:
    from msdem.stability.phonons import PhononSettings, phonon_check

    params, name, stub = _read_candidate(args)
    settings = PhononSettings(supercell=args.supercell, displacement_A=args.displacement,
                              points_per_segment=args.points, mesh=args.mesh, min_frequency_THz=args.min_frequency,
                              born=not args.no_born).validate()
    if stub is not None:
        stub.update(kind="stability-phonons")
        return _write(args, stub)
    return _write(args, phonon_check(params, settings, name=name, potential=args.potential,
                                     bands_netcdf=args.bands_netcdf))


def cmd_transferability(args) -> int:
    from msdem.stability.transferability import load_reference, transferability

    load_reference(args.reference)  # a bad reference file is the user's error: exit 2 before any work
    if args.nonlinear_reference:
        from msdem.nonlinear import load_nonlinear_reference

        load_nonlinear_reference(args.nonlinear_reference)
    params, name, stub = _read_candidate(args)
    if stub is not None:
        stub.update(kind="transferability", score="inf")
        return _write(args, stub)
    return _write(args, transferability(params, args.reference, name=name, potential=args.potential,
                                        require_positive_vacancy=not args.allow_negative_vacancy,
                                        nonlinear_reference=args.nonlinear_reference or None,
                                        dft_sign_rule=args.dft_sign_rule))


def cmd_select(args) -> int:
    from msdem.stability.select import select

    md = args.summary_md or str(Path(args.summary).with_suffix(".md"))
    summary = select(args.candidates, args.runs, args.output_potential, args.summary, md,
                     rel_tol=args.loss_tolerance, abs_tol=args.loss_tolerance_abs, lazy=args.lazy)
    for r in summary["candidates"]:
        log.info("%s: %s%s", r["name"], r["verdict"], "" if not r["reasons"] else " — " + "; ".join(r["reasons"][:3]))
    if summary["winner"] is None:
        log.error("no stable candidate; see %s", md)
        return 1
    log.info("winner %s -> %s", summary["winner"], args.output_potential)
    return 0


def cmd_winner_properties(args) -> int:
    from msdem.stability.winner_properties import winner_properties

    out = winner_properties(args.summary, args.runs, args.output)
    log.info("diamond properties of the winner (%s, from its phonon record) -> %s", out["potential"], args.output)
    return 0


def cmd_next(args) -> int:
    from msdem.stability.select import next_step

    step = next_step(args.candidates, args.runs, args.output, rel_tol=args.loss_tolerance,
                     abs_tol=args.loss_tolerance_abs)
    if step["next"]:
        log.info("lazy screen: the MD runs of %s decide next -> %s", step["next"], args.output)
    else:
        log.info("lazy screen: winner %s decided (MD run for %s) -> %s", step["winner"], step["md_run"] or "none",
                 args.output)
    return 0


def cmd_candidates(args) -> int:
    from msdem.config import load_config, load_json
    from msdem.io_utils import atomic_write_json

    config = load_config(args.config)
    cands = load_json(args.fit_candidates, "fit candidates")[: config["stability"]["candidates"]]
    paper_loss = load_json(args.fit, "fit.json")["paper_loss"]
    atomic_write_json(args.output, cands + [{"name": "paper", "potential": config["potential"], "loss": paper_loss}])
    log.info("%d candidates and the paper's set -> %s", len(cands), args.output)
    return 0


def loss_tolerances(p) -> None:
    """The eligibility rule's tolerances (msdem.stability.rule), settings of the stability block."""
    add_setting(p, "--loss-tolerance", "stability.loss_tolerance", type=float,
                help="relative loss tolerance around the best stable loss")
    add_setting(p, "--loss-tolerance-abs", "stability.loss_tolerance_abs", type=float, help="absolute loss tolerance")


def register(sub) -> None:
    from msdem.stability.md import BOUNDARY_CONDITIONS, MDSettings, MDThresholds
    from msdem.stability.phonons import PhononSettings

    ms, mt, ps = MDSettings(), MDThresholds(), PhononSettings()

    def common(p):
        p.add_argument("potential", help="LAMMPS .tersoff file of the candidate")
        p.add_argument("--output", required=True, help="JSON record to write (atomically)")
        p.add_argument("--name", default=None, help="candidate name (default: the file's stem)")
        p.add_argument("--element", default=None, help="entry to use (default: first single-species entry)")

    p = sub.add_parser("stability-md", help="LAMMPS NVE stability run of one candidate under one boundary condition")
    common(p)
    p.add_argument("--bc", required=True, choices=list(BOUNDARY_CONDITIONS),
                   help="xyz: periodic; xy: slab; x: rod; none: free cluster")
    add_setting(p, "--steps", "stability.steps", type=int, help="MD steps (10000 = 10 ps at 1 fs)")
    p.add_argument("--dt-fs", type=float, default=ms.dt_fs, help="time step in fs (default %(default)s)")
    add_setting(p, "--temperature", "stability.temperature", type=float,
                help="temperature, K (the hot run gives stability.hot_temperature)")
    add_setting(p, "--seed", "stability.seed", type=int, help="velocity seed")
    p.add_argument("--cells", type=int, default=ms.n_cells, help="cube edge in unit cells (default %(default)s)")
    p.add_argument("--thermo-every", type=int, default=ms.thermo_every, help="steps between energy samples")
    add_setting(p, "--thermalize-fraction", "stability.thermalize_fraction", type=float,
                help="fraction of the steps under Langevin at the temperature before NVE")
    p.add_argument("--run-name", default=None, help="the run's slot in the screen (default: the BC; 'hot' for the hot run)")
    p.add_argument("--max-temperature-rel", type=float, default=mt.max_temperature_rel,
                   help="|mean NVE T - T| / T limit (default %(default)s)")
    p.add_argument("--max-drift", type=float, default=mt.max_drift_eV_atom, help="eV/atom (default %(default)s)")
    p.add_argument("--max-lost", type=int, default=mt.max_lost_atoms, help="atoms (default %(default)s)")
    p.add_argument("--min-fourfold", type=float, default=mt.min_fourfold_fraction,
                   help="fraction of interior atoms 4-coordinated (default %(default)s)")
    p.add_argument("--coordination-factor", type=float, default=mt.coordination_factor,
                   help="neighbour cutoff / ideal bond length (default %(default)s)")
    p.add_argument("--interior-depth", type=float, default=mt.interior_depth_a0,
                   help="interior = at least this many a0 from a free face (default %(default)s)")
    p.add_argument("--max-rms", type=float, default=mt.max_rms_displacement_A, help="Å (default %(default)s)")
    p.add_argument("--symprec", type=float, default=mt.symprec_A, help="spglib tolerance, Å (default %(default)s)")
    p.add_argument("--timeout", type=float, default=None, help="wall-clock limit of the LAMMPS process, s")
    p.add_argument("--no-isolate", action="store_true", help="run LAMMPS in this process (a crash ends the command)")
    p.set_defaults(func=cmd_md)

    p = sub.add_parser("stability-phonons", help="phonon bands (phonopy + numba Tersoff) and Born criteria of diamond")
    common(p)
    p.add_argument("--supercell", type=int, default=ps.supercell, help="× the cubic cell (default %(default)s)")
    p.add_argument("--displacement", type=float, default=ps.displacement_A, help="Å (default %(default)s)")
    p.add_argument("--points", type=int, default=ps.points_per_segment, help="q-points per path segment")
    p.add_argument("--mesh", type=int, default=ps.mesh, help="Γ-centred mesh for a second check (0: none)")
    p.add_argument("--min-frequency", type=float, default=ps.min_frequency_THz,
                   help="lowest allowed frequency, THz (default %(default)s)")
    p.add_argument("--no-born", action="store_true", help="skip the Born criteria (JAX elastic constants)")
    p.add_argument("--bands-netcdf", default=None, help="also write the bands to this netCDF file")
    p.set_defaults(func=cmd_phonons)

    p = sub.add_parser("transferability", help="unfitted properties against DFT-LDA references, score")
    common(p)
    add_setting(p, "--reference", "fit.manifold.reference", help="reference YAML")
    add_setting(p, "--nonlinear-reference", "fit.manifold.nonlinear_reference",
                help="third-order constants and B' YAML, scored beside the reference ('': not scored)")
    p.add_argument("--allow-negative-vacancy", action="store_true",
                   help="make E_vac <= 0 a warning (default: it rejects the set)")
    add_setting(p, "--dft-sign-rule", "stability.dft_sign_rule", action=argparse.BooleanOptionalAction,
                help="reject a third-order constant against both the reference's DFT record and experiment in sign")
    p.set_defaults(func=cmd_transferability)

    p = sub.add_parser("stability-candidates", help="candidates.json of the screen: the k best fit candidates "
                       "(stability.candidates) and the paper's set (config potential, its loss from fit.json)")
    p.add_argument("--config", required=True, help="the (effective) workflow config")
    p.add_argument("--fit-candidates", required=True, help="results/fit/candidates/candidates.json")
    p.add_argument("--fit", required=True, help="results/fit/fit.json (the paper set's loss)")
    p.add_argument("--output", required=True, help="candidates.json to write")
    p.set_defaults(func=cmd_candidates)

    p = sub.add_parser("stability-select", help="verdicts of all candidates -> summary.json/.md and the winner")
    p.add_argument("--candidates", required=True, help="JSON list of {name, potential, loss}")
    p.add_argument("--runs", required=True, nargs="+", help="run records: JSON files or folders of them")
    p.add_argument("--output-potential", required=True, help="where to copy the winner's .tersoff")
    p.add_argument("--summary", required=True, help="summary.json to write")
    p.add_argument("--summary-md", default=None, help="summary.md to write (default: next to --summary)")
    loss_tolerances(p)
    add_setting(p, "--lazy", "stability.lazy", action=argparse.BooleanOptionalAction,
                help="records of a lazy screen: candidates without MD records were not run (refused while an MD "
                     "run that decides the winner is missing); --no-lazy: a full screen")
    p.set_defaults(func=cmd_select)

    p = sub.add_parser("stability-properties", help="the winner's diamond properties (the JSON of `msdem "
                       "properties --output`) from its phonon record, which computed them for Born's criteria")
    p.add_argument("--summary", required=True, help="the screen's summary.json (winner, output_potential)")
    p.add_argument("--runs", required=True, nargs="+", help="run records: JSON files or folders of them")
    p.add_argument("--output", required=True, help="properties JSON to write")
    p.set_defaults(func=cmd_winner_properties)

    p = sub.add_parser("stability-next", help="one step of the lazy screen: which candidate's MD runs decide the "
                       "winner next (none: decided) -> a small JSON")
    p.add_argument("--candidates", required=True, help="JSON list of {name, potential, loss}")
    p.add_argument("--runs", required=True, nargs="+", help="run records so far: JSON files or folders of them")
    loss_tolerances(p)
    p.add_argument("--output", required=True, help="step JSON to write: {next, winner, md_run}")
    p.set_defaults(func=cmd_next)
