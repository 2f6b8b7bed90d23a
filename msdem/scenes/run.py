"""Run one DEM scene from the config and write results/dem/<scene>/{summary.json, <scene>.nc}."""

from __future__ import annotations

import logging
import time
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from msdem.dem.checkpoint import Checkpointer
from msdem.errors import InputError
from msdem.io_utils import atomic_write_json
from msdem.scenes.spec import (check_scene, check_thermal_scene, dem_settings, is_crystal_scene, is_finite_amplitude,
                               scene_constants, scene_coupling, scene_sample)
from msdem.units import GPA_PA

log = logging.getLogger(__name__)


def linear_mesh_moduli(mesh, rotations, cubic_gpa) -> dict:
    """E_GPa and nu of the scene's own mesh and orientations with each element's rotated cubic C
    (static, msdem.dem.homogenize): what a quasi-static tension with these grains must give."""
    from msdem.dem.homogenize import uniaxial_moduli
    from msdem.elasticity import rotated_cubic_stiffness_pa

    res = uniaxial_moduli(mesh, rotated_cubic_stiffness_pa(cubic_gpa, rotations))
    return {"E_GPa": res["E_GPa"], "nu": res["nu"]}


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
    from msdem.scenes.core import run_tension, run_wave, wave_speeds
    from msdem.scenes.setup import build_sample_law, scene_setup
    from msdem.tersoff.params import TersoffParams

    comm = comm or SerialComm()
    if Path(outdir).exists() and not Path(outdir).is_dir():  # before the run, not at its first write
        raise InputError(f"--outdir {outdir}: exists and is not a folder")
    dem = dem_settings(config)
    if scene not in dem["scenes"]:
        raise InputError(f"dem.scenes: unknown scene {scene!r}; configured: {sorted(dem['scenes'])}")
    sc = dem["scenes"][scene]
    check_scene(sc, scene)
    check_thermal_scene(sc, scene, dem)
    # the scene's own temperature_K, sample_cells, coupling_mode and coupling_tol
    dem = {**dem, "sample": scene_sample(dem, sc), "coupling": scene_coupling(dem, sc)}
    thermal = dem["sample"]["temperature_K"] > 0
    if checkpoint_every is None:
        checkpoint_every = dem["checkpoint_every"]
    if sc["potential"] == "paper" and config.get("potential") and Path(potential).resolve() != Path(config["potential"]).resolve():
        raise InputError(f"dem.scenes.{scene}.potential: 'paper' needs --potential {config['potential']} (got {potential})")
    params = TersoffParams.from_lammps(potential)
    if properties is None:
        from msdem.properties import diamond_properties

        properties = diamond_properties(params)
    props = scene_constants(properties)
    cubic = (props["C11"], props["C12"], props["C44"])
    bounds = cubic_polycrystal(*cubic)  # Voigt, Reuss, Hill, Hashin-Shtrikman, self-consistent
    cells = tuple(int(c) for c in sc["cells"])
    if seed is None:  # every scene its own orientations (the paper randomizes each experiment independently)
        seed = int(sc["seed"]) if sc["seed"] is not None else dem["seed"] + list(dem["scenes"]).index(scene)
    t0 = time.perf_counter()
    setup = scene_setup(sc, seed, comm, dem["parallel"]["exchange"])  # mesh, element owners, rotations: once
    mesh, rotations = setup.mesh, setup.rotations
    if vtu and comm.exchange == "halo" and comm.size > 1:
        raise InputError("--vtu: dem.parallel.exchange is 'halo', where no rank holds all vertices; use 'allreduce'")
    from msdem.sample.thermal_expansion import CrystalNotHeld

    try:
        law = build_sample_law(params, setup.n_elements, dem, seed, cubic, comm, a_A=props["a0"], rotations=rotations)
    except CrystalNotHeld as exc:  # a physical outcome of the potential at T: reported, not a failed pipeline
        return _not_held(scene, sc, dem, seed, potential, params, setup.n_elements, str(exc), outdir, comm,
                         time.perf_counter() - t0)
    linear_mesh = linear_mesh_moduli(mesh, rotations, cubic) if sc["kind"] == "tension" else None
    thermal_record = thermal_noise_check(sc, scene, law, mesh, cubic, linear_mesh) if thermal else None
    setup_s = time.perf_counter() - t0
    theory_bounds = {name: wave_speeds(b["B_GPa"], b["G_GPa"], b["E_GPa"], law.density_kg_m3)
                     for name, b in bounds.items()}
    theory = theory_bounds["self_consistent"]
    kind = sc["kind"]
    from msdem.dem.checkpoint import fingerprint

    outdir = Path(outdir)
    layout = (comm.size, comm.partition) if comm.size > 1 else ()  # a serial run's checkpoint is the same either way
    scheduled = {k: v for k, v in sc.items() if k != "priority"}  # the job's priority changes no result
    key = fingerprint(scheduled, dem["sample"], dem["coupling"], dem["dt_safety"], seed, Path(potential).read_text(), *layout)
    ckpt = (_TimedCheckpointer(outdir / "checkpoint.pkl", checkpoint_every, key, resume, comm, started=t0)
            if checkpoint_every or resume else None)
    dt_safety = scene_dt_safety(sc, dem)
    common = {"dt_safety": dt_safety, "dt_limit": sc["dt_limit"], "checkpoint": ckpt, "comm": comm}
    from msdem.sample.cauchy_born import progress_callback, scene_monitor

    monitor = scene_monitor(law, params, a_A=law.batch.a_A)  # the states the elements visit (issue 30; a(T) when thermal)
    if ckpt is not None:  # saved and resumed with the run
        ckpt.monitor = monitor
    if kind == "tension":
        from msdem.scenes.core import tension_path

        common["progress"] = progress_callback(monitor, law.batch, tension_path(sc["strain_max"], sc["increments"],
                                                                                sc["path"]))
        res = run_tension(law, cells, sc["size_nm"], strain_max=sc["strain_max"], increments=sc["increments"],
                          deform_steps=sc["deform_steps"], stabilize_steps=sc["stabilize_steps"],
                          max_stabilize_steps=sc["max_stabilize_steps"], residual_force_rel=sc["residual_force_rel"],
                          kinetic_energy_rel=sc["kinetic_energy_rel"], damping=sc["damping"], path=sc["path"],
                          mesh=mesh, stress_noise_pa=thermal_record.pop("stress_noise_pa") if thermal else None,
                          **common)
    else:
        expected = theory[kind]
        common["progress"] = progress_callback(monitor, law.batch)
        if sc["grains"] == "single" and kind == "plate":  # the crystal's own small-amplitude speed
            from msdem.scenes.lammps_reference import longitudinal_modulus_gpa

            expected = float(np.sqrt(longitudinal_modulus_gpa(cubic, sc["orientation"]) * 1e9 / law.density_kg_m3))
        res = run_wave(law, kind, cells, sc["size_nm"], velocity_m_s=sc["velocity_m_s"],
                       travel_fraction=sc["travel_fraction"], ramp_elements=sc["ramp_elements"],
                       expected_speed_m_s=expected, vtu_dir=(outdir / "vtu") if vtu else None, front=sc["front"],
                       mesh=mesh, **common)
        monitor.observe(res["macro_steps"], 1.0, law.batch.strain_ref)  # the final state
    counts = comm.sum(np.array([law.relaxations, law.unconverged.sum(), (law.unconverged > 0).sum()],
                               dtype=float)).astype(int)
    per_rank = comm.gather_rows(np.array([law.batch.total_steps * law.batch.n_atoms]))  # load balance
    from msdem.sample.backend import sample_flags_summary

    flags = sample_flags_summary(law.batch)  # finite-strain flags, summed over the ranks
    flag_counts = comm.sum(np.array([flags[k] for k in sorted(flags)], dtype=float)).astype(int)
    summary = {
        "scene": scene, "kind": kind, "elements": res["elements"], "seed": seed, "potential": str(potential),
        "scene_potential": sc["potential"],
        "coupling": dem["coupling"], "sample": dem["sample"], "backend": dem["backend"],
        "a0_A": props["a0"], "density_kg_m3": law.density_kg_m3, "bounds": bounds, "theory_m_s": theory,
        "theory_bounds_m_s": theory_bounds,
        "relaxations": int(counts[0]), "unconverged_relaxations": int(counts[1]),
        "unconverged_elements": int(counts[2]), "atom_steps": int(per_rank.sum()), "mpi_ranks": comm.size,
        "atom_steps_per_rank": [int(x) for x in per_rank],
        **{k: int(c) for k, c in zip(sorted(flags), flag_counts)},
        "dt_s": res["dt_s"], "dt_cfl_s": res["dt_cfl_s"], "macro_steps": res["macro_steps"],
        "resumed_from_step": res["resumed_from_step"],
        "wall_s": ckpt.elapsed_s() if ckpt else time.perf_counter() - t0, "setup_s": setup_s,
        "earlier_wall_s": ckpt.earlier_s if ckpt else 0.0,  # of the runs this one resumed (up to their last save)
    }
    if thermal:
        summary["thermal"] = thermal_summary(law, thermal_record, comm)
        if kind == "tension" and law.batch.settings.thermal.constants_ps > 0:
            summary["thermal"].update(thermal_constants_record(law.batch, params, mesh, rotations, seed, sc))
    cb = monitor.summary()
    if "cauchy_born_unstable_elements" in cb:  # summed over the ranks (the first element: this rank's)
        cb["cauchy_born_unstable_elements"] = int(comm.sum(np.array([cb["cauchy_born_unstable_elements"]], float))[0])
    summary.update(cb)
    summary.update(zip(law.work_counters(), comm.sum(np.array([*law.work_counters().values()], float)).astype(int).tolist()))
    crystal = is_crystal_scene(sc)
    if crystal:
        summary["orientation"] = [int(c) for c in sc["orientation"]]
        ref = _crystal_reference(sc, params, lammps_reference)
    if kind == "tension":
        summary.update({k: res[k] for k in ("E_GPa", "nu", "lateral_stress_max_GPa", "hysteresis_GPa",
                                            "steps_per_increment", "unstabilized_increments", "path",
                                            "strain", "stress_xx_GPa", "lateral_strain")})
        summary["linear_mesh"] = linear_mesh
        summary.update({k: res[k] for k in ("E_error_GPa", "E_fit_error_GPa", "nu_error") if k in res})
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
        log.info("%s: the linear-law rerun (same mesh, orientations, dt and drive, each element's rotated cubic C)",
                 scene)
        with _log_prefix("msdem.scenes.core", "linear-law rerun: "):
            lin = linear_wave(law, cubic, kind, cells, sc["size_nm"], velocity_m_s=sc["velocity_m_s"],
                              travel_fraction=sc["travel_fraction"], ramp_elements=sc["ramp_elements"],
                              expected_speed_m_s=expected, dt_safety=dt_safety, dt_limit=sc["dt_limit"],
                              comm=comm, front=sc["front"], mesh=mesh)
        if lin["dt_s"] != res["dt_s"]:
            raise RuntimeError(f"{scene}: the linear rerun took dt {lin['dt_s']} s, the scene {res['dt_s']} s")
        summary.update({"linear_reference_m_s": lin["measured_m_s"],
                        "linear_reference_rel": res["measured_m_s"] / lin["measured_m_s"] - 1.0,
                        "linear_reference_wall_s": time.perf_counter() - t1,
                        "velocity_m_s": float(sc["velocity_m_s"]), "strain_behind_front": res["strain_behind_front"],
                        "front": sc["front"], "half_amplitude_m_s": res["half_amplitude_m_s"],
                        # a diagnostic of the momentum balance (Rankine–Hugoniot by construction), not a validation
                        "momentum_balance_m_s": res["momentum_front_m_s"]})
        if crystal:
            summary.update(_shock_summary(sc, ref, cubic, law.density_kg_m3, res["measured_m_s"]))
            from msdem.scenes.wave_compare import scene_comparison  # the validation: the exact 1-D solution

            try:
                summary["exact_wave"] = scene_comparison(res, lin, ref, density_kg_m3=law.density_kg_m3,
                                                         piston_m_s=float(sc["velocity_m_s"]))
            except ValueError as exc:  # e.g. characteristics folding twice (several shocks): no single reference
                log.warning("%s: no exact 1-D comparison: %s", scene, exc)
                summary["exact_wave"] = None
                summary["exact_wave_unavailable"] = str(exc)
        elif kind == "plate" and is_finite_amplitude(sc) and comm.is_root:  # a polycrystal's reference:
            from msdem.scenes.uniaxial_strain import scene_reference  # the same grains' static σ_xx(ε)

            summary["uniaxial_strain_reference"] = scene_reference(
                sc, res, lin, mesh=mesh, rotations=rotations, params=params, dem=dem, seed=seed, cubic_gpa=cubic,
                a_A=props["a0"], theory_plate_m_s=theory["plate"])
    if comm.is_root:  # the others computed the same vertex history; only their samples differ
        outdir.mkdir(parents=True, exist_ok=True)
        from msdem.scenes.netcdf import scene_attributes, write_tension_nc, write_wave_nc

        attrs = scene_attributes(scene=scene, sc=sc, dem=dem, seed=seed, potential=potential, params=params)
        (write_tension_nc if kind == "tension" else write_wave_nc)(outdir / f"{scene}.nc", res, attrs)
        atomic_write_json(outdir / "summary.json", summary)
    comm.barrier()  # no rank removes its checkpoint before the outputs exist
    if ckpt is not None:
        ckpt.clear()
    return summary


