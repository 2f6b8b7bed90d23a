# Experimental third-order elastic constants of silicon (GPa), room temperature, Brugger's definition
# (Lagrangian strain, adiabatic), from ultrasonic wave speeds under stress:
#   H. J. McSkimin and P. Andreatch Jr., J. Appl. Phys. 35, 3312 (1964).
# The numbers are those of the project brief and issue 29; they were not checked against the paper's
# table here (no stored copy). B' (dB/dP) is the brief's value; the identity B' = -(C111 + 6 C112 +
# 2 C123)/(9B) with B = 97.8 GPa gives 4.16 from these constants.
source: "McSkimin & Andreatch, J. Appl. Phys. 35, 3312 (1964)"
temperature_K: 300
checked: false
constants_GPa:
  C111: -825
  C112: -451
  C123: -64
  C144: 12
  C155: -310
  C456: -64
B_prime: 4.2
# the experimental C11 (McSkimin's room-temperature value) that the issue's beta_100 = -(3 C11 + C111)/C11
# = +1.98 uses
C11_GPa: 165.6
# How the fit's held-out score (msdem/fit/heldout.py, fit.manifold.nonlinear_reference) and the stability
# screen (msdem/stability/transferability.py) use these numbers: each entry counts weight·(calc − value)/scale
# in the same weighted RMS as the polytype, surface and vacancy entries of silicon_transferability.yaml
# (weight 1 each there). Scales are absolute, not |value|: the small constants C123, C144 and C456 are
# differences of large terms, and a relative error of C144 = 12 GPa would weigh 70 times one of C111.
#   third-order constants: scale 100 GPa (the RMS deviation from experiment the project accepts)
#   B': scale 0.42 (10 %)
# The weights are chosen so that the six constants and B' together weigh as much as the seven polytype,
# surface and vacancy entries (7 entries of weight 1: the seven nonlinear entries get weight 1 too).
# sign_tolerance_GPa: a constant "contradicts experiment in sign" when its sign is the opposite and it
# lies farther than this from the experimental value (the screen rejects such a set, and one with
# beta_100 <= 0, whose compressive [100] waves spread where silicon's steepen).
# dft_record: the PySCF record of the same constants (`msdem nonlinear-references`; relative to this file).
# The screen rejects a constant that contradicts both it and experiment in sign (sign_tolerance_GPa from
# each); the scored values stay experiment's (the record's C111 k-check does not pass yet: docs/results.md).
dft_record: silicon_nonlinear_pyscf.json
# curves: the uniaxial-strain curves of the DFT record (issue 29: the shock Hugoniot's input), scored by their
# nonlinear part σ_nn(ε) − M ε, M the uniaxial modulus of each side's own C11, C12, C44 (the targets hold the
# linear part; the DFT's C11 is not the targets'), at the record's strains with |ε| <= max_strain.
#   scale_GPa 0.32: what the constants' scale (100 GPa) moves σ at the range's end, ½ · 100 GPa · 0.08²,
#     combined (hypot) with the curve's own k uncertainty (its largest k-check change within the range)
#   weight 1: each curve (all its points together) weighs as one third-order constant does
# A direction the record does not have yet is left out of the score (the screen and the report name it).
score:
  scale_GPa: 100.0
  weight: 1.0
  B_prime: {scale: 0.42, weight: 1.0}
  sign_tolerance_GPa: 60.0
  curves: {directions: ["100", "111"], max_strain: 0.08, scale_GPa: 0.32, weight: 1.0}
# goals: issue 29's judged bounds on the selected set, which the report checks along the trade-off front
# (where the Tersoff form cannot hold them all exactly, the front shows the price): beta_100 in the range,
# the six constants' RMS deviation from experiment at most rms_GPa (each with experiment's sign or within
# sign_tolerance_GPa of it), the polytype, surface and vacancy score at most polytype_score (the set
# selected before issue 29 scored 0.312)
goals: {beta_100: [1.5, 2.5], rms_GPa: 100.0, polytype_score: 0.312}
