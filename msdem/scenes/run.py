"""Run one DEM scene from the config and write results/dem/<scene>/{summary.json, <scene>.nc}."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np

from msdem.errors import InputError
from msdem.io_utils import atomic_write_json, atomic_write_netcdf

log = logging.getLogger(__name__)



def dem_settings(config: dict) -> dict:
    """The config's `dem` block, validated, every absent key (scene entries included) at its schema default."""
    from msdem.config import block_settings

    return block_settings(config.get("dem"), "dem")


def scene_constants(properties) -> dict:
    """a0 (Å), C11, C12, C44 (GPa) of the potential from `msdem properties --output` JSON (a path or
    its dict); the pipeline passes results/properties/best.json, so a scene imports no JAX."""
    from msdem.config import load_json

    props = load_json(properties, "properties JSON") if not isinstance(properties, dict) else properties
    missing = [k for k in ("a0", "C11", "C12", "C44") if not isinstance(props.get(k), (int, float))]
    if missing:
        raise InputError(f"{properties if not isinstance(properties, dict) else 'properties'}: "
                         f"no number for {missing[0]!r} (expected the JSON of `msdem properties --output`)")
    return {k: float(props[k]) for k in ("a0", "C11", "C12", "C44")}


def check_scene(sc: dict, scene: str) -> None:
    """The checks of a scene entry the schema cannot state (one InputError line naming the key)."""
    from msdem.scenes.orientation import check_orientation

    key = f"dem.scenes.{scene}"
    if sc["grains"] == "single":
        check_orientation(sc["orientation"], f"{key}.orientation")
    if sc["kind"] == "tension":
        if sc["strain_max"] == 0:
            raise InputError(f"{key}.strain_max: 0 applies no strain")
        if sc["path"] == "sweep" and sc["strain_max"] < 0:
            raise InputError(f"{key}.strain_max: {sc['strain_max']} < 0 needs path: monotonic "
                             "(the sweep goes to +strain_max and back to -strain_max)")
    elif sc["velocity_m_s"] == 0:
        raise InputError(f"{key}.velocity_m_s: 0 drives no wave")


def is_crystal_scene(sc: dict) -> bool:
    """A single-crystal scene with a LAMMPS reference: tension, or a plate wave above 1 m/s (a shock)."""
    return sc["grains"] == "single" and (sc["kind"] == "tension" or (sc["kind"] == "plate"
                                                                     and abs(sc["velocity_m_s"]) > 1.0))


def crystal_scene_names(config: dict) -> list[str]:
    """The config's scenes that `is_crystal_scene` (each gets a LAMMPS reference)."""
    return [name for name, sc in dem_settings(config)["scenes"].items() if is_crystal_scene(sc)]


def element_rotations(sc: dict, mesh, seed: int) -> np.ndarray:
    """(E, 3, 3) lattice rotation of every element of a scene: `grains: random` one random grain per
    element; `grains: voronoi` seeded Voronoi grains of about `elements_per_grain` elements, one
    random orientation each (msdem.dem.mesh.voronoi_grains); `grains: single` one crystal with
    `orientation` [h, k, l] along x (msdem.scenes.orientation)."""
    from msdem.crystal import random_rotations
    from msdem.dem.mesh import voronoi_grains

    if sc["grains"] == "random":
        return random_rotations(mesh.n_elements, seed)
    if sc["grains"] == "single":
        from msdem.scenes.orientation import orientation_rotation

        return np.repeat(orientation_rotation(sc["orientation"])[None], mesh.n_elements, axis=0)
    grain = voronoi_grains(mesh, sc["elements_per_grain"], seed)
    return random_rotations(int(grain.max()) + 1, seed)[grain]


def linear_mesh_moduli(mesh, rotations, cubic_gpa) -> dict:
    """E_GPa and nu of the scene's own mesh and orientations with each element's rotated cubic C
    (static, msdem.dem.homogenize): what a quasi-static tension with these grains must give."""
    from msdem.dem.coupling import cubic_stiffness_pa
    from msdem.dem.homogenize import rotate_stiffness, uniaxial_moduli

    res = uniaxial_moduli(mesh, rotate_stiffness(cubic_stiffness_pa(*cubic_gpa), rotations))
    return {"E_GPa": res["E_GPa"], "nu": res["nu"]}


