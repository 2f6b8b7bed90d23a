"""The `msdem` command: one sub-command per stage.

Bad input raises InputError (or a file error); it is printed as one line and the exit code is 2.
"""

from __future__ import annotations

import argparse
import importlib
import json
import logging
import os
import sys

from msdem.errors import InputError

log = logging.getLogger("msdem")

#: modules with a `register(subparsers)` function adding their sub-commands (keep their imports light)
PLUGIN_MODULES: list[str] = ["msdem.fit.cli", "msdem.sample.cli", "msdem.scenes.cli", "msdem.report.build", "msdem.report.regress", "msdem.stability.cli", ]


def _threads(args) -> None:
    """Pass --threads on to numba (Snakemake does not set NUMBA_NUM_THREADS)."""
    n = getattr(args, "threads", None)
    if n:
        os.environ["NUMBA_NUM_THREADS"] = str(n)
        import numba

        numba.set_num_threads(min(int(n), numba.config.NUMBA_NUM_THREADS))


def cmd_properties(args) -> int:
    from msdem.io_utils import atomic_write_json
    from msdem.tersoff.params import TersoffParams

    params = TersoffParams.from_lammps(args.potential, args.element)  # bad files fail before JAX loads
    if args.a is not None and not (args.a > 0):
        raise InputError(f"--a {args.a}: the lattice constant must be a positive number of Å")
    from msdem.properties import PROPERTY_KEYS, diamond_properties

    props = diamond_properties(params, args.a)
    out = {k: props[k] for k in PROPERTY_KEYS}
    if args.output:
        atomic_write_json(args.output, {**out, "a_eval": args.a if args.a else props["a0"],
                                        "potential": str(args.potential)})
    if args.json:
        print(json.dumps(out))
    else:
        units = {"a0": "Å", "Ec": "eV/atom"}
        where = f"a = {args.a} Å" if args.a else f"a0 = {props['a0']:.6f} Å"
        print(f"# {args.potential}: diamond properties at {where}")
        for k in PROPERTY_KEYS:
            print(f"{k:8s} {out[k]:14.6f} {units.get(k, 'GPa')}")
    return 0


def cmd_targets(args) -> int:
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


def build_parser() -> argparse.ArgumentParser:
    ap = argparse.ArgumentParser(prog="msdem", description=__doc__.splitlines()[0])
    ap.add_argument("-v", "--verbose", action="store_true", help="log at DEBUG level")
    sub = ap.add_subparsers(dest="command", required=True)

    p = sub.add_parser("properties", help="a0, Ec and elastic constants of diamond for a .tersoff file")
    p.add_argument("potential", help="LAMMPS .tersoff file")
    p.add_argument("--element", default=None, help="entry to use (default: first single-species entry)")
    p.add_argument("--a", type=float, default=None, help="evaluate at this lattice constant (Å) instead of a0")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--output", default=None, help="also write the JSON to this file (atomically)")
    p.set_defaults(func=cmd_properties)

    p = sub.add_parser("targets", help="write targets.json (the properties the fit must match)")
    p.add_argument("--config", required=True, help="workflow config YAML")
    p.add_argument("--output", required=True, help="targets.json to write")
    p.add_argument("--cache", default=None, help="PySCF SCF cache folder (default: pyscf_cache next to --output)")
    p.set_defaults(func=cmd_targets)

    for module in PLUGIN_MODULES:  # stages that bring their own sub-commands: register(subparsers)
        importlib.import_module(module).register(sub)
    return ap


def main(argv=None) -> int:
    ap = build_parser()
    args = ap.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(name)s %(levelname)s %(message)s", stream=sys.stderr)
    logging.getLogger("jax").setLevel(logging.WARNING)
    _threads(args)
    try:
        return int(args.func(args) or 0)
    except InputError as exc:
        print(f"msdem: error: {exc}", file=sys.stderr)
        return 2
    except (FileNotFoundError, IsADirectoryError, PermissionError) as exc:
        print(f"msdem: error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
