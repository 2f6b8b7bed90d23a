"""Stress tests of numerical stability (results in results/benchmarks/stability.json).

- time step swept up to and past the CFL limit: instability is detected by energy growth and
  stops the run with DivergenceError (never silent NaNs); the same about the exact limit 2/ω_max
  (dt_limit 'eigenvalue'): stable just below it, unstable just above;
- long runs: energy drift over 10⁴ macro steps with the linear law, and a long run with samples;
- large strain: uniaxial tension of one sample up to its instability (the stress peak);
- sample relaxations that do not converge are counted per element.
"""

from __future__ import annotations

import time

import numpy as np

from msdem.dem.mesh import box_mesh
from msdem.dem.model import DEM, DivergenceError, LinearElasticLaw

LINEAR = LinearElasticLaw.isotropic(160e9, 0.22, 2329.0)


def _random_vibration(dem, seed=0):
    state = dem.initial_state()
    rng = np.random.default_rng(seed)
    state.velocities = rng.normal(size=state.velocities.shape)
    state.velocities -= np.average(state.velocities, axis=0, weights=dem.mass)
    dem.evaluate(state)
    return state


def _free_vibration(dem, steps: int, row: dict) -> dict:
    """`row` with the outcome of `steps` Verlet steps of free vibration from random node velocities:
    stable (and the energy ratio) or unstable (energy past 10× its start: the step and message)."""
    state = _random_vibration(dem)
    e0 = dem.kinetic_energy(state) + dem.strain_energy(state)
    dem.energy_limit_J = 10.0 * e0
    try:
        for _ in range(steps):
            dem.verlet_step(state)
        row.update(stable=True, steps=steps, energy_ratio=(dem.kinetic_energy(state) + dem.strain_energy(state)) / e0)
    except DivergenceError as exc:
        row.update(stable=False, steps=state.step, message=str(exc))
    return row


def cfl_sweep(factors=(0.5, 0.8, 0.9, 0.95, 1.0, 1.05, 1.2, 1.5, 2.0), steps=2000, cells=(4, 4, 4)) -> list[dict]:
    """Free vibration from random node velocities (all modes excited) at dt = factor x the CFL estimate."""
    out = []
    for f in factors:
        mesh = box_mesh(cells, (40e-9,) * 3, periodic=(True, True, True))
        dem = DEM(mesh, LINEAR, dt_safety=f, check_cfl=False)
        out.append(_free_vibration(dem, steps, {"factor": f, "dt_s": dem.dt, "dt_cfl_s": dem.dt_cfl}))
    return out


def eigenvalue_limit_sweep(factors=(0.9, 0.98, 1.02, 1.1), steps=2000, meshes=None) -> list[dict]:
    """`cfl_sweep` with dt = factor × the exact limit 2/ω_max (DEM dt_limit 'eigenvalue') on a 1-D plate
    chain ([24, 1, 1], periodic y and z) and a 3-D periodic box ([3, 3, 3]): stable below 1, unstable
    above (random node velocities excite every mode; instability shows as energy growth past 10×). Also
    the altitude estimate over the exact limit, the head room dt_limit 'eigenvalue' takes."""
    meshes = meshes or {"plate_24x1x1": box_mesh((24, 1, 1), (240e-9, 10e-9, 10e-9), periodic=(False, True, True)),
                        "box_3x3x3": box_mesh((3, 3, 3), (30e-9,) * 3, periodic=(True, True, True))}
    out = []
    for name, mesh in meshes.items():
        altitude = DEM(mesh, LINEAR).dt_cfl
        for f in factors:
            dem = DEM(mesh, LINEAR, dt_safety=f, check_cfl=False, dt_limit="eigenvalue")
            out.append(_free_vibration(dem, steps, {"mesh": name, "factor": f, "dt_s": dem.dt,
                                                    "dt_eigenvalue_s": dem.dt_cfl,
                                                    "altitude_over_eigenvalue": altitude / dem.dt_cfl}))
    return out


def _relative_energy_history(dem, state, steps: int):
    """Verlet steps recording (kinetic + strain energy) / initial − 1; returns it and the start time."""
    e0 = dem.kinetic_energy(state) + dem.strain_energy(state)
    rel = np.empty(steps)
    t0 = time.perf_counter()
    for k in range(steps):
        dem.verlet_step(state)
        rel[k] = (dem.kinetic_energy(state) + dem.strain_energy(state)) / e0 - 1
    return rel, t0