def build_sample_law(params, n_elements: int, dem: dict, seed: int, cubic_gpa, comm=None, a_A=None,
                     rotations=None):
    """The elements' samples (this rank's share of them when distributed: the orientations are drawn
    for all elements from one stream, so a distributed run has the serial run's samples); `a_A` the
    potential's a0 (None: searched for by the sample back end); `rotations` (E, 3, 3) of all elements
    (None: one random grain per element from `seed`)."""
    from msdem.crystal import random_rotations
    from msdem.dem.coupling import SampleLaw
    from msdem.dem.parallel import SerialComm

    comm = comm or SerialComm()
    if rotations is None:
        rotations = random_rotations(n_elements, seed)
    rotations = np.asarray(rotations)[comm.owned(n_elements)]
    s = dem["sample"]
    kwargs = dict(n_cells=int(s["cells"]), a_A=a_A, fmax_eV_A=float(s["fmax_eV_A"]), skin_A=float(s["skin_A"]),
                  predict=bool(s["predict"]), fmax_rel=None if s["fmax_rel"] is None else float(s["fmax_rel"]),
                  fmax_floor_eV_A=float(s["fmax_floor_eV_A"]), perturb_A=float(s["perturb_A"]), seed=int(seed),
                  sample_ids=comm.owned(n_elements),
                  cutoff_zone_max_bonds=int(s["cutoff_zone_max_bonds"]))
    if dem["backend"] == "cuda":
        from msdem.sample.cuda import CudaSampleBatch

        if comm.size > 1:  # one rank per GPU: the node-local rank picks its device
            from numba import cuda

            from msdem.dem.parallel import device_for_rank

            cuda.select_device(device_for_rank(comm, len(cuda.gpus)))
        batch = CudaSampleBatch(params, rotations, **kwargs)
    else:
        from msdem.sample import SampleBatch

        batch = SampleBatch(params, rotations, **kwargs)
    c = dem["coupling"]
    return SampleLaw(batch, cubic_gpa, mode=c["mode"], tol=float(c["tol"]), error_rel=float(c["error_rel"]),
                     tangent_max_strain=float(c["tangent_max_strain"]), element_ids=comm.owned(n_elements))


