$schema: "https://json-schema.org/draft/2020-12/schema"
title: msdem workflow configuration (config/config.yaml)
description: >-
  Every key has a description and a default here (the one home of the defaults): a config file
  gives only what it changes from these defaults, which are the paper-sized pipeline's settings
  (config/config.yaml gives the defaults and its scenes). msdem.config fills the defaults in, and
  the Snakefile's msdem.config_check.check_config refuses, in one line and before any job runs,
  every value a stage would refuse. config/README.md is generated from this file (`msdem config-docs`).
type: object
additionalProperties: false
properties:
  reference:
    type: string
    default: config/reference/silicon.yaml
    description: YAML file of the reference data (the fit targets of the paper's Table 1 and the macroscale references), with sources
  potential:
    type: string
    default: config/potentials/paper_table2.tersoff
    description: LAMMPS .tersoff file reported beside the fitted potential and screened with the candidates (the paper's Table 2 set)
  targets:
    type: object
    additionalProperties: false
    default: {}
    description: the properties the fit must match
    properties:
      source:
        enum: [tabulated, pyscf]
        default: tabulated
        description: tabulated = the reference file's targets (the paper's Table 1); pyscf = computed by periodic DFT (targets.pyscf)
      pyscf:
        type: object
        additionalProperties: false
        default: {}
        description: settings of the periodic-DFT targets (used with source pyscf)
        if: {required: [mesh], properties: {mesh: {type: array}}}
        then:
          properties:
            ecut: {default: null}
        properties:
          xc:
            type: string
            default: lda,vwn
            description: PySCF/libxc LDA or GGA functional, e.g. 'lda,vwn' or 'pbe'
          basis:
            type: string
            default: gth-dzvp
            description: GTH basis set for Si, e.g. gth-szv, gth-dzvp, gth-tzvp
          pseudo:
            type: [string, "null"]
            default: null
            description: GTH pseudopotential; null = gth-pade for LDA, gth-pbe for PBE
          kmesh:
            type: array
            items: {type: integer, minimum: 1}
            minItems: 3
            maxItems: 3
            default: [3, 3, 3]
            description: Γ-centred Monkhorst–Pack k-mesh of the primitive cell
          ecut:
            type: [number, "null"]
            exclusiveMinimum: 0
            default: 40.0
            description: >-
              kinetic-energy cutoff of the FFT grid in Hartree (fixes the mesh at the a_guess cell;
              23^3 at 5.43 Å); null when a mesh is given (give ecut or mesh, not both)
          mesh:
            type: [array, "null"]
            items: {type: integer, minimum: 1}
            minItems: 3
            maxItems: 3
            default: null
            description: FFT mesh of the primitive cell (instead of ecut); null = from ecut
          conv_tol:
            type: number
            exclusiveMinimum: 0
            default: 1.0e-9
            description: SCF energy tolerance in Hartree
          a_guess:
            type: number
            exclusiveMinimum: 0
            default: 5.43
            description: lattice constant (Å) at the centre of the first E–V scan
          n_volumes:
            type: integer
            minimum: 5
            default: 7
            description: volumes on the E–V curve (Birch–Murnaghan fit)
          max_volume_strain:
            type: number
            exclusiveMinimum: 0
            maximum: 0.2
            default: 0.06
            description: the E–V volumes span Ω·(1 ± this)
          n_strains:
            type: integer
            minimum: 1
            default: 2
            description: strains on each side of zero for C′, C44⁰ and C44
          max_strain:
            type: number
            exclusiveMinimum: 0
            maximum: 0.1
            default: 0.02
            description: largest |δ| and |γ| of the strain–energy curves
          symmetry:
            type: boolean
            default: true
            description: >-
              take the negative strains as symmetry images of the positive ones (x↔y mirror for C′,
              two-fold axis along x for the shear), halving the strain SCFs
          convergence:
            type: [object, "null"]
            additionalProperties: false
            minProperties: 1
            default: null
            description: >-
              a second setting, run the same way and reported beside the primary one; its keys
              default to the primary setting's; null = none
            properties:
              basis: {type: string, description: basis set of the second setting}
              kmesh:
                type: array
                items: {type: integer, minimum: 1}
                minItems: 3
                maxItems: 3
                description: k-mesh of the second setting
              ecut: {type: number, exclusiveMinimum: 0, description: cutoff (Hartree) of the second setting}
              mesh:
                type: array
                items: {type: integer, minimum: 1}
                minItems: 3
                maxItems: 3
                description: FFT mesh of the second setting (instead of ecut)
  polytype_references:
    type: object
    additionalProperties: false
    default: {}
    description: >-
      `msdem polytype-references` (rule polytype_references, not part of `all`): PySCF sc, β-tin,
      bcc, fcc minus diamond at the targets.pyscf setting, each at its relaxed volume, the held-out
      references of config/reference/silicon_transferability.yaml
    properties:
      kmesh:
        type: integer
        minimum: 3
        default: 12
        description: n of the Γ-centred n×n×n mesh of the metallic phases (the k-check uses n − 2)
      kmesh_for:
        type: object
        additionalProperties: false
        default: {}
        description: a structure's own n, instead of kmesh (null = kmesh)
        properties:
          diamond:
            type: [integer, "null"]
            minimum: 3
            default: 10
            description: insulating diamond converges on a smaller mesh (its k6 -> k8 change, 11 meV, had sat in every check)
          sc:
            type: [integer, "null"]
            minimum: 3
            default: 14
            description: simple cubic changed by 0.040 eV/atom from k10 to k12
          beta_tin:
            type: [integer, "null"]
            minimum: 3
            default: 10
            description: β-tin's 2-atom cell at n = 12 (163 irreducible k) would take about 15 min per SCF on one core
          bcc: {type: [integer, "null"], minimum: 3, default: null, description: bcc's n}
          fcc: {type: [integer, "null"], minimum: 3, default: null, description: fcc's n}
      sigma_Ha:
        type: number
        exclusiveMinimum: 0
        default: 0.01
        description: Fermi–Dirac smearing (Hartree); energies are the σ → 0 estimate E − σS/2
      volumes:
        type: integer
        minimum: 3
        default: 3
        description: volumes per E(V) scan (fewer than 5 -> a parabola; its minimum energy is second order in the scan's asymmetry)
      volume_strain:
        type: number
        exclusiveMinimum: 0
        maximum: 0.2
        default: 0.06
        description: the scan spans V_guess·(1 ± this)
      k_tol_eV:
        type: number
        exclusiveMinimum: 0
        default: 0.025
        description: >-
          largest change of a difference from the (n − 2)-mesh for it to count as converged (eV/atom):
          10 % of the smallest LDA difference (β-tin, about 0.25), below the spread of published LDA values
  nonlinear_references:
    type: object
    additionalProperties: false
    default: {}
    description: >-
      `msdem nonlinear-references` (rule nonlinear_references, not part of `all`): PySCF relaxed third-order
      constants, B′ and uniaxial-strain curves of diamond silicon at the targets.pyscf setting
      (msdem/targets/nonlinear_dft.py), record config/reference/silicon_nonlinear_pyscf.json
    properties:
      kmesh: {type: integer, minimum: 3, default: 6, description: "n of the Γ-centred n×n×n mesh (time-reversal reduced); the k-check uses n − 2. 6: the committed record's (one SCF + stress 205-245 CPU s there, 70-95 at n = 4; measured); 4 against 2 changed C111 by 161 GPa, 6 against 4 by 41"}
      parts:
        type: array
        items: {enum: [toec, eos, "100", "111", "110"]}
        default: [toec, eos, "100", "111", "110"]
        description: "what is computed, in this order (each written when done): the third-order constants, the equation of state (B′), the uniaxial curves"
      kmesh_fine: {type: [integer, "null"], minimum: 4, default: 8, description: "n of a finer mesh on which the third-order constants are also computed at the step h2 and the same a* (10 SCFs), and each curve at its curve_check_strains: their change from the kmesh values is the toec and the curve k-check, the error of the record's own mesh (kmesh against kmesh − 2 measures the coarser one's); null: that check alone. 8 against the committed 6: C111 −17.7 GPa, the others within 6.1 (measured: 10 SCFs, 6491 CPU s, about 650 s each)"}
      toec_kmesh: {type: [integer, "null"], minimum: 3, default: null, description: "n of the third-order constants' own mesh (null: kmesh), their check mesh n − 2 and finer mesh toec_kmesh_fine; the reference a*, the equation of state and the curves stay on kmesh. For a constant whose k error decays more slowly than the curves' (C111: 6 against 4 −40.9 GPa, 8 against 6 −17.7, measured). The curves' Γ on a mesh without constants: its own two SCFs"}
      toec_kmesh_fine: {type: [integer, "null"], minimum: 4, default: null, description: "n of the constants' finer mesh, above toec_kmesh (null: kmesh_fine): their k-check, at the step h2 (10 SCFs)"}
      steps: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 2, maxItems: 2, default: [0.01, 0.02], description: "the two Lagrangian strain steps h1, h2 = 2 h1 of the third-order constants (truncation O(h²): Richardson value beside the step change)"}
      shift_A: {type: number, exclusiveMinimum: 0, default: 0.02, description: "sublattice-shift step (Å): Γ = −W_uη/W_uu, ∂W/∂u_z for C456, the parabola of the relaxed curves"}
      conv_tol_grad: {type: number, exclusiveMinimum: 0, default: 1.0e-6, description: "SCF orbital-gradient tolerance (the stress is not variational: its error is first order in the density's; PySCF's default sqrt(conv_tol) = 3e-5)"}
      volumes: {type: integer, minimum: 5, default: 5, description: "equation-of-state volumes (Birch–Murnaghan E(V) and P(V); a* from P = 0)"}
      volume_strain: {type: number, exclusiveMinimum: 0, maximum: 0.2, default: 0.06, description: "the volume scan spans V(a*)·(1 ± this), as the targets' max_volume_strain"}
      a_guess_A: {type: number, exclusiveMinimum: 0, default: 5.4335, description: "start of the zero-pressure search (Å): the polytype record's diamond V0 (20.054 Å³/atom)"}
      bulk_guess_GPa: {type: number, exclusiveMinimum: 0, default: 100.0, description: "B of the search's first Newton step (the polytype record's diamond B, 100.8 GPa); later steps use the secant"}
      p_tol_GPa: {type: number, exclusiveMinimum: 0, default: 0.02, description: "largest |P| at the reference a* (GPa): a third-order constant moves by its pressure derivative (tens) times P, here below 1 GPa"}
      strains: {type: array, items: {type: number}, default: [-0.1, -0.075, -0.05, -0.025, 0.025, 0.05, 0.075, 0.1], description: "uniaxial strains ε of the [100], [111], [110] curves (F = I + ε n⊗n)"}
      curve_check_strains: {type: array, items: {type: number}, default: [-0.1, -0.05, 0.05, 0.1], description: the curves' strains on the check mesh}
      k_tol_GPa: {type: number, exclusiveMinimum: 0, default: 10.0, description: "largest k change of a second- or third-order constant (GPa): a tenth of the score's 100 GPa scale, a sixth of its 60 GPa sign tolerance"}
      k_tol_B_prime: {type: number, exclusiveMinimum: 0, default: 0.1, description: "largest k change of B′ (a quarter of the score's scale 0.42)"}
      k_tol_curve_GPa: {type: number, exclusiveMinimum: 0, default: 0.2, description: "largest k change of a curve's σ_nn (GPa): about 1 % of the stress at ±10 %"}
      curve_smearing_Ha:
        type: object
        additionalProperties: false
        default: {}
        properties:
          "100": {type: number, minimum: 0, default: 0, description: "σ (Ha) of the [100] curve; 0: insulating"}
          "111": {type: number, minimum: 0, default: 0, description: "σ (Ha) of the [111] curve; 0: insulating"}
          "110": {type: number, minimum: 0, default: 0, description: "σ (Ha) of the [110] curve; 0: insulating"}
        description: "Fermi–Dirac width σ (Hartree) of a curve's points on every mesh, by direction (absent or 0: insulating occupations, as the constants and the equation of state): where compression closes the LDA gap (the [111] curve past −2.5 % on 6³: the insulating SCFs did not converge, one converged to a broken-symmetry state) the occupations must be fractional; the stress is then that of the Mermin free energy. Its own cache files (the header names σ)"
      experiment: {type: string, default: config/reference/silicon_nonlinear_experiment.yaml, description: "the experimental constants shown beside (room temperature)"}
  threads:
    type: integer
    minimum: 1
    default: 2
    description: "threads per heavy job (passed on to numba): the fit, the stress tests; a DEM scene takes dem.threads"
  fit_chunks:
    type: integer
    minimum: 1
    default: 1
    description: >-
      blocks the fit's starts are split into, each its own job (rule fit_starts; >1 on a cluster);
      the fit's result does not change (kept out of the effective config)
  fit:
    type: object
    additionalProperties: false
    default: {}
    description: the Tersoff fit (eq. 13)
    properties:
      starts: {type: integer, minimum: 1, default: 20, description: "random L-BFGS-B starts (seeded); start i does not depend on the total, and with the default m = 1 (walks from starts 0 and 3) 20 give the 40-start run's walked candidates and best.tersoff byte for byte; m = 3 walks from starts 18 and 24, so needs 25 or more (docs/physics.md, Number of starts)"}
      seed: {type: integer, minimum: 0, default: 0, description: seed of the random starts}
      keep: {type: integer, minimum: 1, default: 10, description: k best distinct candidates kept (handed to the stability screen)}
      max_iter: {type: integer, minimum: 1, default: 200, description: L-BFGS-B iterations of the first stage}
      workers: {type: integer, minimum: 1, default: 2, description: processes sharing the starts}
      distinct_tol: {type: number, exclusiveMinimum: 0, default: 0.05, description: two candidates are distinct when their optimizer variables differ by more than this}
      exact_below: {type: number, exclusiveMinimum: 0, default: 1.0e-16, description: loss below which a fit counts as exact}
      free:
        type: array
        minItems: 1
        uniqueItems: true
        items: {enum: [A, B, lam1, lam2, lam3, beta, n, gamma, c, d, costheta0]}
        default: [A, B, lam1, lam2, lam3, beta, n, gamma, c, d, costheta0]
        description: the fitted parameters (with beta and gamma both free, gamma is held at fit.fixed.gamma, since only βγ enters)
      fixed:
        type: object
        additionalProperties: {type: number}
        default: {}
        description: values of parameters that are not fitted (any LAMMPS Tersoff field); the others start from the paper's Table 2 set
        properties:
          R: {type: number, default: 2.85, description: cutoff centre R (Å)}
          D: {type: number, default: 0.15, description: cutoff half-width D (Å)}
          m: {enum: [1.0, 3.0], default: 1.0, description: "the exponent m of exp[(λ3 (r_ij − r_ik))^m] (LAMMPS accepts 1 or 3). 1 (Erhart–Albe's choice): the exact-fit family with m = 1 reaches silicon's third-order elasticity far better than m = 3 (the default run's walked fits: held-out score 0.62 against 1.20, RMS deviation of the third-order constants from experiment 77 against 124 GPa, beta_100 2.8 against 1.1; docs/data/nonlinear_tradeoff.json); 3 is the paper's Table 2 and Tersoff's Si(B), Si(C)"}
          gamma: {type: number, default: 1.0, description: γ (held when β is fitted)}
      weights:
        type: object
        additionalProperties: false
        default: {}
        description: weight of each residual of the loss (eq. 13)
        properties:
          Ec: {type: number, minimum: 0, default: 1.0, description: weight of the cohesive energy}
          grad: {type: number, minimum: 0, default: 1.0, description: "weight of (dE/da at a*)², the zero-stress condition"}
          B: {type: number, minimum: 0, default: 1.0, description: weight of the bulk modulus}
          C_prime: {type: number, minimum: 0, default: 1.0, description: weight of C′}
          C11: {type: number, minimum: 0, default: 1.0, description: weight of C11}
          C12: {type: number, minimum: 0, default: 1.0, description: weight of C12}
          C44_0: {type: number, minimum: 0, default: 1.0, description: weight of the unrelaxed C44⁰}
          C44: {type: number, minimum: 0, default: 1.0, description: weight of C44}
      bounds:
        type: object
        additionalProperties: false
        default: {}
        description: "physical L-BFGS-B bounds [lower, upper] of each parameter (value space)"
        properties:
          A: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [100.0, 2.0e+4], description: bounds of A (eV)}
          B: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [10.0, 2000.0], description: bounds of B (eV)}
          lam1: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [1.5, 5.0], description: bounds of λ1 (1/Å)}
          lam2: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [0.5, 3.0], description: bounds of λ2 (1/Å)}
          lam3: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [0.0, 3.0], description: bounds of λ3 (1/Å)}
          beta: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [1.0e-7, 20.0], description: bounds of β}
          n: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [0.3, 30.0], description: bounds of n}
          gamma: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [1.0e-3, 1.0e+3], description: bounds of γ}
          c: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [0.1, 2.0e+5], description: bounds of c}
          d: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [0.1, 200.0], description: bounds of d}
          costheta0: {type: array, items: {type: number}, minItems: 2, maxItems: 2, default: [-1.0, 1.0], description: bounds of cos θ0}
      compare:
        type: object
        additionalProperties: false
        default: {}
        description: the optimizer comparison of Fig. 2 (convergence.png)
        properties:
          max_evaluations: {type: integer, minimum: 10, default: 2000, description: loss evaluations of each optimizer}
          start: {type: integer, minimum: 0, default: 0, description: index of the random start the optimizers share}
      manifold:
        type: object
        additionalProperties: false
        default: {}
        description: "second stage: projected-gradient walk along the exact-fit family lowering the held-out error (msdem/fit/manifold.py)"
        properties:
          candidates: {type: integer, minimum: 0, default: 2, description: "exact candidates walked, one process each (0: no second stage); the walked sets come first in candidates.json, by held-out score"}
          max_iter: {type: integer, minimum: 1, default: 60, description: "accepted steps per walk at most (measured: the default run's best walk went from held-out score 4.17 to 0.312 in 60 steps, and to 0.309 in 250)"}
          reference: {type: string, default: config/reference/silicon_transferability.yaml, description: "the held-out references (their weights): of the walks and of the stability screen's transferability score"}
          nonlinear_reference: {type: string, default: config/reference/silicon_nonlinear_experiment.yaml, description: "the third-order constants and B' the walks, the trade-off front and the screen score beside the held-out references (its score block: weights, scales, the sign tolerance; msdem/nonlinear.py load_nonlinear_reference); empty: not scored"}
      pareto:
        type: object
        additionalProperties: false
        default: {}
        description: "the trade-off front (msdem/fit/pareto.py, rule fit_pareto -> results/fit/pareto.json): minimize held-out error + w x (mean square relative error of the seven targets) for w from weight_max down to weight_min, each from the previous point, starting at the best walked exact fit"
        properties:
          points: {type: integer, minimum: 1, default: 12, description: "weights beyond the exact end (w = infinity); the cost grows about linearly with them"}
          weight_max: {type: number, exclusiveMinimum: 0, default: 1.0e+4, description: "the largest weight w (the front's point nearest the exact fit)"}
          weight_min: {type: number, exclusiveMinimum: 0, default: 0.01, description: "the smallest weight w (the point farthest from the targets; the front's last target RMS is an outcome, reported in pareto.json)"}
          max_iter: {type: integer, minimum: 1, default: 30, description: L-BFGS-B iterations per point at most}
  dem:
    type: object
    additionalProperties: false
    default: {}
    description: coupled discrete elements (tetrahedra, each with an atomic sample at its centre)
    properties:
      seed: {type: integer, minimum: 0, default: 1, description: seed of the random lattice orientations (each element is a grain)}
      dt_safety: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5, description: macro time step as a fraction of the CFL limit}
      backend: {enum: [cpu, cuda], default: cpu, description: where the atomic samples are relaxed (cuda needs numba.cuda and a GPU)}
      threads: {type: integer, minimum: 1, default: 1, description: "numba threads of one scene job (Snakemake runs --cores / threads scenes side by side; a cluster profile's set-threads overrides it). Measured on 2 cores: a 3840-element plate wave took 23.2 s at 1 thread and 20.2 s at 2 (half of a macro step is Python), so two 1-thread scenes side by side finish 1.7x sooner than 2-thread scenes one after another"}
      parallel:
        type: object
        additionalProperties: false
        default: {}
        description: how MPI ranks (mpiexec/srun) share a scene; no effect on a serial run's physics
        properties:
          exchange: {enum: [allreduce, halo], default: allreduce, description: "allreduce = every rank holds all vertices and the vertex forces are summed by one Allreduce of 3N doubles per macro step (the reference); halo = a rank holds its elements' vertices and exchanges the forces of the shared ones with its neighbour ranks (point-to-point; bytes scale with the partition's surface; use with --partition rcb; no --vtu)"}
      checkpoint_every: {type: integer, minimum: 0, default: 20, description: "write results/dem/<scene>/checkpoint.pkl every N macro steps (0 = never); a rerun resumes from it"}
      sample:
        type: object
        additionalProperties: false
        default: {}
        description: the atomic sample of each element
        properties:
          cells: {type: integer, minimum: 1, maximum: 3, default: 1, description: "n for n x n x n cubic cells (8 n^3 atoms); n = 1 suffices while a sample keeps the lattice periodicity (0 K, homogeneous D: n = 2 gives the same stresses)"}
          fmax_eV_A: {type: number, exclusiveMinimum: 0, default: 1.0e-4, description: "FIRE relaxation stops at this largest force (eV/Å) at the latest; fmax_rel may ask for less"}
          predict: {type: boolean, default: true, description: "warm start moved by the first-order internal-strain (sublattice) response of the strain increment before FIRE (no dead band where the increment's force is below the tolerance)"}
          fmax_rel: {type: [number, "null"], exclusiveMinimum: 0, default: 1.0e-3, description: "relative tolerance: a sample's relaxation stops at min(fmax_eV_A, max(fmax_floor_eV_A, fmax_rel x the largest force its strain induces on the affinely mapped lattice)); null = fmax_eV_A alone"}
          fmax_floor_eV_A: {type: number, exclusiveMinimum: 0, default: 1.0e-8, description: "the smallest tolerance fmax_rel can ask for (eV/Å)"}
          skin_A: {type: number, exclusiveMinimum: 0, default: 0.5, description: "neighbour-list skin (Å); the list is re-checked at every FIRE step and rebuilt when an atom moved beyond what the skin allows"}
          perturb_A: {type: number, minimum: 0, default: 0.0, description: "random displacement (Å, each component uniform in ±perturb_A, seeded by the scene seed and the element) given before every relaxation whose warm start still has the n = 1 lattice periodicity, so that samples with cells >= 2 can leave the homogeneous (Cauchy-Born) branch where it is unstable; 0 = none. Costs FIRE steps at every such relaxation"}
          cutoff_zone_max_bonds: {type: integer, minimum: 0, default: 0, description: "a sample whose relaxed state has more bonds than this with R - D < r < R + D (the Tersoff cutoff zone, where its steep derivative adds a spurious stress) is flagged: a warning and summary cutoff_zone_elements"}
          cauchy_born: {enum: [refuse, report, "off"], default: report, description: "finite-wavevector (Cauchy-Born) stability of the states the elements visit, whatever the sample size: phonons of the homogeneously strained crystal (msdem/sample/cauchy_born.py) at each distinct state (lattice-frame strain on a 0.25 % grid), at every tension increment and every 20th wave step; refuse = stop the scene at the first element beyond the stable range (one line naming element, step, soft q and the cells that hold it), report = count them in summary.json (cauchy_born_unstable_elements, cauchy_born_first) and the report, off = no check"}
          cauchy_born_max_states: {type: integer, minimum: 1, default: 128, description: "cauchy_born: distinct states checked per scene at most (about 0.2 s each: 48 in 8 s on the 48-element polycrystal to -5 %), the largest strains first; the rest are counted in summary cauchy_born_unchecked_states"}
          temperature_K: {type: number, minimum: 0, default: 0.0, description: "sample temperature (K): 0 = the static relaxation (FIRE to the force tolerance; eq. 9 without its kinetic term). > 0 = thermal samples (msdem/sample/thermal.py, thermal_backend.py): BAOAB Langevin MD of each element's sample, cells >= 2, at the zero-stress lattice parameter a(T) found at the scene's start; each macro step the cell follows the element (eq. 7) and one MD window gives the time-averaged eq. 9 stress with its block-averaging error; the microstate carries over between macro steps. A scene's own temperature_K overrides it"}
          thermal:
            type: object
            additionalProperties: false
            default: {}
            description: "the MD of thermal samples (temperature_K > 0; msdem/sample/thermal_backend.py)"
            properties:
              dt_fs: {type: number, exclusiveMinimum: 0, default: 1.0, description: "MD time step (fs)"}
              damping_fs: {type: number, exclusiveMinimum: 0, default: 100.0, description: "Langevin damping time 1/gamma (fs; LAMMPS fix langevin's damp)"}
              equilibration_ps: {type: number, minimum: 0, default: 2.0, description: "MD at a(T) from Maxwell velocities before the scene's first stress (ps, 20 damping times by default), discarded"}
              window_ps: {type: number, exclusiveMinimum: 0, default: 0.5, description: "MD window each macro step runs and averages (ps)"}
              record_every: {type: integer, minimum: 1, default: 5, description: "MD steps between the recorded stresses of a window (its block averages)"}
              max_blocks: {type: integer, minimum: 2, default: 10, description: "blocks of a window's block average at most (each at least 10 autocorrelation times long)"}
              skin_A: {type: number, exclusiveMinimum: 0, default: 1.0, description: "neighbour-list skin of the MD (Å)"}
              lattice_ps: {type: number, exclusiveMinimum: 0, default: 10.0, description: "MD window of each Newton step of the zero-stress lattice parameter a(T) (ps)"}
              lattice_rel_tol: {type: number, exclusiveMinimum: 0, default: 5.0e-5, description: "a(T) stops when a Newton step is below this (relative) and below twice its own statistical error"}
              max_noise_to_signal: {type: number, exclusiveMinimum: 0, default: 0.25, description: "a thermal scene is refused when its expected stress noise (the samples' measured instantaneous fluctuation and autocorrelation time over the window, averaged over the elements) exceeds this fraction of its signal (tension: one increment's stress; waves: the stress behind the front)"}
              constants_ps: {type: number, minimum: 0, default: 10.0, description: "a thermal tension scene also measures its samples' own isothermal C11, C12, C44 at T (central differences at +-constants_strain, four runs of equilibration_ps + constants_ps, msdem/sample/thermal_constants.py), with the self-consistent estimate and the same mesh's linear law from them, in summary.json's thermal block; 0 = not measured"}
              constants_strain: {type: number, exclusiveMinimum: 0, maximum: 0.05, default: 0.01, description: "the strain of those central differences"}
      coupling:
        type: object
        additionalProperties: false
        default: {}
        description: how often the samples are relaxed
        properties:
          mode: {enum: [full, adaptive, tangent, shared], default: full, description: "full = relax every sample whose deformation changed; adaptive = objective prediction from each element's secant-updated tangent, relaxed where its error estimate exceeds error_rel or its stretch moved by tol; tangent = each element's rotated cubic C, small strain and rotation only; shared = one database of exact relaxed states for all elements, keyed by the crystal-frame Green-Lagrange strain: the nearest state's first-order prediction where its estimated error (measured curvature times the squared strain distance) is within tol of the element's stress, an exact relaxation (stored) elsewhere (msdem/dem/response_db.py)"}
          tol: {type: number, exclusiveMinimum: 0, default: 1.0e-4, description: "adaptive: an element is relaxed again at the latest when a component of its stretch U (D = RU) moved by this since its last relaxation; shared: the stress error, relative to the element's stress, the database's prediction may have by its estimate"}
          error_rel: {type: number, exclusiveMinimum: 0, default: 1.0e-3, description: "adaptive: an element is relaxed again when its estimated stress error (its measured curvature a_e times the squared stretch change) exceeds this times the larger of its predicted stress and its predicted stress change"}
          tangent_max_strain: {type: number, exclusiveMinimum: 0, default: 1.0e-3, description: "tangent: the largest strain or rotation component (of sym and skew of D - I) the geometrically linear law accepts; beyond it the run stops naming the element and the macro step"}
      scenes:
        type: object
        default: {}
        description: "the scenes to run, by name: results/dem/<name>/ (kind, cells and size_nm are required; the other keys apply to tension or to the waves)"
        additionalProperties:
          type: object
          additionalProperties: false
          required: [kind, cells, size_nm]
          properties:
            kind: {enum: [tension, plate, rod, shear], description: "tension (quasi-static, E and ν) or a wave: plate (longitudinal), rod, shear"}
            cells: {type: array, items: {type: integer, minimum: 1}, minItems: 3, maxItems: 3, description: "mesh cells along x, y, z (6 tetrahedra each)"}
            size_nm: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 3, maxItems: 3, description: "box size along x, y, z (nm)"}
            strain_max: {type: number, minimum: -0.3, maximum: 0.3, default: 1.0e-3, description: "tension: largest applied engineering strain along x; nonzero; path monotonic: either sign (negative = compression), path sweep: positive"}
            path: {enum: [sweep, monotonic], default: sweep, description: "tension: sweep = up to +strain_max, down to -strain_max (small strain: E and nu from the symmetric sweep); monotonic = 0 to strain_max in `increments` steps (finite strain: E and nu from the cubic through 0 and the first three increments)"}
            increments: {type: integer, minimum: 1, default: 2, description: "tension: strain increments from 0 to strain_max; the path goes up to +strain_max, then down to -strain_max in twice as many, and E, nu come from that symmetric sweep"}
            deform_steps: {type: integer, minimum: 1, default: 2, description: "tension: macro steps applying each increment"}
            stabilize_steps: {type: integer, minimum: 0, default: 0, description: "tension: damped macro steps after each increment at least, before the quasi-static criterion is checked"}
            max_stabilize_steps: {type: integer, minimum: 1, default: 5000, description: "tension: damped macro steps at most per increment; an increment that reaches it is recorded as not stabilized (summary unstabilized_increments)"}
            residual_force_rel: {type: number, exclusiveMinimum: 0, default: 1.0e-3, description: "tension: quasi-static when the largest nodal force is below this times the force one increment induces (rho c^2 d_eps A_face)"}
            kinetic_energy_rel: {type: number, exclusiveMinimum: 0, default: 1.0e-6, description: "tension: and the kinetic energy below this times the strain energy of one increment (rho c^2 d_eps^2 V / 2)"}
            damping: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.2, description: "tension: fraction of the nodal velocities removed per macro step while stabilizing"}
            velocity_m_s: {type: number, minimum: -2000, maximum: 2000, default: 1.0, description: "waves: drive velocity at x = 0 (m/s), nonzero; plate: positive pushes into the body (compression), negative pulls (tension); above 1 m/s in a single crystal the summary compares the front with Rankine-Hugoniot"}
            travel_fraction: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.75, description: "waves: run until the front has crossed this fraction of the box"}
            front: {enum: [half_amplitude, momentum], default: half_amplitude, description: "waves: how measured_m_s is timed at the probe planes: half_amplitude = the plane-averaged velocity reaches v0/2; momentum = the equivalent-step front P/(rho0 A v0) passes (a diagnostic of the momentum balance: it reads sigma(behind)/(rho0 v0), Rankine-Hugoniot by construction for a shock, a fan or a linear material alike, so it validates nothing; single-crystal plates are validated against the exact 1-D solution, summary exact_wave); both speeds are in the summary (momentum_balance_m_s)"}
            ramp_elements: {type: number, exclusiveMinimum: 0, default: 12.0, description: "waves: the drive ramps up over the time the front takes to cross this many elements"}
            dt_limit: {enum: [altitude, eigenvalue], default: altitude, description: "what the scene's macro time step is a fraction (dt_safety) of: altitude = the CFL estimate, smallest element altitude over the largest wave speed of the crystal (every direction); eigenvalue = the exact stability limit 2/omega_max of the mesh with the elements' small-strain stiffness (omega_max^2 the largest eigenvalue of M^-1 K, Lanczos). On a [n, 1, 1] single-crystal plate the eigenvalue limit is h/c_L (Courant number 1), the altitude estimate 0.64 of it along [100]: a Courant number near 1 cancels most of the lumped mesh's dispersion (docs/physics.md, 'Time step'). A law that stiffens under compression raises omega_max with its wave speed: leave dt_safety that margin"}
            dt_safety: {type: [number, "null"], exclusiveMinimum: 0, exclusiveMaximum: 1, default: null, description: "the scene's macro time step as a fraction of its dt_limit; null = dem.dt_safety"}
            seed: {type: [integer, "null"], minimum: 0, default: null, description: "orientation seed; null = dem.seed + the scene's index in dem.scenes"}
            grains: {enum: [random, voronoi, single], default: random, description: "random = every element its own randomly oriented grain (the paper); voronoi = seeded Voronoi grains of about elements_per_grain elements, one random orientation each; single = one crystal, `orientation` along x"}
            orientation: {type: array, items: {type: integer}, minItems: 3, maxItems: 3, default: [1, 0, 0], description: "grains: single: the crystal direction [h, k, l] along x (integers, not all zero); y along [-k, h, 0] ([1, 0, 0] when h = k = 0), z = x cross y (msdem/scenes/orientation.py)"}
            priority: {type: integer, default: 0, description: "Snakemake priority of the scene's job: of the scenes ready at once the higher runs first (config.yaml gives the paper's six 1, so they finish before the finite-strain scenes); it changes no result"}
            potential: {enum: [selected, paper], default: selected, description: "the scene's Tersoff set: selected = the stability screen's winner (results/stability/best.tersoff); paper = the config's `potential` file (the paper's Table 2 set, whose beta_100 > 0 lets a [100] compression steepen into a shock), its properties and LAMMPS reference computed for it; the report's bounds and wave speeds are the selected set's"}
            elements_per_grain: {type: number, minimum: 1, default: 24, description: "grains: voronoi: mean number of elements per grain (the mesh's elements over the number of Voronoi sites)"}
            temperature_K: {type: [number, "null"], minimum: 0, default: null, description: "the scene's sample temperature (K); null = dem.sample.temperature_K (> 0: thermal samples, dem.sample.thermal)"}
            sample_cells: {type: [integer, "null"], minimum: 1, maximum: 3, default: null, description: "the scene's sample size n (8 n^3 atoms); null = dem.sample.cells (thermal samples need n >= 2)"}
            coupling_mode: {enum: [null, full, adaptive, tangent, shared], default: null, description: "the scene's coupling mode; null = dem.coupling.mode (the default run's finite-strain scenes use shared: docs/performance.md, time against error)"}
            coupling_tol: {type: [number, "null"], exclusiveMinimum: 0, default: null, description: "the scene's dem.coupling.tol; null = dem.coupling.tol"}
  stability:
    type: object
    additionalProperties: false
    default: {}
    description: LAMMPS stability screen of the best fit candidates (plus the paper's set)
    properties:
      candidates: {type: integer, minimum: 1, default: 2, description: "k best distinct fit candidates screened (the walked ones, best held-out first), beside the paper's set"}
      steps: {type: integer, minimum: 1, default: 10000, description: "MD steps of 1 fs (10000 = 10 ps) per run, 4x4x4 cells: Langevin, then NVE"}
      temperature: {type: number, exclusiveMinimum: 0, default: 300.0, description: "temperature (K) of the four boundary-condition runs (thermostatted, then NVE)"}
      hot_temperature: {type: number, exclusiveMinimum: 0, default: 1500.0, description: "temperature (K) of the hot bulk (xyz) run a good silicon potential survives (Tersoff Si melts above ~2500 K)"}
      thermalize_fraction: {type: number, minimum: 0, exclusiveMaximum: 1, default: 0.2, description: "fraction of the steps under a Langevin thermostat (damping 0.1 ps) before the NVE part (drift and mean temperature are measured in NVE)"}
      seed: {type: integer, minimum: 1, default: 1, description: seed of the initial velocities (the Langevin seed is this + 7919)}
      loss_tolerance: {type: number, minimum: 0, default: 0.0, description: "eligible if loss <= best stable loss · (1 + this)"}
      dft_sign_rule: {type: boolean, default: true, description: "with a nonlinear reference that names a DFT record (its dft_record), reject a set with a third-order constant that contradicts both the record and experiment in sign (farther than the reference's sign_tolerance_GPa from each; issue 29); false: such a constant is a warning, as one against experiment alone is"}
      lazy: {type: boolean, default: true, description: "MD runs only for the candidates whose verdict can change the winner (phonons and transferability of all first; the full screen's winner by construction; a statically rejected set, e.g. the paper's, gets no MD: 'not run'); false: every candidate's MD"}
      loss_tolerance_abs: {type: number, minimum: 0, default: 1.0e-10, description: "and eligible if loss <= best stable loss + this (exact fits, loss ~1e-25, are interchangeable by loss: transferability decides)"}
