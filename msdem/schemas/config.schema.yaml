$schema: "https://json-schema.org/draft/2020-12/schema"
title: msdem workflow configuration (config/config.yaml)
type: object
additionalProperties: false
required: [reference, targets, potential]
properties:
  reference:
    type: string
    description: YAML file of reference data with sources (config/reference/silicon.yaml)
  potential:
    type: string
    description: .tersoff file whose properties are reported (the paper's Table 2 set by default)
  targets:
    type: object
    additionalProperties: false
    required: [source]
    properties:
      source:
        enum: [tabulated, pyscf]
        description: tabulated = the reference file's targets (the paper's Table 1); pyscf = periodic DFT
      pyscf:
        type: object
        additionalProperties: false
        description: >-
          settings of the periodic-DFT targets (source pyscf), all optional; defaults in
          msdem/targets/pyscf_dft.py (LDA, gth-dzvp, gth-pade, 3x3x3 k, ecut 40 Ha)
        properties:
          xc:
            type: string
            description: PySCF/libxc LDA or GGA functional, e.g. 'lda,vwn' (default) or 'pbe'
          basis:
            type: string
            description: GTH basis set for Si, e.g. gth-szv, gth-dzvp (default), gth-tzvp
          pseudo:
            type: string
            description: GTH pseudopotential (default gth-pade for LDA, gth-pbe for PBE)
          kmesh:
            type: array
            items: {type: integer, minimum: 1}
            minItems: 3
            maxItems: 3
            description: Γ-centred Monkhorst–Pack k-mesh of the primitive cell
          ecut:
            type: number
            exclusiveMinimum: 0
            description: kinetic-energy cutoff of the FFT grid in Hartree (fixes the mesh at the a_guess cell)
          mesh:
            type: array
            items: {type: integer, minimum: 1}
            minItems: 3
            maxItems: 3
            description: FFT mesh of the primitive cell (instead of ecut)
          conv_tol:
            type: number
            exclusiveMinimum: 0
            description: SCF energy tolerance in Hartree
          a_guess:
            type: number
            exclusiveMinimum: 0
            description: lattice constant (Å) at the centre of the first E–V scan
          n_volumes:
            type: integer
            minimum: 5
            description: volumes on the E–V curve (Birch–Murnaghan fit)
          max_volume_strain:
            type: number
            exclusiveMinimum: 0
            maximum: 0.2
            description: the E–V volumes span Ω·(1 ± this)
          n_strains:
            type: integer
            minimum: 1
            description: strains on each side of zero for C′, C44⁰ and C44
          max_strain:
            type: number
            exclusiveMinimum: 0
            maximum: 0.1
            description: largest |δ| and |γ| of the strain–energy curves
          symmetry:
            type: boolean
            description: >-
              take the negative strains as symmetry images of the positive ones (x↔y mirror for C′,
              two-fold axis along x for the shear), halving the strain SCFs (default true)
          convergence:
            type: object
            additionalProperties: false
            minProperties: 1
            description: a second setting, run the same way and reported beside the primary one
            properties:
              basis: {type: string}
              kmesh:
                type: array
                items: {type: integer, minimum: 1}
                minItems: 3
                maxItems: 3
              ecut: {type: number, exclusiveMinimum: 0}
              mesh:
                type: array
                items: {type: integer, minimum: 1}
                minItems: 3
                maxItems: 3
  threads:
    type: integer
    minimum: 1
    description: threads per heavy job (passed on to numba)
  fit_chunks:
    type: integer
    minimum: 1
    description: "blocks the fit's starts are split into, each its own job (rule fit_starts; >1 on a cluster); the fit's result does not change"
  fit:
    type: object
    additionalProperties: false
    description: the Tersoff fit (eq. 13); defaults in msdem/fit/run.py DEFAULT_FIT
    properties:
      starts: {type: integer, minimum: 1, description: random L-BFGS-B starts}
      seed: {type: integer, minimum: 0}
      keep: {type: integer, minimum: 1, description: k best distinct candidates kept}
      max_iter: {type: integer, minimum: 1, description: L-BFGS-B iterations of the first stage}
      workers: {type: integer, minimum: 1, description: processes sharing the starts}
      distinct_tol: {type: number, exclusiveMinimum: 0}
      exact_below: {type: number, exclusiveMinimum: 0, description: loss below which a fit counts as exact}
      free:
        type: array
        minItems: 1
        uniqueItems: true
        items: {enum: [A, B, lam1, lam2, lam3, beta, n, gamma, c, d, costheta0]}
      fixed:
        type: object
        additionalProperties: {type: number}
      weights:
        type: object
        additionalProperties: false
        patternProperties:
          "^(Ec|grad|B|C_prime|C11|C12|C44_0|C44)$": {type: number, minimum: 0}
      bounds:
        type: object
        additionalProperties: {type: array, items: {type: number}, minItems: 2, maxItems: 2}
      compare:
        type: object
        additionalProperties: false
        properties:
          max_evaluations: {type: integer, minimum: 10}
          start: {type: integer, minimum: 0}
  dem:
    type: object
    additionalProperties: false
    description: coupled discrete elements (defaults in msdem/scenes/run.py DEFAULT_DEM)
    properties:
      seed: {type: integer, minimum: 0, description: seed of the random lattice orientations}
      dt_safety: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, description: macro time step as a fraction of the CFL limit}
      backend: {enum: [cpu, cuda]}
      sample:
        type: object
        additionalProperties: false
        properties:
          cells: {type: integer, minimum: 1, maximum: 3, description: n for n x n x n cubic cells (8 n^3 atoms)}
          fmax_eV_A: {type: number, exclusiveMinimum: 0}
          skin_A: {type: number, exclusiveMinimum: 0}
      coupling:
        type: object
        additionalProperties: false
        properties:
          mode: {enum: [full, adaptive, tangent]}
          tol: {type: number, exclusiveMinimum: 0}
      scenes:
        type: object
        additionalProperties:
          type: object
          additionalProperties: false
          required: [kind, cells, size_nm]
          properties:
            kind: {enum: [tension, plate, rod, shear]}
            cells: {type: array, items: {type: integer, minimum: 1}, minItems: 3, maxItems: 3}
            size_nm: {type: array, items: {type: number, exclusiveMinimum: 0}, minItems: 3, maxItems: 3}
            strain_max: {type: number, exclusiveMinimum: 0}
            increments: {type: integer, minimum: 2}
            deform_steps: {type: integer, minimum: 1}
            stabilize_steps: {type: integer, minimum: 0}
            damping: {type: number, minimum: 0, exclusiveMaximum: 1}
            velocity_m_s: {type: number, exclusiveMinimum: 0}
            travel_fraction: {type: number, exclusiveMinimum: 0, maximum: 1}
            ramp_elements: {type: number, exclusiveMinimum: 0}
            seed: {type: integer, minimum: 0, description: "orientation seed (default dem.seed + the scene's index)"}
  stability:
    type: object
    additionalProperties: false
    description: LAMMPS stability screen of the best fit candidates (plus the paper's set)
    properties:
      candidates: {type: integer, minimum: 1, description: k best distinct candidates screened}
      steps: {type: integer, minimum: 1, description: MD steps of 1 fs (10000 = 10 ps)}
      temperature: {type: number, minimum: 0, description: initial temperature, K}
      seed: {type: integer, minimum: 0}
      loss_tolerance_abs: {type: number, minimum: 0, description: eligible if loss <= best stable loss + this}
