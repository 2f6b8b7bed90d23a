"""`msdem targets`: write targets.json (the properties the fit must match)."""

from __future__ import annotations

import logging

from msdem.config import add_setting
from msdem.errors import InputError

log = logging.getLogger(__name__)


def register(sub) -> None:
    p = sub.add_parser("targets", help="write targets.json (the properties the fit must match)")
    p.add_argument("--config", required=True, help="workflow config YAML")
    p.add_argument("--output", required=True, help="targets.json to write")
    p.add_argument("--cache", default=None, help="PySCF SCF cache folder (default: pyscf_cache next to --output)")
    p.set_defaults(func=_cmd)
    q = sub.add_parser("polytype-references",
                       help="PySCF sc, β-tin, bcc, fcc minus diamond (relaxed volumes) at the targets.pyscf setting")
    q.add_argument("--config", required=True, help="config YAML with a targets.pyscf block (e.g. config/dft.yaml)")
    q.add_argument("--output", required=True, help="JSON to write")
    q.add_argument("--cache", required=True, help="SCF cache folder")
    add_setting(q, "--kmesh", "polytype_references.kmesh", type=int,
                help="n of the n x n x n k-mesh (the check uses n - 2)")
    q.add_argument("--kmesh-for", nargs="+", default=None, metavar="STRUCTURE=N",
                   help="a structure's own n, over the config's polytype_references.kmesh_for (e.g. fcc=14)")
    add_setting(q, "--sigma", "polytype_references.sigma_Ha", type=float, help="Fermi smearing (Hartree)")
    add_setting(q, "--k-tol", "polytype_references.k_tol_eV", type=float,
                help="largest allowed k-mesh change of a difference (eV/atom)")
    add_setting(q, "--volumes", "polytype_references.volumes", type=int, help="volumes per E(V) scan (< 5: parabola)")
    add_setting(q, "--volume-strain", "polytype_references.volume_strain", type=float, help="scan V_guess (1 +- this)")
    q.add_argument("--structures", nargs="+", default=None, help="subset (another process fills the rest)")
    q.set_defaults(func=_cmd_polytypes)
    r = sub.add_parser("nonlinear-references",
                       help="PySCF relaxed third-order constants, B′ and uniaxial-strain curves at the targets.pyscf setting")
    r.add_argument("--config", required=True, help="config YAML with a targets.pyscf block (e.g. config/dft.yaml)")
    r.add_argument("--output", required=True, help="JSON to write (rewritten after each part)")
    r.add_argument("--cache", required=True, help="SCF cache folder")
    n = "nonlinear_references"
    add_setting(r, "--kmesh", f"{n}.kmesh", type=int, help="n of the n x n x n k-mesh (the check uses n - 2)")
    add_setting(r, "--parts", f"{n}.parts", nargs="+", help="what to compute: toec, eos, 100, 111, 110")
    add_setting(r, "--kmesh-fine", f"{n}.kmesh_fine", type=int,
                help="n of the finer mesh of the curves' k-check, and the constants' unless --toec-kmesh-fine (above --kmesh)")
    add_setting(r, "--toec-kmesh", f"{n}.toec_kmesh", type=int,
                help="n of the third-order constants' own mesh (their check n - 2; default: --kmesh)")
    add_setting(r, "--toec-kmesh-fine", f"{n}.toec_kmesh_fine", type=int,
                help="n of the constants' finer mesh, above --toec-kmesh (default: --kmesh-fine)")
    add_setting(r, "--steps", f"{n}.steps", type=float, nargs=2, help="the two strain steps h1, h2 = 2 h1")
    add_setting(r, "--shift", f"{n}.shift_A", type=float, help="sublattice-shift step (Å)")
    add_setting(r, "--conv-tol-grad", f"{n}.conv_tol_grad", type=float, help="SCF orbital-gradient tolerance")
    add_setting(r, "--volumes", f"{n}.volumes", type=int, help="equation-of-state volumes")
    add_setting(r, "--volume-strain", f"{n}.volume_strain", type=float, help="the scan spans V_guess (1 +- this)")
    add_setting(r, "--a-guess", f"{n}.a_guess_A", type=float, help="start of the zero-pressure search (Å)")
    add_setting(r, "--bulk-guess", f"{n}.bulk_guess_GPa", type=float, help="B of the search's first step (GPa)")
    add_setting(r, "--p-tol", f"{n}.p_tol_GPa", type=float, help="largest |P| at the reference (GPa)")
    add_setting(r, "--strains", f"{n}.strains", type=float, nargs="+", help="uniaxial strains of the curves")
    add_setting(r, "--curve-check-strains", f"{n}.curve_check_strains", type=float, nargs="+",
                help="the curves' strains on the check mesh")
    add_setting(r, "--k-tol", f"{n}.k_tol_GPa", type=float, help="largest k change of a constant (GPa)")
    add_setting(r, "--k-tol-b-prime", f"{n}.k_tol_B_prime", type=float, help="largest k change of B′")
    add_setting(r, "--k-tol-curve", f"{n}.k_tol_curve_GPa", type=float, help="largest k change of a curve's stress (GPa)")
    add_setting(r, "--experiment", f"{n}.experiment", help="the experimental reference shown beside")
    r.add_argument("--cache-only", action="store_true",
                   help="run no SCF: write the record from the cache and stop at the first point it lacks")
    r.set_defaults(func=_cmd_nonlinear)


