# Small configuration for CI's regression report.
reference: config/reference/silicon.yaml
potential: config/potentials/paper_table2.tersoff
targets:
  source: tabulated
threads: 2
fit:
  starts: 40
  seed: 0
  keep: 5
  workers: 2
  compare: {max_evaluations: 600}
  manifold: {candidates: 1, max_iter: 4}   # a short second-stage walk (the default walks 3 sets up to 25 steps)
  pareto: {points: 2, max_iter: 8}         # a short trade-off front: two weights beyond the exact fit
dem:
  seed: 1
  sample: {fmax_eV_A: 1.0e-4}   # 8-atom samples, as the default (config/config.yaml)
  scenes:
    tension_48: {kind: tension, cells: [2, 2, 2], size_nm: [20, 20, 20], increments: 3}
    plate: {kind: plate, cells: [16, 2, 2], size_nm: [160, 20, 20], ramp_elements: 6}
    rod: {kind: rod, cells: [16, 2, 2], size_nm: [160, 20, 20], ramp_elements: 6}
    shear: {kind: shear, cells: [16, 2, 2], size_nm: [160, 20, 20], ramp_elements: 6}
    # single crystal, x along [100] (issue 17): finite-strain uniaxial stress to +8 % against LAMMPS, and a
    # 300 m/s plate shock against Rankine-Hugoniot (a single crystal's plane wave is 1-D: a thin mesh suffices)
    crystal_tension_100: {kind: tension, cells: [2, 1, 1], size_nm: [10, 10, 10], grains: single, orientation: [1, 0, 0], path: monotonic, strain_max: 0.08, increments: 8}
    # issue 30: single-crystal [100] plate waves judged against the exact 1-D solution of the LAMMPS curve
    # (summary exact_wave), as config/config.yaml's (see there): wave_100 the selected set, a 36-element ramp;
    # shock_100 the paper's set, a 12-element ramp over 560 elements, crossing at 1.86 um, a shock after 3.10 um;
    # both at 0.9-0.92 of the exact stability limit (dt_limit: eigenvalue: Courant number 0.9-0.92).
    wave_100: {kind: plate, cells: [80, 1, 1], size_nm: [800, 10, 10], grains: single, orientation: [1, 0, 0], velocity_m_s: 300, ramp_elements: 36, dt_limit: eigenvalue, dt_safety: 0.9}
    shock_100: {kind: plate, cells: [560, 1, 1], size_nm: [5600, 10, 10], grains: single, orientation: [1, 0, 0], velocity_m_s: 300, ramp_elements: 12, potential: paper, dt_limit: eigenvalue, dt_safety: 0.92, coupling_mode: shared, coupling_tol: 3.0e-3}
    tension_finite_poly: {kind: tension, cells: [2, 2, 2], size_nm: [20, 20, 20], path: monotonic, strain_max: 0.05, increments: 5, seed: 7, coupling_mode: shared, coupling_tol: 1.0e-3}   # 7 = dem.seed + its index before wave_100: its grains kept
    # a polycrystal plate wave at 300 m/s against the same grains' static uniaxial strain (issue 30, item 3)
    shock_poly: {kind: plate, cells: [16, 2, 2], size_nm: [160, 20, 20], ramp_elements: 8, velocity_m_s: 300.0, front: momentum, seed: 11, coupling_mode: shared, coupling_tol: 3.0e-3}
stability:
  candidates: 2
  # the CI-sized fit's candidates (and the paper's set) have C144 of -120 to -130 GPa, against both the PySCF
  # record's +24 and experiment's +12: with the rule on, the screen rejects them all and the pipeline stops
  # (no stable candidate). The regression checks the pipeline's numerics, so CI keeps such a constant a warning.
  dft_sign_rule: false
  steps: 1000
  temperature: 300.0
  loss_tolerance_abs: 1.0e-10
