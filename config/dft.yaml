# Targets from PySCF periodic DFT (LDA) instead of the paper's Table 1: `pip install -e .[dft]`.
reference: config/reference/silicon.yaml   # targets and macroscale references, with sources
potential: config/potentials/paper_table2.tersoff   # the paper's Table 2 set, reported beside ours
targets:
  source: pyscf
  pyscf:               # the default setting (msdem/targets/pyscf_dft.py), written out
    xc: lda,vwn
    basis: gth-dzvp
    pseudo: gth-pade
    kmesh: [3, 3, 3]   # Γ-centred
    ecut: 40           # Hartree (FFT mesh 23^3 at a = 5.43 Å)
    conv_tol: 1.0e-9   # Hartree
    a_guess: 5.43      # Å
    n_volumes: 7
    max_volume_strain: 0.06
    n_strains: 2
    max_strain: 0.02
    symmetry: true     # negative strains as mirror / two-fold-axis images of the positive ones
    convergence:       # second setting, reported beside the first in metadata.convergence
      basis: gth-tzvp
      kmesh: [4, 4, 4]
threads: 2
nonlinear_references:
  # all three curves on Fermi-Dirac occupations at k_B T for T = 300 K (the experiment's): past -2.5 % along
  # [111] the insulating 6^3 SCFs did not converge (one converged to a broken-symmetry state), and the insulating
  # 8^3 SCF of [100] -10 % did not either; where the gap is open the smearing moved the stress by 8e-5 GPa
  # (measured on 3^3, [100] +2.5 %; a record written with this setting keeps that check)
  curve_smearing_Ha: {"100": 0.00095, "111": 0.00095, "110": 0.00095}
  # the constants on 8^3, checked against 6^3 and decided by 10^3: on 6^3 C111 moved by -17.7 GPa to 8^3 (the
  # 10 GPa tolerance; 6^3 against 4^3 was -40.9), on 8^3 by -8.5 to 10^3 (every constant within 10: passes).
  # Measured cost: 8 SCFs at 8^3 (about 230 s each here, 2 threads) and 10 at 10^3 (385-770 s, 455 s typical)
  toec_kmesh: 8
  toec_kmesh_fine: 10
# the rest as in config/config.yaml
fit: {starts: 200, seed: 0, keep: 10, workers: 2}
dem:
  seed: 1
  dt_safety: 0.5
  sample: {cells: 1, fmax_eV_A: 0.0001}   # 8-atom samples, as config/config.yaml
  coupling: {mode: full}
  scenes:
    tension_384:
      kind: tension
      cells: [4, 4, 4]
      size_nm: [40, 40, 40]
    tension_384_large:
      kind: tension
      cells: [4, 4, 4]
      size_nm: [80, 80, 80]
    tension_3072:
      kind: tension
      cells: [8, 8, 8]
      size_nm: [80, 80, 80]
    plate:
      kind: plate
      cells: [40, 4, 4]
      size_nm: [400, 40, 40]
      ramp_elements: 12
    rod:
      kind: rod
      cells: [40, 4, 4]
      size_nm: [400, 40, 40]
      ramp_elements: 20
    shear:
      kind: shear
      cells: [40, 4, 4]
      size_nm: [400, 40, 40]
      ramp_elements: 12
stability: {candidates: 5, steps: 10000, temperature: 300.0, loss_tolerance_abs: 1.0e-10}