def _cmd(args) -> int:
    from msdem.config import load_config
    from msdem.targets import tabulated_targets, write_targets

    config = load_config(args.config)
    source = config["targets"]["source"]
    if source == "tabulated":
        targets = tabulated_targets(config["reference"])
    elif source == "pyscf":
        from pathlib import Path

        from msdem.targets.pyscf_dft import pyscf_targets

        cache = args.cache or Path(args.output).parent / "pyscf_cache"
        targets = pyscf_targets(config["targets"].get("pyscf"), cache, where=str(args.config),
                                threads=config.get("threads"))
    else:
        raise InputError(f"{args.config}: targets.source: '{source}' is not implemented (use 'tabulated' or 'pyscf')")
    write_targets(targets, args.output)
    log.info("wrote %s (%s)", args.output, source)
    return 0


def kmesh_overrides(config_meshes: dict, items) -> dict:
    """{structure: n}: the config's polytype_references.kmesh_for (null = kmesh, dropped) updated by
    the --kmesh-for items STRUCTURE=N."""
    from msdem.targets.polytypes import STRUCTURES

    meshes = {k: n for k, n in config_meshes.items() if n is not None}
    for item in items:
        name, _, n = item.partition("=")
        if name not in STRUCTURES or not n.isdigit():
            raise InputError(f"--kmesh-for {item}: expected STRUCTURE=N with STRUCTURE one of "
                             f"{', '.join(STRUCTURES)} and N an integer")
        meshes[name] = int(n)
    return meshes


def _cmd_polytypes(args) -> int:
    from msdem.config import load_config
    from msdem.targets.polytypes import STRUCTURES, run_polytypes

    config = load_config(args.config)  # the flags' defaults are its polytype_references (msdem.cli.with_config)
    kmesh_for = kmesh_overrides(config["polytype_references"]["kmesh_for"], args.kmesh_for or ())
    for name in args.structures or ():
        if name not in STRUCTURES:
            raise InputError(f"--structures {name}: expected one of {', '.join(STRUCTURES)}")

    res = run_polytypes(config, args.output, args.cache, structures=tuple(args.structures or STRUCTURES),
                        kmesh_for=kmesh_for, n_k=args.kmesh, sigma_Ha=args.sigma,  # n >= 3: checked there
                        k_tol_eV=args.k_tol, n_volumes=args.volumes, max_volume_strain=args.volume_strain)
    print(f"polytype-references: {res.get('dE_eV_atom')} (k change {res.get('k_change_eV_atom')}), {res['wall_s']:.0f} s")
    return 0


def _cmd_nonlinear(args) -> int:
    import functools
    import json
    import os
    import time

    from msdem.config import load_config, load_yaml
    from msdem.targets.nonlinear_dft import CacheMiss, StressRunner
    from msdem.targets.pyscf_dft import resolve_settings

    config = load_config(args.config)  # the flags' defaults are its nonlinear_references (msdem.cli.with_config)
    primary, _ = resolve_settings(config.get("targets", {}).get("pyscf"), str(args.config))
    if primary.get("ecut") is None:
        raise InputError(f"{args.config}: targets.pyscf.ecut: the strained cells need a plane-wave cutoff (not a fixed mesh)")
    exp = load_yaml(args.experiment) if args.experiment else None
    runner = functools.partial(StressRunner, cache_only=True) if args.cache_only else None
    t0 = time.time()
    try:
        res = _nonlinear(args, config, primary, exp, runner)
    except CacheMiss as miss:  # what this run wrote (an older file of the name is not this run's record)
        fresh = os.path.exists(args.output) and os.path.getmtime(args.output) >= t0
        done = json.loads(open(args.output).read())["done"] if fresh else []
        print(f"nonlinear-references --cache-only: the first point the cache lacks, {miss}; {args.output} holds "
              f"{done or 'nothing'} (a finer-mesh check the cache lacks leaves the later ones)")
        return 0
    print(f"nonlinear-references: done {res['done']}, k_converged {res['k_converged']}, "
          f"{res['cost']['scf_used']} SCFs ({res['cost']['scf_computed_this_run']} computed now)")
    return 0


def _nonlinear(args, config, primary, exp, runner) -> dict:
    """nonlinear_references with the command line's settings (`runner`: None, PySCF)."""
    from msdem.targets.nonlinear_dft import nonlinear_references

    curves = {d: list(args.strains) for d in ("100", "111", "110")}
    checks = {d: list(args.curve_check_strains) for d in ("100", "111", "110")}
    return nonlinear_references(primary, args.cache, args.output, n_k=args.kmesh, conv_tol_grad=args.conv_tol_grad,
                                steps=args.steps, shift_A=args.shift, n_volumes=args.volumes,
                                max_volume_strain=args.volume_strain, a_guess_A=args.a_guess,
                                bulk_guess_GPa=args.bulk_guess, p_tol_GPa=args.p_tol, strains=curves,
                                parts=tuple(args.parts), check_strains=checks, k_tol_GPa=args.k_tol,
                                k_tol_B_prime=args.k_tol_b_prime, k_tol_curve_GPa=args.k_tol_curve,
                                fine_n_k=args.kmesh_fine, toec_n_k=args.toec_kmesh,
                                toec_fine_n_k=args.toec_kmesh_fine, experiment=exp,
                                curve_smearing_Ha=config["nonlinear_references"]["curve_smearing_Ha"], runner=runner)
