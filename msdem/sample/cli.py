"""`msdem sample-stress`: one periodic atomic sample under a deformation gradient: its relaxed (0 K) or
time-averaged thermal (`--temperature`, msdem/sample/thermal.py) stress."""

from __future__ import annotations

import json

from msdem.errors import InputError


def _floats(text: str, count: int, what: str) -> list[float]:
    parts = text.replace(",", " ").split()
    try:
        values = [float(x) for x in parts]
    except ValueError:
        raise InputError(f"{what} {text!r}: expected {count} numbers") from None
    if len(values) != count:
        raise InputError(f"{what} {text!r}: expected {count} numbers, got {len(values)}")
    return values


def register(sub) -> None:
    p = sub.add_parser("sample-stress", help="relaxed stress of one deformed atomic sample (eq. 7-9)")
    p.add_argument("potential", help="LAMMPS .tersoff file")
    p.add_argument("--F", required=True, help='deformation gradient, row-major: "f11 f12 f13 f21 ... f33"')
    p.add_argument("--rotation", default="1,0,0,0", help="lattice rotation as a unit quaternion w,x,y,z")
    p.add_argument("--cells", type=int, default=2, help="n for n x n x n cubic cells (8 n^3 atoms)")
    p.add_argument("--a", type=float, default=None, help="lattice constant (Å); default the potential's a0")
    p.add_argument("--temperature", type=float, default=0.0,
                   help="K; 0 = static relaxation (FIRE); > 0 = the time-averaged eq. 9 stress of Langevin MD "
                        "(msdem/sample/thermal.py; --cells >= 2) with its block-averaging error")
    p.add_argument("--ps", type=float, default=20.0, help="thermal: the averaged MD window, ps")
    p.add_argument("--equilibration-ps", type=float, default=5.0, help="thermal: discarded MD before the window, ps")
    p.add_argument("--dt-fs", type=float, default=1.0, help="thermal: MD time step, fs")
    p.add_argument("--damping-fs", type=float, default=100.0, help="thermal: Langevin damping time 1/gamma, fs")
    p.add_argument("--seed", type=int, default=1, help="thermal: the thermostat's random stream")
    p.add_argument("--fmax", type=float, default=1e-6, help="max-force tolerance, eV/Å")
    p.add_argument("--element", default=None)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_cmd)


def _cmd(args) -> int:
    import numpy as np

    from msdem.crystal import quaternion_to_matrix
    from msdem.sample.factory import make_backend
    from msdem.sample.state import SampleSettings
    from msdem.tersoff.params import TersoffParams

    params = TersoffParams.from_lammps(args.potential, args.element)
    f = np.array(_floats(args.F, 9, "--F")).reshape(3, 3)
    det = float(np.linalg.det(f))
    if not det > 0:
        raise InputError(f"--F: det F = {det:.6g} must be > 0 (an inverted or collapsed sample)")
    q = np.array(_floats(args.rotation, 4, "--rotation"))
    if abs(np.linalg.norm(q) - 1.0) > 1e-6:
        raise InputError(f"--rotation {args.rotation}: not a unit quaternion (norm {np.linalg.norm(q):.6g})")
    if args.cells < 1:
        raise InputError(f"--cells {args.cells}: must be >= 1")
    if args.a is not None and not args.a > 0:
        raise InputError(f"--a {args.a}: must be > 0")
    if not args.temperature >= 0.0:
        raise InputError(f"--temperature {args.temperature}: must be >= 0 K")
    if args.temperature > 0.0:
        return _thermal(args, params, f, quaternion_to_matrix(q))
    settings = SampleSettings.from_config(cells=args.cells, fmax_eV_A=args.fmax, max_steps=100000)
    batch = make_backend(params, quaternion_to_matrix(q)[None], settings, device="cpu", a_A=args.a, seed=0)
    out = batch.relax(f[None])
    res = {"stress_GPa": out["stress_GPa"][0].tolist(), "energy_eV_per_atom": float(out["energy_eV_per_atom"][0]),
           "max_force_eV_per_A": float(out["max_force_eV_per_A"][0]), "steps": int(out["steps"][0]),
           "a_A": batch.a_A, "atoms": batch.n_atoms}
    if args.json:
        print(json.dumps(res))
    else:
        print(f"# {args.potential}: {batch.n_atoms} atoms, a = {batch.a_A:.6f} Å, {res['steps']} FIRE steps, "
              f"max force {res['max_force_eV_per_A']:.2e} eV/Å")
        print(f"energy {res['energy_eV_per_atom']:.9f} eV/atom")
        print("stress (GPa, tension positive, global frame):")
        for row in res["stress_GPa"]:
            print("  " + " ".join(f"{x:12.6f}" for x in row))
    if not out["converged"][0]:
        raise InputError(f"relaxation did not reach max force {args.fmax} eV/Å (got {res['max_force_eV_per_A']:.3g})")
    return 0