def run_scene(config: dict, scene: str, potential: str, outdir, seed: int | None = None,
              checkpoint_every: int | None = None, resume: bool = False, vtu: bool = False, comm=None,
              properties=None, lammps_reference=None) -> dict:
    """Run one scene; with `comm` (msdem.dem.parallel) the elements are split over the ranks and
    only rank 0 writes the outputs. `properties`: the potential's `msdem properties` JSON (path or
    dict; the pipeline's results/properties/best.json); None computes them here (imports JAX).
    `checkpoint_every` None: the config's dem.checkpoint_every. `lammps_reference`: a crystal
    scene's `msdem crystal-reference` JSON (path or dict); None computes it here (LAMMPS)."""
    from msdem.dem.parallel import SerialComm
    from msdem.polycrystal import cubic_polycrystal
    from msdem.scenes.core import run_tension, run_wave, scene_mesh, wave_speeds
    from msdem.tersoff.params import TersoffParams

    comm = comm or SerialComm()
    dem = dem_settings(config)
    if scene not in dem["scenes"]:
        raise InputError(f"dem.scenes: unknown scene {scene!r}; configured: {sorted(dem['scenes'])}")
    sc = dem["scenes"][scene]
    check_scene(sc, scene)
    if checkpoint_every is None:
        checkpoint_every = dem["checkpoint_every"]
    params = TersoffParams.from_lammps(potential)
    if properties is None:
        from msdem.properties import diamond_properties

        properties = diamond_properties(params)
    props = scene_constants(properties)
    cubic = (props["C11"], props["C12"], props["C44"])
    bounds = cubic_polycrystal(*cubic)  # Voigt, Reuss, Hill, Hashin-Shtrikman, self-consistent
    cells = tuple(int(c) for c in sc["cells"])
    n_elements = 6 * int(np.prod(cells))
    if seed is None:  # every scene its own orientations (the paper randomizes each experiment independently)
        seed = int(sc["seed"]) if sc["seed"] is not None else dem["seed"] + list(dem["scenes"]).index(scene)
    t0 = time.perf_counter()
    mesh = scene_mesh(sc["kind"], cells, sc["size_nm"])
    comm.configure(mesh, dem["parallel"]["exchange"])  # element owners (rcb needs the mesh) and the force exchange
    if vtu and comm.exchange == "halo" and comm.size > 1:
        raise InputError("--vtu: dem.parallel.exchange is 'halo', where no rank holds all vertices; use 'allreduce'")
    rotations = element_rotations(sc, mesh, seed)
    law = build_sample_law(params, n_elements, dem, seed, cubic, comm, a_A=props["a0"], rotations=rotations)
    setup_s = time.perf_counter() - t0
    theory_bounds = {name: wave_speeds(b["B_GPa"], b["G_GPa"], b["E_GPa"], law.density_kg_m3)
                     for name, b in bounds.items()}
    theory = theory_bounds["self_consistent"]
    kind = sc["kind"]
    from msdem.dem.checkpoint import Checkpointer, fingerprint

    outdir = Path(outdir)
    layout = (comm.size, comm.partition) if comm.size > 1 else ()  # a serial run's checkpoint is the same either way
    scheduled = {k: v for k, v in sc.items() if k != "priority"}  # the job's priority changes no result
    key = fingerprint(scheduled, dem["sample"], dem["coupling"], dem["dt_safety"], seed, Path(potential).read_text(), *layout)
    ckpt = (Checkpointer(outdir / "checkpoint.pkl", checkpoint_every, key, resume, comm)
            if checkpoint_every or resume else None)
    common = {"dt_safety": dem["dt_safety"], "checkpoint": ckpt, "comm": comm}
    if kind == "tension":
        res = run_tension(law, cells, sc["size_nm"], strain_max=sc["strain_max"], increments=sc["increments"],
                          deform_steps=sc["deform_steps"], stabilize_steps=sc["stabilize_steps"],
                          max_stabilize_steps=sc["max_stabilize_steps"], residual_force_rel=sc["residual_force_rel"],
                          kinetic_energy_rel=sc["kinetic_energy_rel"], damping=sc["damping"], path=sc["path"],
                          **common)
    else:
        expected = theory[kind]
        if sc["grains"] == "single" and kind == "plate":  # the crystal's own small-amplitude speed
            from msdem.scenes.lammps_reference import longitudinal_modulus_gpa

            expected = float(np.sqrt(longitudinal_modulus_gpa(cubic, sc["orientation"]) * 1e9 / law.density_kg_m3))
        res = run_wave(law, kind, cells, sc["size_nm"], velocity_m_s=sc["velocity_m_s"],
                       travel_fraction=sc["travel_fraction"], ramp_elements=sc["ramp_elements"],
                       expected_speed_m_s=expected, vtu_dir=(outdir / "vtu") if vtu else None, front=sc["front"],
                       **common)
    counts = comm.sum(np.array([law.relaxations, law.unconverged.sum(), (law.unconverged > 0).sum()],
                               dtype=float)).astype(int)
    per_rank = comm.gather_rows(np.array([law.batch.total_steps * law.batch.n_atoms]))  # load balance
    from msdem.sample.backend import sample_flags_summary

    flags = sample_flags_summary(law.batch)  # finite-strain flags, summed over the ranks
    flag_counts = comm.sum(np.array([flags[k] for k in sorted(flags)], dtype=float)).astype(int)
    summary = {
        "scene": scene, "kind": kind, "elements": res["elements"], "seed": seed, "potential": str(potential),
        "coupling": dem["coupling"], "sample": dem["sample"], "backend": dem["backend"],
        "a0_A": props["a0"], "density_kg_m3": law.density_kg_m3, "bounds": bounds, "theory_m_s": theory,
        "theory_bounds_m_s": theory_bounds,
        "relaxations": int(counts[0]), "unconverged_relaxations": int(counts[1]),
        "unconverged_elements": int(counts[2]), "atom_steps": int(per_rank.sum()), "mpi_ranks": comm.size,
        "atom_steps_per_rank": [int(x) for x in per_rank],
        **{k: int(c) for k, c in zip(sorted(flags), flag_counts)},
        "dt_s": res["dt_s"], "dt_cfl_s": res["dt_cfl_s"], "macro_steps": res["macro_steps"],
        "resumed_from_step": res["resumed_from_step"],
        "wall_s": time.perf_counter() - t0, "setup_s": setup_s,
    }
    summary.update(zip(law.work_counters(), comm.sum(np.array([*law.work_counters().values()], float)).astype(int).tolist()))
    crystal = is_crystal_scene(sc)
    if crystal:
        summary["orientation"] = [int(c) for c in sc["orientation"]]
        ref = _crystal_reference(sc, params, lammps_reference)
    if kind == "tension":
        summary.update({k: res[k] for k in ("E_GPa", "nu", "lateral_stress_max_GPa", "hysteresis_GPa",
                                            "steps_per_increment", "unstabilized_increments", "path",
                                            "strain", "stress_xx_GPa", "lateral_strain")})
        summary["linear_mesh"] = linear_mesh_moduli(mesh, rotations, cubic)
        if res["path"] == "monotonic":  # finite strain: secant / tangent modulus, 1 % departure from the
            from msdem.scenes.moduli import modulus_curves  # same mesh and grains with the linear law

            summary.update(modulus_curves(res["strain"], res["stress_xx_GPa"], summary["linear_mesh"]["E_GPa"]))
        if crystal:
            from msdem.scenes.lammps_reference import compare_curves

            cmp = compare_curves(res["strain"], res["stress_xx_GPa"], ref)
            summary.update({k: cmp[k] for k in ("lammps_max_abs_GPa", "lammps_max_rel")})
    else:
        summary.update({"measured_m_s": res["measured_m_s"], "probe_x_m": res["probe_x_m"],
                        "arrival_s": res["arrival_s"]})
        # the same mesh, orientations, dt and drive with each element's rotated relaxed cubic C: what
        # the samples add to linear elasticity (physical nonlinearity and the method's own errors)
        from msdem.scenes.linear_reference import linear_wave

        t1 = time.perf_counter()
        lin = linear_wave(law, cubic, kind, cells, sc["size_nm"], velocity_m_s=sc["velocity_m_s"],
                          travel_fraction=sc["travel_fraction"], ramp_elements=sc["ramp_elements"],
                          expected_speed_m_s=expected, dt_safety=dem["dt_safety"], comm=comm, front=sc["front"])
        if lin["dt_s"] != res["dt_s"]:
            raise RuntimeError(f"{scene}: the linear rerun took dt {lin['dt_s']} s, the scene {res['dt_s']} s")
        summary.update({"linear_reference_m_s": lin["measured_m_s"],
                        "linear_reference_rel": res["measured_m_s"] / lin["measured_m_s"] - 1.0,
                        "linear_reference_wall_s": time.perf_counter() - t1,
                        "velocity_m_s": float(sc["velocity_m_s"]), "strain_behind_front": res["strain_behind_front"],
                        "front": sc["front"], "half_amplitude_m_s": res["half_amplitude_m_s"],
                        "momentum_front_m_s": res["momentum_front_m_s"]})
        if crystal:
            summary.update(_shock_summary(sc, ref, cubic, law.density_kg_m3, res["measured_m_s"]))
    if comm.is_root:  # the others computed the same vertex history; only their samples differ
        outdir.mkdir(parents=True, exist_ok=True)
        (_write_tension_nc if kind == "tension" else _write_wave_nc)(outdir / f"{scene}.nc", res)
        atomic_write_json(outdir / "summary.json", summary)
    comm.barrier()  # no rank removes its checkpoint before the outputs exist
    if ckpt is not None:
        ckpt.clear()
    return summary