def _not_held(scene, sc, dem, seed, potential, params, elements, reason, outdir, comm, wall_s) -> dict:
    """The outputs of a thermal scene whose samples' crystal does not hold at its temperature (no a(T)): the
    summary names the reason (the report's thermal section shows it), the netCDF file holds the attributes."""
    log.warning("%s: %s", scene, reason)
    summary = {"scene": scene, "kind": sc["kind"], "elements": int(elements), "seed": seed, "potential": str(potential),
               "scene_potential": sc["potential"], "sample": dem["sample"], "wall_s": wall_s,
               "not_held": {"temperature_K": float(dem["sample"]["temperature_K"]),
                            "atoms": 8 * int(dem["sample"]["cells"]) ** 3, "reason": reason}}
    if comm.is_root:
        import xarray as xr

        from msdem.io_utils import atomic_write_netcdf
        from msdem.scenes.netcdf import scene_attributes

        outdir = Path(outdir)
        outdir.mkdir(parents=True, exist_ok=True)
        attrs = scene_attributes(scene=scene, sc=sc, dem=dem, seed=seed, potential=potential, params=params)
        atomic_write_netcdf(xr.Dataset(attrs={**attrs, "not_held": reason}), outdir / f"{scene}.nc")
        atomic_write_json(outdir / "summary.json", summary)
    comm.barrier()
    return summary


