# msdem default configuration: the paper-sized pipeline (Symmetry 2021, 13, 219), fast settings.
reference: config/reference/silicon.yaml   # targets and macroscale references, with sources
potential: config/potentials/paper_table2.tersoff   # the paper's Table 2 set, reported beside ours
targets:
  source: tabulated   # the paper's Table 1 (its ref. [25]); `pyscf` computes them by periodic DFT (config/dft.yaml)
threads: 2
fit:
  # random L-BFGS-B starts (seeded): start i does not depend on the total, and the walk starts from the
  # first two distinct exact fits (starts 0 and 3 with the default m = 1; 18 and 24 with m = 3, which needs
  # 25 or more), so 20 starts give the 40-start run's walked candidates, and so its best.tersoff (measured
  # byte for byte: docs/physics.md "Number of starts"; reference_run.yaml: 200), with 2430 loss evaluations
  # instead of 5535. fit.fixed.m: 1 is the schema's default (third-order elasticity, issue 29: config/README.md)
  starts: 20
  seed: 0
  keep: 10           # k best distinct candidates handed to the stability screen
  workers: 2
dem:
  seed: 1              # random lattice orientation of every element (each element is a grain)
  dt_safety: 0.5       # macro time step = 0.5 x CFL limit
  # 8-atom samples (n = 1): at 0 K and homogeneous D a sample keeps the lattice periodicity, and n = 1
  # gives n = 2's stresses to round-off at 1/8 of the cost; relaxed by FIRE to 1e-4 eV/Å or 1e-3 of the
  # force the strain induces, from the predicted inner coordinates. Tight reference: config/reference_run.yaml
  sample: {cells: 1, fmax_eV_A: 1.0e-4}
  coupling: {mode: full}
  scenes:   # the paper's six first (priority >= 1; the longest first: tension_3072, then shear and rod, so
            # the 1-thread scenes pack well on two cores), then the finite-strain scenes of issues 17 and 18,
            # of which the long ones (shock_poly, shock_100, crystal_tension_100 with its 15 s LAMMPS reference)
            # at priority 1, beside the paper's: at 0 they ran last, one core idle in the pipeline's tail
            # The 0 K scenes run the shared response database (dem.coupling shared, tol 1e-3 of the element's
            # stress): against full coupling at these settings, benchmarks/scene_modes.py (docs/performance.md)
            # measured their E, nu and wave speeds within a few 1e-4 relative at a fraction of the time; full
            # coupling (config/reference_run.yaml, config/ci.yaml, tension_poly6_0K) relaxes every sample every step
    tension_384:       {kind: tension, cells: [4, 4, 4], size_nm: [40, 40, 40], priority: 1, coupling_mode: shared, coupling_tol: 1.0e-3}
    tension_384_large: {kind: tension, cells: [4, 4, 4], size_nm: [80, 80, 80], priority: 1, coupling_mode: shared, coupling_tol: 1.0e-3}
    tension_3072:      {kind: tension, cells: [8, 8, 8], size_nm: [80, 80, 80], priority: 3, coupling_mode: shared, coupling_tol: 1.0e-3}   # the longest first
    plate: {kind: plate, cells: [40, 4, 4], size_nm: [400, 40, 40], ramp_elements: 12, priority: 1, coupling_mode: shared, coupling_tol: 1.0e-3}
    rod:   {kind: rod,   cells: [40, 4, 4], size_nm: [400, 40, 40], ramp_elements: 20, priority: 2, coupling_mode: shared, coupling_tol: 1.0e-3}
    shear: {kind: shear, cells: [40, 4, 4], size_nm: [400, 40, 40], ramp_elements: 12, priority: 2, coupling_mode: shared, coupling_tol: 1.0e-3}
    # single crystal, x along [100] (issue 17): finite-strain uniaxial stress to +8 % against LAMMPS, and a
    # 300 m/s plate shock against Rankine-Hugoniot (a single crystal's plane wave is 1-D: a thin mesh suffices)
    crystal_tension_100: {kind: tension, cells: [2, 2, 2], size_nm: [20, 20, 20], grains: single, orientation: [1, 0, 0], path: monotonic, strain_max: 0.08, increments: 8, coupling_mode: shared, coupling_tol: 1.0e-3, priority: 1}
    # issue 30: single-crystal [100] plate waves judged against the exact 1-D solution of the LAMMPS curve
    # (summary exact_wave). Both run at 0.9-0.92 of the exact stability limit (dt_limit: eigenvalue, h/c_L on
    # this 1-D mesh: Courant number 0.9-0.92, where the altitude estimate gives 0.32 at dt_safety 0.5), which
    # cancels most of the lumped mesh's dispersion (docs/physics.md). wave_100: the selected set at 300 m/s,
    # a 36-element ramp (the linear law on this mesh within 0.008 % of c0 at the levels 0.25/0.5/0.75, paper
    # set; 0.03 % at Courant 0.32); its characteristics cross only after ~5 um, so it stays a simple wave.
    # shock_100: the paper's set (beta_100 +2.63), a 12-element ramp: characteristics cross at 1.86 um, the
    # ramp is absorbed by 3.10 um, the shock runs on to the last probe at 4.2 um (4 probes), judged against
    # Rankine-Hugoniot; its levels over its simple-wave phase (2 ramp lengths to X*/3), the linear law there
    # within 0.07 % (a 3-element ramp at Courant 0.32 gave +0.19/-0.44/-0.89 %: msdem/scenes/wave_compare.py).
    wave_100: {kind: plate, cells: [80, 1, 1], size_nm: [800, 10, 10], grains: single, orientation: [1, 0, 0], velocity_m_s: 300, ramp_elements: 36, dt_limit: eigenvalue, dt_safety: 0.9, coupling_mode: shared, coupling_tol: 1.0e-3}
    shock_100: {kind: plate, cells: [560, 1, 1], size_nm: [5600, 10, 10], grains: single, orientation: [1, 0, 0], velocity_m_s: 300, ramp_elements: 12, potential: paper, dt_limit: eigenvalue, dt_safety: 0.92, coupling_mode: shared, coupling_tol: 3.0e-3, priority: 1}
    # The finite-strain scenes below couple through the shared response database (issue 34): tol 1e-3
    # for the tensions (3e-3 let the quasi-static loop circle on its piecewise law: 5600 macro steps
    # against 655), 3e-3 for the shocks; within 0.1 % of full at the tight reference, measured
    # (benchmarks/time_vs_error.py, docs/data/time_vs_error*.json).
    # finite strain in the polycrystal (issue 18): tension and compression to 5 % (monotonic path;
    # the same grains (seed 7); secant/tangent modulus and the 1 % departure from linear in summary.json)
    # and a 300 m/s plate wave
    tension_finite_poly:     {kind: tension, cells: [3, 3, 3], size_nm: [30, 30, 30], path: monotonic, strain_max: 0.05, increments: 5, seed: 7, coupling_mode: shared, coupling_tol: 1.0e-3}
    compression_finite_poly: {kind: tension, cells: [3, 3, 3], size_nm: [30, 30, 30], path: monotonic, strain_max: -0.05, increments: 5, seed: 7, coupling_mode: shared, coupling_tol: 1.0e-3}
    # shock_poly: 48 x 3 x 3 with a 24-element ramp at 0.9 of the eigenvalue limit: the linear law within
    # 0.033 % of the mesh's static c0 at every level (24 x 3 x 3, 8-element ramp, altitude step: -0.65/-0.91/-0.25 %)
    shock_poly: {kind: plate, cells: [48, 3, 3], size_nm: [480, 30, 30], ramp_elements: 24, velocity_m_s: 300.0, front: momentum, seed: 11, dt_limit: eigenvalue, dt_safety: 0.9, coupling_mode: shared, coupling_tol: 3.0e-3, priority: 1}   # seed 11 as before (dem.seed + its index before wave_100)
    # thermal samples (issue 31): a 6-grain polycrystal (10 nm) in tension at 300 K and 900 K, 64-atom samples
    # (BAOAB Langevin, 0.5 ps windows, a(T) found at the start, the samples' own constants at T measured beside
    # it), and the same mesh and grains at 0 K (8-atom samples: at 0 K n = 2's stresses). The 900 K scene with
    # the default run's selected set: a(900 K) 5.46838 +- 0.00023 A, noise/signal 0.175 (limit 0.25), 21 s wall
    # a job; for a selected set whose 64-atom crystal does not hold at 900 K (the paper's Table 2) the scene writes
    # the reason instead of a result, and the report names it.
    tension_poly6_0K:   {kind: tension, cells: [1, 1, 1], size_nm: [10, 10, 10], strain_max: 2.0e-3, stabilize_steps: 4, seed: 31}
    # priority 2: among the longest scenes (15-20 s of one core), started beside rod and shear so that short jobs
    # fill the end (at priority 0 the 300 K scene ran last, alone, for 15 s of a cold run)
    tension_poly6_300K: {kind: tension, cells: [1, 1, 1], size_nm: [10, 10, 10], strain_max: 2.0e-3, stabilize_steps: 4, seed: 31, temperature_K: 300.0, sample_cells: 2, priority: 2}
    tension_poly6_900K: {kind: tension, cells: [1, 1, 1], size_nm: [10, 10, 10], strain_max: 2.0e-3, stabilize_steps: 4, seed: 31, temperature_K: 900.0, sample_cells: 2, priority: 2}
stability:
  candidates: 2        # the 2 walked fit candidates (fit.manifold, best held-out first) and the paper's set, for comparison
  # lazy screen (default): phonons + transferability of all three, MD only where it can change the winner
  # (the paper's set fails statically: its MD is "not run"); stability.lazy: false runs all 15 MD runs
  steps: 10000         # 10 ps at 1 fs, 4x4x4 cells: 2 ps Langevin then 8 ps NVE; 300 K x four BCs + 1500 K bulk
  temperature: 300.0
  loss_tolerance_abs: 1.0e-10   # exact fits (loss ~1e-25) are interchangeable by loss: transferability decides