def _crystal_reference(sc: dict, params, lammps_reference) -> dict:
    """The scene's LAMMPS curve: loaded (a path or dict, checked to be this scene's) or computed."""
    from msdem.config import load_json
    from msdem.scenes.lammps_reference import scene_reference

    if lammps_reference is None:
        return scene_reference(sc, params)
    ref = lammps_reference if isinstance(lammps_reference, dict) else load_json(lammps_reference, "LAMMPS reference")
    want = "uniaxial stress" if sc["kind"] == "tension" else "uniaxial strain"
    if list(ref.get("orientation", [])) != list(sc["orientation"]) or ref.get("mode") != want:
        raise InputError(f"{lammps_reference if not isinstance(lammps_reference, dict) else 'lammps_reference'}: "
                         f"a {ref.get('mode')} curve along {ref.get('orientation')}, the scene needs {want} "
                         f"along {list(sc['orientation'])}")
    return ref


def _shock_summary(sc: dict, ref: dict, cubic, density_kg_m3: float, measured_m_s: float) -> dict:
    """Rankine–Hugoniot front speed and strain from the LAMMPS uniaxial-strain curve, and the
    small-amplitude speed √(C'_xxxx/ρ0) of the orientation (the rotated relaxed cubic C)."""
    from msdem.scenes.lammps_reference import longitudinal_modulus_gpa, rankine_hugoniot

    rh = rankine_hugoniot(ref["strain"], ref["stress_xx_GPa"], density_kg_m3, float(sc["velocity_m_s"]))
    linear = float(np.sqrt(longitudinal_modulus_gpa(cubic, sc["orientation"]) * 1e9 / density_kg_m3))
    return {"rankine_hugoniot_m_s": rh["shock_m_s"], "rankine_hugoniot_rel": measured_m_s / rh["shock_m_s"] - 1.0,
            "rankine_hugoniot_strain": rh["strain"], "linear_m_s": linear}