def _thermal(args, params, f, rotation) -> int:
    """`sample-stress --temperature T`: one thermal sample (eq. 7 cell D·Q·B, BAOAB Langevin MD), its
    time-averaged eq. 9 stress with the block-averaging error."""
    from msdem.crystal import diamond_cell, diamond_fractional
    from msdem.sample.thermal import ThermalSample, ThermalSettings

    if args.a is None:
        from msdem.properties import equilibrium_lattice_constant

        a_A = float(equilibrium_lattice_constant(params))
    else:
        a_A = float(args.a)
    if not (args.ps > 0 and args.dt_fs > 0 and args.equilibration_ps >= 0):
        raise InputError(f"--ps {args.ps}, --dt-fs {args.dt_fs}: must be > 0; --equilibration-ps "
                         f"{args.equilibration_ps}: must be >= 0")
    record_every = max(1, round(5.0 / args.dt_fs))  # a record every ~5 fs
    settings = ThermalSettings(temperature_K=args.temperature, dt_fs=args.dt_fs, damping_fs=args.damping_fs,
                               equilibration_steps=round(args.equilibration_ps * 1000.0 / args.dt_fs),
                               production_steps=round(args.ps * 1000.0 / args.dt_fs), record_every=record_every,
                               max_blocks=20, skin_A=1.0)
    _, cell = diamond_cell(a_A, args.cells, deformation=f, rotation=rotation)
    sample = ThermalSample.new(params, diamond_fractional(args.cells), cell, settings, seed=args.seed, sample_id=0)
    out = sample.run()
    res = {"stress_GPa": out.stress_GPa.tolist(), "stress_error_GPa": out.stress_error_GPa.tolist(),
           "temperature_K": out.temperature_K, "temperature_error_K": out.temperature_error_K,
           "energy_eV_per_atom": out.energy_eV_per_atom, "blocks": out.blocks, "block_steps": out.block_steps,
           "tau_int_fs": out.tau_int_fs, "blocks_reliable": out.blocks_reliable, "a_A": a_A,
           "atoms": len(sample.state.positions_A)}
    if args.json:
        print(json.dumps(res))
    else:
        print(f"# {args.potential}: {res['atoms']} atoms, a = {a_A:.6f} Å, {args.temperature} K, {args.ps} ps "
              f"averaged in {out.blocks} blocks of {out.block_steps} steps (stress tau_int {out.tau_int_fs:.0f} fs)")
        print(f"temperature {out.temperature_K:.2f} ± {out.temperature_error_K:.2f} K, energy "
              f"{out.energy_eV_per_atom:.6f} ± {out.energy_error_eV_per_atom:.6f} eV/atom")
        print("stress (GPa, tension positive, global frame, kinetic term included) ± its statistical error:")
        for row, err in zip(res["stress_GPa"], res["stress_error_GPa"]):
            print("  " + " ".join(f"{x:10.4f} ±{e:7.4f}" for x, e in zip(row, err)))
    return 0