def long_run_linear(steps=10_000, dt_safety=0.5, cells=(3, 3, 3)) -> dict:
    mesh = box_mesh(cells, (30e-9,) * 3, periodic=(True, True, True))
    dem = DEM(mesh, LINEAR, dt_safety=dt_safety)
    state = _random_vibration(dem)
    rel, t0 = _relative_energy_history(dem, state, steps)
    n = steps // 10
    return {"steps": steps, "dt_safety": dt_safety, "max_abs_rel_energy_error": float(np.max(np.abs(rel))),
            "drift_first_to_last_tenth": float(rel[-n:].mean() - rel[:n].mean()), "wall_s": time.perf_counter() - t0}


def long_run_samples(params, steps=500, cells=(3, 3, 3), dt_safety=0.5, seed=1, fmax=1e-6) -> dict:
    """Free vibration with atomic samples: a small long-wavelength velocity field (one wavelength
    over the periodic box, 3 elements per direction), energy from the samples."""
    from msdem.properties import diamond_properties
    from msdem.scenes.setup import build_sample_law
    from msdem.scenes.spec import dem_settings

    props = diamond_properties(params)
    cubic = (props["C11"], props["C12"], props["C44"])
    settings = dem_settings({"dem": {"sample": {"fmax_eV_A": fmax}}})
    n = 6 * int(np.prod(cells))
    law = build_sample_law(params, n, settings, seed, cubic)
    size = 10e-9 * np.asarray(cells, float)
    mesh = box_mesh(cells, size, periodic=(True, True, True))
    dem = DEM(mesh, law, dt_safety=dt_safety)
    state = dem.initial_state()
    k = 2 * np.pi / size[0]
    state.velocities[:, 0] = 2.0 * np.sin(k * mesh.nodes[:, 1])
    state.velocities[:, 1] = 2.0 * np.sin(k * mesh.nodes[:, 2])
    rel, t0 = _relative_energy_history(dem, state, steps)
    m = max(1, steps // 10)
    return {"steps": steps, "elements": n, "fmax_eV_A": fmax, "max_abs_rel_energy_error": float(np.max(np.abs(rel))),
            "drift_first_to_last_tenth": float(rel[-m:].mean() - rel[:m].mean()),
            "unconverged_relaxations": int(law.unconverged.sum()), "wall_s": time.perf_counter() - t0}


def large_strain(params, max_strain=0.70, step=0.02, rotation=None, fmax=1e-5) -> dict:
    """Uniaxial strain of one 64-atom sample along x (lateral strains zero) in steps, warm-started.

    Reported: the stress curve, the softening limit (the first strain where the tangent modulus
    stops falling, i.e. the intrinsic instability of the bonds), the stress there, the global
    peak, and relaxations that did not converge (counted, the run goes on). Beyond ~40 % along
    [100] the nearest-neighbour bonds (2.35 Å at rest) enter the R ± D cutoff zone of the
    Tersoff potential and the cutoff function's derivative makes the stress rise again, a known
    artefact of the short Tersoff cutoff, not physics.
    """
    from msdem.sample.factory import make_backend
    from msdem.sample.state import SampleSettings

    rot = np.eye(3) if rotation is None else rotation
    settings = SampleSettings.from_config(cells=2, fmax_eV_A=fmax, max_steps=20000)  # 64 atoms
    batch = make_backend(params, rot[None], settings, device="cpu", a_A=None, seed=0)
    strains, stress, unconverged = [], [], 0
    for e in np.arange(step, max_strain + 1e-12, step):
        out = batch.relax(np.diag([1.0 + e, 1.0, 1.0])[None])
        strains.append(float(e))
        stress.append(float(out["stress_GPa"][0, 0, 0]))
        unconverged += int(not out["converged"][0])
    s = np.array(stress)
    tangent = np.diff(np.concatenate([[0.0], s])) / step
    k = next((i for i in range(1, len(tangent)) if tangent[i] >= tangent[i - 1]), len(tangent) - 1)
    peak = int(np.argmax(s))
    return {"strain": strains, "stress_xx_GPa": stress, "tangent_GPa": tangent.tolist(),
            "softening_limit_strain": strains[k - 1], "softening_limit_stress_GPa": stress[k - 1],
            "peak_stress_GPa": stress[peak], "peak_strain": strains[peak], "unconverged_relaxations": unconverged,
            "behaviour": "stress rises with a falling tangent modulus up to the softening limit; past it the Tersoff "
                         "cutoff zone (R - D < r < R + D) is reached and the stress rises spuriously; the run "
                         "continues and counts relaxations that do not converge"}