def _write_tension_nc(path, res):
    import xarray as xr

    ds = xr.Dataset(
        {"stress_xx": ("increment", np.array(res["stress_xx_GPa"])),
         "stress_lateral": ("increment", np.array(res["stress_lateral_GPa"])),
         "volume_change": ("increment", np.array(res["volume_change"]))},
        coords={"strain": ("increment", np.array(res["strain"]))},
        attrs={"title": "quasi-static tension, periodic along x", "conventions": "CF-1.8",
               "E_GPa": res["E_GPa"], "nu": res["nu"]})
    ds["stress_xx"].attrs = {"long_name": "volume-averaged stress xx", "units": "GPa"}
    ds["stress_lateral"].attrs = {"long_name": "volume-averaged lateral stress (yy+zz)/2", "units": "GPa"}
    ds["volume_change"].attrs = {"long_name": "relative volume change V/V0 - 1", "units": "1"}
    ds["strain"].attrs = {"long_name": "applied engineering strain along x", "units": "1"}
    atomic_write_netcdf(ds, path)


def _write_wave_nc(path, res):
    import xarray as xr

    step = max(1, len(res["times_s"]) // 400)
    frames = res["frames"]
    data = {"plane_velocity": (("time", "plane"), res["plane_velocity_m_s"][::step])}
    coords = {"time": res["times_s"][::step], "plane_x": np.array(res["plane_x_m"])}
    if frames:
        data["frame_velocity"] = (("frame", "node"), np.array([f["velocity_m_s"] for f in frames]))
        coords["frame_time"] = ("frame", np.array([f["time_s"] for f in frames]))
        coords["node_x"] = ("node", np.array(frames[0]["x_m"]))
        data.update(_frame_field_vars(frames, res.get("mesh")))
    ds = xr.Dataset(data, coords=coords, attrs={"title": f"{res['kind']} wave", "conventions": "CF-1.8",
                                                "measured_m_s": res["measured_m_s"]})
    ds["plane_velocity"].attrs = {"long_name": "plane-averaged node velocity (drive component)", "units": "m s-1"}
    ds["time"].attrs = {"long_name": "time", "units": "s"}
    ds["plane_x"].attrs = {"long_name": "x of the node plane", "units": "m"}
    if frames:
        ds["frame_velocity"].attrs = {"long_name": "node velocity (drive component) at snapshot", "units": "m s-1"}
        ds["node_x"].attrs = {"long_name": "reference x of the node", "units": "m"}
        ds["frame_time"].attrs = {"long_name": "snapshot time", "units": "s"}
        for k, attrs in FRAME_FIELD_ATTRS.items():
            if k in ds:
                ds[k].attrs = attrs
    atomic_write_netcdf(ds, path)


FRAME_FIELD_ATTRS = {
    "frame_velocity_xyz": {"long_name": "node velocity (x, y, z) at snapshot", "units": "m s-1"},
    "node_position": {"long_name": "reference position of the node", "units": "m"},
    "tet_node": {"long_name": "node indices of each tetrahedron", "units": "1"},
    "tet_shift": {"long_name": "period shift of each tetrahedron vertex (vertex = node + shift * period)",
                  "units": "1"},
    "period": {"long_name": "box period per direction (0 where not periodic)", "units": "m"},
}


def _frame_field_vars(frames, mesh) -> dict:
    """The velocity field on the body at the snapshots (all three components) and the mesh it lives
    on, so the report renders it without the config (msdem/report/fields.py); empty for frames of a
    checkpoint written before the components were kept."""
    if mesh is None or not all("velocity_xyz_m_s" in f for f in frames):
        return {}
    return {"frame_velocity_xyz": (("frame", "node", "xyz"), np.array([f["velocity_xyz_m_s"] for f in frames])),
            "node_position": (("node", "xyz"), np.asarray(mesh.nodes, float)),
            "tet_node": (("element", "vertex"), np.asarray(mesh.tets, np.int32)),
            "tet_shift": (("element", "vertex", "xyz"), np.asarray(mesh.shifts, np.int8)),
            "period": (("xyz",), np.asarray(mesh.period, float))}
