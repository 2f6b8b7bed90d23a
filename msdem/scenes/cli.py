"""`msdem dem-scene` (alias `dem`): run one coupled DEM scene from the config."""

from __future__ import annotations

import logging
import sys
import traceback

from msdem.errors import InputError


def register(sub) -> None:
    p = sub.add_parser("dem-scene", aliases=["dem"], help="run one coupled DEM scene (tension, plate, rod, shear); "
                       "under mpiexec/srun the elements are split over the ranks")
    p.add_argument("--config", required=True)
    p.add_argument("--scene", required=True)
    p.add_argument("--potential", required=True, help=".tersoff file of the atomic samples")
    p.add_argument("--outdir", required=True)
    p.add_argument("--seed", type=int, default=None, help="orientation seed (default dem.seed)")
    p.add_argument("--threads", type=int, default=None)
    p.add_argument("--properties", default=None, help="the potential's `msdem properties --output` JSON "
                   "(a0, C11, C12, C44; without it they are computed here, with JAX)")
    p.add_argument("--checkpoint-every", type=int, default=None,
                   help="write outdir/checkpoint.pkl every N macro steps (default: the config's dem.checkpoint_every)")
    p.add_argument("--resume", action="store_true", help="continue from outdir/checkpoint.pkl if it matches this run")
    p.add_argument("--lammps-reference", default=None, help="single-crystal scenes: the scene's "
                   "`msdem crystal-reference` JSON (without it, it is computed here)")
    p.add_argument("--vtu", action="store_true", help="waves: also write VTU snapshots (outdir/vtu/) for ParaView")
    p.add_argument("--mpi", choices=("auto", "on", "off"), default="auto",
                   help="distribute the elements over MPI ranks: auto = when started by mpiexec/srun with >1 rank")
    p.add_argument("--partition", choices=("cyclic", "block", "rcb"), default="cyclic",
                   help="which elements a rank owns: element e on rank e mod P (cyclic), contiguous blocks, or "
                   "recursive coordinate bisection (rcb: compact parts, for dem.parallel.exchange: halo)")
    p.set_defaults(func=_cmd)
    r = sub.add_parser("crystal-reference", help="LAMMPS reference of a single-crystal scene (grains: single): "
                       "uniaxial stress (tension) or uniaxial strain (plate) curve of the oriented crystal")
    r.add_argument("--config", required=True)
    r.add_argument("--scene", required=True)
    r.add_argument("--potential", required=True, help=".tersoff file")
    r.add_argument("--output", required=True, help="JSON: orientation, strain, stress_xx_GPa (+ lateral_strain)")
    r.set_defaults(func=_reference_cmd)
    c = sub.add_parser("dem-compile", help="compile (and cache on disk) numba's sample kernels with a tiny "
                       "tension and plate wave, so that the scenes only load them")
    c.add_argument("--config", required=True)
    c.add_argument("--output", required=True, help="JSON: wall time, numba version and cache folder")
    c.add_argument("--threads", type=int, default=None)
    c.set_defaults(func=_compile_cmd)


def _compile_cmd(args) -> int:
    from msdem.config import load_config
    from msdem.io_utils import atomic_write_json
    from msdem.scenes.compile import compile_scene_kernels

    res = compile_scene_kernels(load_config(args.config))
    atomic_write_json(args.output, res)
    print(f"dem-compile: {', '.join(res['compiled']) or 'nothing'} in {res['wall_s']:.1f} s -> {args.output}")
    return 0


def _reference_cmd(args) -> int:
    from msdem.config import load_config
    from msdem.io_utils import atomic_write_json
    from msdem.scenes.lammps_reference import scene_reference
    from msdem.scenes.spec import check_scene, dem_settings, is_crystal_scene
    from msdem.tersoff.params import TersoffParams

    scenes = dem_settings(load_config(args.config))["scenes"]
    if args.scene not in scenes:
        raise InputError(f"dem.scenes: unknown scene {args.scene!r}; configured: {sorted(scenes)}")
    sc = scenes[args.scene]
    check_scene(sc, args.scene)
    if not is_crystal_scene(sc):
        raise InputError(f"dem.scenes.{args.scene}: not a single-crystal tension or plate shock "
                         "(grains: single; plate: |velocity_m_s| > 1)")
    ref = scene_reference(sc, TersoffParams.from_lammps(args.potential))
    ref["potential"] = str(args.potential)
    atomic_write_json(args.output, ref)
    print(f"{args.scene}: {ref['mode']} along {ref['orientation']}, {len(ref['strain'])} strains, "
          f"sigma_xx {min(ref['stress_xx_GPa']):.3f} .. {max(ref['stress_xx_GPa']):.3f} GPa")
    return 0


def _cmd(args) -> int:
    from msdem.config import load_config
    from msdem.dem.parallel import get_comm
    from msdem.scenes.run import run_scene

    config = load_config(args.config)
    comm = get_comm(args.mpi, args.partition)
    if not comm.is_root:
        logging.getLogger("msdem").setLevel(logging.WARNING)
    try:
        res = run_scene(config, args.scene, args.potential, args.outdir, args.seed,
                        args.checkpoint_every, args.resume, args.vtu, comm, properties=args.properties,
                        lammps_reference=args.lammps_reference)
    except BaseException as exc:
        if comm.size > 1:  # one failing rank must not leave the others waiting in a collective
            if isinstance(exc, (InputError, OSError)):
                print(f"msdem: error (rank {comm.rank}): {exc}", file=sys.stderr)
            else:
                traceback.print_exc()
            comm.abort(2 if isinstance(exc, (InputError, OSError)) else 1)
        raise
    if comm.is_root and "not_held" in res:
        print(f"{args.scene}: not held at {res['not_held']['temperature_K']:g} K: {res['not_held']['reason']}")
    elif comm.is_root:
        key = "E_GPa" if res["kind"] == "tension" else "measured_m_s"
        ranks = f", {comm.size} MPI ranks" if comm.size > 1 else ""
        print(f"{args.scene}: {key} = {res[key]:.4g} ({res['elements']} elements{ranks}, {res['wall_s']:.1f} s)")
    return 0
