"""Compile numba's sample kernels once, before the first scene (`msdem dem-compile`, rule dem_compile).

A scene process loads the kernels of msdem/sample/engine.py from numba's on-disk cache (`cache=True`,
in the package's __pycache__); in a fresh clone that cache is empty, and the first scene spent about
65 s compiling while the second core waited (2-thread scenes) or both scenes compiled the same
kernels side by side (1-thread scenes). This stage runs one tiny tension and one tiny plate wave with
the config's sample settings (the same code path, so the same argument types and specializations as a
scene) on the paper's Table 2 set, early, on a core the stability screen leaves free, and records how
long that took: a second run in the same tree only loads the cache (a few seconds).
"""

from __future__ import annotations

import time

import numpy as np

#: cubic constants (GPa) of the tiny compile runs: the paper's Table 2 set as LAMMPS gives them (its
#: Table 1 'calculated' column); they only size the time step and the wave's window, no result uses them
COMPILE_CUBIC_GPA = (165.6, 63.4, 78.1)
COMPILE_A0_A = 5.432


def compile_scene_kernels(config: dict) -> dict:
    """Run a 6-element tension and a 384-element plate wave through the scene code; returns the wall
    times and numba's cache settings (for results/dem/numba_cache.json)."""
    import numba

    from msdem.polycrystal import cubic_polycrystal
    from msdem.scenes.core import run_tension, run_wave, wave_speeds
    from msdem.scenes.setup import build_sample_law
    from msdem.scenes.spec import dem_settings
    from msdem.tersoff.params import PAPER_TABLE2

    dem = dem_settings(config)
    from msdem.scenes.spec import scene_coupling, scene_sample

    # the pipeline's `dem` stage config has no scenes (results/config/dem.yaml: the scenes' shared settings),
    # so without scenes every kernel family is compiled: the scenes that need them then find them on disk
    thermal = [name for name, sc in dem["scenes"].items() if scene_sample(dem, sc)["temperature_K"] > 0]
    shared = any(scene_coupling(dem, sc)["mode"] == "shared" for sc in dem["scenes"].values())
    if not dem["scenes"]:
        thermal, shared = ["(no scenes named)"], True
    dem = {**dem, "sample": {**dem["sample"], "temperature_K": 0.0}}  # the static kernels; thermal ones below
    if dem["backend"] != "cpu":
        return {"backend": dem["backend"], "compiled": [], "wall_s": 0.0,
                "note": "the CUDA back end compiles its own kernels in each scene (not cached on disk)"}
    t0 = time.perf_counter()
    law = build_sample_law(PAPER_TABLE2, 6, dem, 0, COMPILE_CUBIC_GPA, a_A=COMPILE_A0_A)
    run_tension(law, (1, 1, 1), (5.0, 5.0, 5.0), strain_max=1e-3, increments=1, max_stabilize_steps=3)
    t_tension = time.perf_counter() - t0
    law = build_sample_law(PAPER_TABLE2, 6 * 16 * 2 * 2, dem, 0, COMPILE_CUBIC_GPA, a_A=COMPILE_A0_A)
    sc = cubic_polycrystal(*COMPILE_CUBIC_GPA)["self_consistent"]  # as run_scene sizes a plate wave's window
    speed = wave_speeds(sc["B_GPa"], sc["G_GPa"], sc["E_GPa"], law.density_kg_m3)["plate"]
    run_wave(law, "plate", (16, 2, 2), (80.0, 10.0, 10.0), velocity_m_s=1.0, ramp_elements=2.0,
             expected_speed_m_s=speed)
    compiled = ["tension", "plate"]
    if shared:  # the response database's kernels (msdem/dem/response_db.py): the tiny tension once more
        law = build_sample_law(PAPER_TABLE2, 6, {**dem, "coupling": {**dem["coupling"], "mode": "shared"}}, 0,
                               COMPILE_CUBIC_GPA, a_A=COMPILE_A0_A)
        run_tension(law, (1, 1, 1), (5.0, 5.0, 5.0), strain_max=1e-3, increments=1, max_stabilize_steps=3)
        # its stored states' exact tangents and starts (msdem.nonlinear_kernels.relaxed_tangents), which a
        # 1e-3 tension may not ask for
        law._exact_start(np.tile(np.eye(3) + 1e-3 * np.diag([1.0, 0.0, 0.0]), (6, 1, 1)), np.arange(6))
        from msdem.nonlinear import relaxed_tangent_mandel

        relaxed_tangent_mandel(PAPER_TABLE2, COMPILE_A0_A, np.zeros((1, 6)), shift=True, evals=True)
        from msdem.dem.response_db import canonical_states, greedy_cover

        eye = np.eye(3)[None]
        canonical_states(eye, eye, eye, np.zeros((1, 3, 3)), np.zeros((1, 6, 6)), np.empty((1, 6)), np.empty((1, 6, 6)))
        greedy_cover(np.zeros((2, 6)), np.ones(2))
        compiled.append("shared")
    if thermal:  # the thermal samples' MD kernels (msdem/sample/thermal.py): one short 64-atom window
        from msdem.crystal import diamond_fractional
        from msdem.sample.thermal import ThermalSample, ThermalSettings

        win = ThermalSettings(temperature_K=300.0, dt_fs=1.0, damping_fs=100.0, equilibration_steps=10,
                              production_steps=20, record_every=5, max_blocks=2, skin_A=1.0)
        ThermalSample.new(PAPER_TABLE2, diamond_fractional(2), 2 * COMPILE_A0_A * np.eye(3), win, seed=0,
                          sample_id=0).run(warn=False)
        compiled.append("thermal")
    return {"backend": "cpu", "compiled": compiled, "wall_s": time.perf_counter() - t0,
            "tension_s": t_tension, "numba": numba.__version__,
            "cache_dir": numba.config.CACHE_DIR or "the package's __pycache__ folders"}
