"""The zero-stress lattice parameter a(T) of a thermal sample (msdem/sample/thermal_expansion.py, issue 31
item 2) against LAMMPS at zero mean pressure (fix nve + fix langevin ... zero yes + fix press/berendsen,
msdem/sample/thermal_reference.py) on the same 64-atom sample at 300 K, and the static a0 and K against
msdem.properties (JAX). benchmarks/thermal_expansion_vs_lammps.py runs the longer comparison, NPT included."""

import numpy as np

from msdem.properties import diamond_properties, equilibrium_lattice_constant
from msdem.sample.thermal import ThermalSettings, block_average
from msdem.sample.thermal_expansion import static_lattice, zero_stress_lattice
from msdem.sample.thermal_reference import lammps_npt_lattice_record
from msdem.tersoff import PAPER_TABLE2
from msdem.units import EV_PER_A3_TO_GPA, KB_EV_PER_K

TARGET_REL = 2e-4
"""Agreement issue 31 asks of a(T) against LAMMPS NPT (relative)."""


def test_static_lattice_is_the_properties_a0_and_bulk_modulus():
    a0, k = static_lattice(PAPER_TABLE2, a_guess_A=5.3)
    props = diamond_properties(PAPER_TABLE2)
    assert abs(a0 - equilibrium_lattice_constant(PAPER_TABLE2)) < 1e-8
    assert abs(k - (props["C11"] + 2 * props["C12"]) / 3) < 1e-3 * k


def test_a_of_300K_matches_lammps_zero_pressure_run():
    t = 300.0
    settings = ThermalSettings(temperature_K=t, dt_fs=1.0, damping_fs=100.0, equilibration_steps=4000,
                               production_steps=20000, record_every=5, max_blocks=20, skin_A=1.0)
    ours = zero_stress_lattice(PAPER_TABLE2, cells=2, settings=settings, a_guess_A=5.43, seed=4, max_iterations=8,
                               rel_tol=2e-5)
    rec = lammps_npt_lattice_record(PAPER_TABLE2, cells=2, a_start_A=ours.a_A, temperature_K=t, dt_fs=1.0,
                                    damping_fs=100.0, pdamp_fs=1000.0, equilibration_steps=10000,
                                    production_steps=50000, record_every=5, seed=12, barostat="berendsen-langevin",
                                    bulk_modulus_GPa=ours.bulk_modulus_GPa)
    avg = block_average(rec, max_blocks=20)
    a_l, e_l = float(avg.mean[0]), float(avg.error[0])
    assert abs(avg.mean[2]) < 3 * avg.error[2]  # LAMMPS's run is at zero mean pressure
    comb = np.hypot(ours.a_error_A, e_l) / a_l
    assert 3 * comb < TARGET_REL, comb  # the comparison resolves the target
    rel = (ours.a_A - a_l) / a_l
    assert abs(rel) < 3 * comb, (ours.a_A, a_l, comb)
    assert ours.a_A > ours.a0_static_A + 10 * ours.a_error_A  # thermal expansion, resolved
    # the model that drops eq. 9's kinetic term: its zero-stress a is lower by (N-1) kT / (3 K V) (first order)
    vol = (2 * ours.a_A) ** 3
    kin_GPa = 63 * KB_EV_PER_K * t / vol * EV_PER_A3_TO_GPA
    wrong = ours.a_A * (1 - kin_GPa / (3 * ours.bulk_modulus_GPa))
    assert abs((wrong - a_l) / a_l) > 3 * comb
