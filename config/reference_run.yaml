# The tight full-coupling reference of the default pipeline: config/config.yaml with 64-atom samples
# relaxed to an absolute 1e-6 eV/Å in every macro step (no relative tolerance).
#   snakemake --cores 2 all --configfile config/reference_run.yaml
# The default's headline numbers are checked against this run (benchmarks/time_vs_error.py).
reference: config/reference/silicon.yaml   # targets and macroscale references, with sources
potential: config/potentials/paper_table2.tersoff   # the paper's Table 2 set, reported beside ours
targets:
  source: tabulated   # the paper's Table 1 (its ref. [25]); `pyscf` computes them by periodic DFT (config/dft.yaml)
threads: 2
fit:
  starts: 200        # random L-BFGS-B starts (seeded)
  seed: 0
  keep: 10           # k best distinct candidates handed to the stability screen
  workers: 2
dem:
  seed: 1              # random lattice orientation of every element (each element is a grain)
  dt_safety: 0.5       # macro time step = 0.5 x CFL limit
  sample: {cells: 2, fmax_eV_A: 1.0e-6, fmax_rel: null}   # 64-atom samples, absolute tolerance only
  coupling: {mode: full}
  scenes:   # the paper's six (priority 1: they run before the finite-strain scenes of issues 17, 18)
    tension_384:       {kind: tension, cells: [4, 4, 4], size_nm: [40, 40, 40], priority: 1}
    tension_384_large: {kind: tension, cells: [4, 4, 4], size_nm: [80, 80, 80], priority: 1}
    tension_3072:      {kind: tension, cells: [8, 8, 8], size_nm: [80, 80, 80], priority: 1}
    plate: {kind: plate, cells: [40, 4, 4], size_nm: [400, 40, 40], ramp_elements: 12, priority: 1}
    rod:   {kind: rod,   cells: [40, 4, 4], size_nm: [400, 40, 40], ramp_elements: 20, priority: 1}
    shear: {kind: shear, cells: [40, 4, 4], size_nm: [400, 40, 40], ramp_elements: 12, priority: 1}
    # single crystal, x along [100] (issue 17): finite-strain uniaxial stress to +8 % against LAMMPS, and a
    # 300 m/s plate shock against Rankine-Hugoniot (a single crystal's plane wave is 1-D: a thin mesh suffices)
    crystal_tension_100: {kind: tension, cells: [2, 2, 2], size_nm: [20, 20, 20], grains: single, orientation: [1, 0, 0], path: monotonic, strain_max: 0.08, increments: 8}
    shock_100: {kind: plate, cells: [40, 2, 2], size_nm: [400, 20, 20], grains: single, orientation: [1, 0, 0], velocity_m_s: 300, ramp_elements: 12, front: momentum}
    tension_finite_poly:     {kind: tension, cells: [3, 3, 3], size_nm: [30, 30, 30], path: monotonic, strain_max: 0.05, increments: 5, seed: 7}
    compression_finite_poly: {kind: tension, cells: [3, 3, 3], size_nm: [30, 30, 30], path: monotonic, strain_max: -0.05, increments: 5, seed: 7}
    shock_poly: {kind: plate, cells: [24, 3, 3], size_nm: [240, 30, 30], ramp_elements: 8, velocity_m_s: 300.0, front: momentum}
stability:
  candidates: 5        # the 5 best distinct fit candidates (and the paper's set, for comparison)
  steps: 10000         # 10 ps at 1 fs, 300 K, NVE, 4x4x4 cells, four boundary conditions
  temperature: 300.0
  loss_tolerance_abs: 1.0e-10   # exact fits (loss ~1e-25) are interchangeable by loss: transferability decides
  lazy: false          # the full screen: every candidate's MD, the paper's set's too (the default screens lazily)