def thermal_noise_check(sc: dict, scene: str, law, mesh, cubic, linear_mesh) -> dict:
    """A thermal scene's expected stress noise against its signal (issue 31 item 4), refused in one line with
    the numbers where the noise exceeds dem.sample.thermal.max_noise_to_signal of it.

    Noise: one window's error of an element's stress, σ_inst·sqrt(2 τ_int / W) with σ_inst and τ_int measured
    on the sample at a(T) (`ThermalSampleBatch.window_error_GPa`), over the elements that carry the signal:
    tension σ_xx of the volume average (all elements), waves the component the front carries (xx; xy for
    shear) over one x-layer of the mesh (E / cells_x elements: a probe plane). Signal: tension one
    increment's stress E·Δε (E of the same mesh and grains with the 0 K relaxed cubic C); waves the stress
    behind the front ρ·c·|v0| (c the scene's expected speed, as `run_scene` sizes the run)."""
    from msdem.dem.mesh import tet_volumes
    from msdem.polycrystal import cubic_polycrystal
    from msdem.scenes.core import wave_speeds

    batch = law.batch
    err = batch.window_error_GPa()
    vol = tet_volumes(mesh.vertex_positions())
    cfg = batch.settings.thermal
    if sc["kind"] == "tension":
        comp, delta = (0, 0), abs(sc["strain_max"]) / sc["increments"]
        signal = linear_mesh["E_GPa"] * delta
        noise = err[comp] * float(np.sqrt(np.sum(vol**2)) / vol.sum())
        what = f"one increment of {delta:.3g} x E {linear_mesh['E_GPa']:.1f} GPa over {mesh.n_elements} elements"
    else:
        comp = (0, 1) if sc["kind"] == "shear" else (0, 0)
        b = cubic_polycrystal(*cubic)["self_consistent"]
        c = wave_speeds(b["B_GPa"], b["G_GPa"], b["E_GPa"], law.density_kg_m3)[sc["kind"]]
        signal = law.density_kg_m3 * c * abs(sc["velocity_m_s"]) / GPA_PA
        layer = max(1, mesh.n_elements // int(sc["cells"][0]))
        noise = err[comp] / np.sqrt(layer)
        what = f"rho c v0 at {sc['velocity_m_s']:g} m/s, c {c:.0f} m/s, over the {layer} elements of one x-layer"
    ratio = float(noise / signal)
    window_ps = batch.window.production_steps * batch.window.dt_fs * 1e-3
    record = {"temperature_K": batch.settings.temperature_K, "atoms": batch.n_atoms, "a_T_A": batch.a_A,
              "a_T_error_A": batch.lattice.a_error_A, "a0_static_A": batch.lattice.a0_static_A,
              "lattice_pressure_GPa": batch.lattice.pressure_GPa,
              "lattice_pressure_error_GPa": batch.lattice.pressure_error_GPa,
              "lattice_history": [list(h) for h in batch.lattice.history],
              "stress_inst_GPa": list(batch.lattice.stress_inst_GPa), "tau_int_fs": list(batch.lattice.tau_int_fs),
              "window_ps": window_ps, "window_error_GPa": err.tolist(), "noise_GPa": float(noise),
              "signal_GPa": float(signal), "noise_to_signal": ratio, "max_noise_to_signal": cfg.max_noise_to_signal,
              "signal": what}
    log.info("%s: thermal samples (%d atoms, %g K, a(T) %.6f A): expected stress noise %.3g GPa against the "
             "signal %.3g GPa (%s): %.3g", scene, batch.n_atoms, batch.settings.temperature_K, batch.a_A, noise,
             signal, what, ratio)
    if ratio > cfg.max_noise_to_signal:
        raise InputError(f"dem.scenes.{scene}: thermal stress noise {noise:.3g} GPa ({batch.n_atoms}-atom samples at "
                         f"{batch.settings.temperature_K:g} K, {window_ps:g} ps windows: sigma_inst "
                         f"{batch.lattice.stress_inst_GPa[0 if comp == (0, 0) else 5]:.3g} GPa) is "
                         f"{ratio:.2f} of the signal {signal:.3g} GPa ({what}), above "
                         f"dem.sample.thermal.max_noise_to_signal = {cfg.max_noise_to_signal:g}: a longer window_ps, "
                         "larger samples or a larger signal")
    record["stress_noise_pa"] = np.broadcast_to(err * GPA_PA, (batch.n_samples, 3, 3)).copy()
    return record


def thermal_summary(law, record: dict, comm) -> dict:
    """summary.json's `thermal` block: the noise check's record (`thermal_noise_check`), the samples' mean
    kinetic temperature in their last windows and the windows whose block errors were unreliable."""
    batch = law.batch
    parts = comm.sum(np.array([batch.temperature.sum(), batch.n_samples, batch.windows, batch.unreliable_windows],
                              float))
    return {**{k: v for k, v in record.items() if k != "stress_noise_pa"},
            "mean_temperature_K": float(parts[0] / parts[1]), "windows": int(parts[2]),
            "unreliable_block_windows": int(parts[3]), "md_steps": int(batch.total_steps)}


def thermal_constants_record(batch, params, mesh, rotations, seed: int, sc: dict) -> dict:
    """The samples' own isothermal C11, C12, C44 at the scene's T and a(T) (msdem.sample.thermal_constants; four
    runs of equilibration_ps + constants_ps from the streams (seed + CONSTANTS_STREAM, 0..3)), and from them the
    self-consistent estimate (with errors), the same mesh and grains with that linear law, and that law's spread over
    other orientation draws of the grains (`grain_sampling_spread`): what the scene's E and nu are judged against
    (issue 31)."""
    from msdem.sample.thermal_constants import isothermal_constants, self_consistent_with_error

    cfg = batch.settings.thermal
    settings = batch.window.replace(equilibration_steps=cfg.steps(cfg.equilibration_ps),
                                    production_steps=cfg.steps(cfg.constants_ps), max_blocks=20)
    c = isothermal_constants(params, cells=batch.n_cells, a_A=batch.a_A, settings=settings,
                             strain=cfg.constants_strain, seed=int(seed) + CONSTANTS_STREAM)
    cubic_t = tuple(c[k][0] for k in ("C11", "C12", "C44"))
    return {"constants_GPa": {k: v[0] for k, v in c.items()}, "constants_error_GPa": {k: v[1] for k, v in c.items()},
            "constants_ps": cfg.constants_ps, "constants_strain": cfg.constants_strain,
            "self_consistent": self_consistent_with_error(*cubic_t, [c[k][1] for k in ("C11", "C12", "C44")]),
            "linear_mesh": linear_mesh_moduli(mesh, rotations, cubic_t),
            "grain_sampling": grain_sampling_spread(sc, mesh, cubic_t, seed)}


GRAIN_DRAWS = 64
GRAIN_STREAM = 3_000_017
"""Offset of the grain-sampling draws' orientation seeds: none of a scene's own (dem.seed + its index, or its seed)."""


def grain_sampling_spread(sc: dict, mesh, cubic_gpa, seed: int, draws: int = GRAIN_DRAWS) -> dict:
    """The standard deviation of E and ν of the scene's mesh with the linear law `cubic_gpa` over `draws` other
    orientation draws of its grains (seeds GRAIN_STREAM + seed·draws + k): the statistical error of a finite random
    polycrystal against the self-consistent estimate of an infinite one, which its own orientations' linear law
    (`linear_mesh_moduli`) is one draw of."""
    from msdem.scenes.setup import element_rotations

    rows = np.array([[m["E_GPa"], m["nu"]] for m in
                     (linear_mesh_moduli(mesh, element_rotations(sc, mesh, GRAIN_STREAM + int(seed) * draws + k), cubic_gpa)
                      for k in range(draws))])
    return {"E_std_GPa": float(rows[:, 0].std(ddof=1)), "nu_std": float(rows[:, 1].std(ddof=1)), "draws": int(draws),
            "E_mean_GPa": float(rows[:, 0].mean()), "nu_mean": float(rows[:, 1].mean())}


CONSTANTS_STREAM = 2_000_003
"""Offset of the constants runs' seed from the scene's: their streams are none of the elements' or a(T)'s."""


def scene_dt_safety(sc: dict, dem: dict) -> float:
    """The scene's time-step fraction: its own dt_safety where set, dem.dt_safety otherwise."""
    return float(dem["dt_safety"] if sc.get("dt_safety") is None else sc["dt_safety"])


class _TimedCheckpointer(Checkpointer):
    """A Checkpointer whose saved state carries the scene's wall time so far (`elapsed_wall_s`), so
    a resumed scene reports the whole run's: the earlier runs' up to their last save plus this one's;
    and, once `monitor` is set, the Cauchy-Born monitor's record of the states visited so far."""

    def __init__(self, *args, started: float):
        super().__init__(*args)
        self.started, self.earlier_s, self.monitor = started, 0.0, None

    def elapsed_s(self) -> float:
        return self.earlier_s + time.perf_counter() - self.started

    def save(self, state: dict) -> None:
        extra = {"cauchy_born_monitor": self.monitor.state_dict()} if self.monitor is not None else {}
        super().save({**state, "elapsed_wall_s": self.elapsed_s(), **extra})

    def load(self):
        state = super().load()
        if state is not None:  # a checkpoint written before it carried the time: this run's only
            self.earlier_s = float(state.get("elapsed_wall_s", 0.0))
            if self.monitor is not None and "cauchy_born_monitor" in state:
                self.monitor.load_state_dict(state["cauchy_born_monitor"])
        return state


@contextmanager
def _log_prefix(logger: str, prefix: str):
    """Within the block, `logger`'s messages start with `prefix` (a rerun's lines told from the scene's)."""

    class Prefix(logging.Filter):
        def filter(self, record):
            record.msg = prefix + str(record.msg)
            return True

    target, flt = logging.getLogger(logger), Prefix()
    target.addFilter(flt)
    try:
        yield
    finally:
        target.removeFilter(flt)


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
