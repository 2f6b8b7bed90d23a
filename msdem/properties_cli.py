"""`msdem properties`: a0, Ec and the elastic constants of diamond for a .tersoff file."""

from __future__ import annotations

import json

from msdem.errors import InputError


def register(sub) -> None:
    p = sub.add_parser("properties", help="a0, Ec and elastic constants of diamond for a .tersoff file")
    p.add_argument("potential", help="LAMMPS .tersoff file")
    p.add_argument("--element", default=None, help="entry to use (default: first single-species entry)")
    p.add_argument("--a", type=float, default=None, help="evaluate at this lattice constant (Å) instead of a0")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--output", default=None, help="also write the JSON to this file (atomically)")
    p.set_defaults(func=_cmd)


def _cmd(args) -> int:
    from msdem.io_utils import atomic_write_json
    from msdem.tersoff.params import TersoffParams

    params = TersoffParams.from_lammps(args.potential, args.element)  # bad files fail before JAX loads
    if args.a is not None and not (args.a > 0):
        raise InputError(f"--a {args.a}: the lattice constant must be a positive number of Å")
    from msdem.properties import PROPERTY_KEYS, diamond_properties, properties_record

    props = diamond_properties(params, args.a)
    out = {k: props[k] for k in PROPERTY_KEYS}
    if args.output:
        atomic_write_json(args.output, properties_record(props, args.potential, args.a))
    if args.json:
        print(json.dumps(out))
    else:
        units = {"a0": "Å", "Ec": "eV/atom"}
        where = f"a = {args.a} Å" if args.a else f"a0 = {props['a0']:.6f} Å"
        print(f"# {args.potential}: diamond properties at {where}")
        for k in PROPERTY_KEYS:
            print(f"{k:8s} {out[k]:14.6f} {units.get(k, 'GPa')}")
    return 0
