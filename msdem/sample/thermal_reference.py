"""LAMMPS NVT of one periodic sample: the independent reference of the thermal samples' eq. 9 stress.

The same cell, atoms, potential, temperature and time step as msdem/sample/thermal.py, run by LAMMPS
(`fix nve` + `fix langevin T T damp seed zero yes`, or `fix nve` + `fix temp/csvr T T damp seed`,
Bussi's thermostat, or `fix nvt temp T T damp`, a Nosé–Hoover chain: differently thermostatted references,
the last two global), its instantaneous pressure tensor
(`compute pressure thermo_temp`: virial and kinetic parts) recorded every `record_every` steps and
block-averaged by the same `block_average`; stress = −P in our frame, tension positive.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from msdem.lammps_runner import new_lammps, setup_tersoff
from msdem.sample.thermal import BlockAverage, block_average, voigt_to_tensor
from msdem.tersoff.params import TersoffParams
from msdem.units import BAR_TO_GPA

THERMOSTATS = ("langevin", "csvr", "nose-hoover")


def lammps_nvt_record(params: TersoffParams, positions_A, cell_A, *, temperature_K: float, dt_fs: float,
                      damping_fs: float, equilibration_steps: int, production_steps: int, record_every: int,
                      seed: int, thermostat: str) -> np.ndarray:
    """The production record (M, 8) of a LAMMPS NVT run: stress Voigt (xx yy zz yz xz xy) GPa in our frame,
    kinetic temperature K (3N − 3 degrees of freedom), potential energy eV. Velocities from LAMMPS's own
    `velocity create` (Gaussian, zero total momentum)."""
    if thermostat not in THERMOSTATS:
        raise ValueError(f"thermostat {thermostat!r}: expected one of {THERMOSTATS}")
    lmp = new_lammps()
    try:
        with tempfile.TemporaryDirectory(prefix="msdem_nvt_") as tmp:
            q = setup_tersoff(lmp, params, positions_A, cell_A)
            out = Path(tmp) / "record.txt"
            t = float(temperature_K)
            damp = float(damping_fs) * 1e-3
            fix = {"langevin": f"fix integ all nve\nfix lang all langevin {t!r} {t!r} {damp!r} {int(seed)} zero yes",
                   "csvr": f"fix integ all nve\nfix csvr all temp/csvr {t!r} {t!r} {damp!r} {int(seed)}",
                   "nose-hoover": f"fix integ all nvt temp {t!r} {t!r} {damp!r}"}[thermostat]  # NH integrates itself
            lmp.commands_string(f"""
                timestep {float(dt_fs) * 1e-3!r}
                velocity all create {t!r} {int(seed) + 1} mom yes rot no dist gaussian
                {fix}
                run {int(equilibration_steps)}
                compute pt all pressure thermo_temp
                fix rec all ave/time 1 1 {int(record_every)} c_pt[1] c_pt[2] c_pt[3] c_pt[4] c_pt[5] c_pt[6] &
                    c_thermo_temp c_thermo_pe file {out}
                run {int(production_steps)}
                unfix rec
                """)
            data = np.loadtxt(out, comments="#", ndmin=2)
    finally:
        lmp.close()
    pv = data[:, 1:7]  # xx yy zz xy xz yz, bar, LAMMPS frame
    p_lmp = np.empty((len(pv), 3, 3))
    for c, (a, b) in enumerate(((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))):
        p_lmp[:, a, b] = p_lmp[:, b, a] = pv[:, c]
    stress = -np.einsum("ia,tab,jb->tij", q, p_lmp, q) * BAR_TO_GPA
    rec = np.empty((len(pv), 8))
    for c, (a, b) in enumerate(((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))):
        rec[:, c] = stress[:, a, b]
    rec[:, 6:8] = data[:, 7:9]
    return rec


def lammps_nvt_stress(params: TersoffParams, positions_A, cell_A, *, max_blocks: int, **run) -> tuple:
    """(stress (3, 3) GPa, its error (3, 3), BlockAverage of the stress, record) of `lammps_nvt_record(**run)`."""
    rec = lammps_nvt_record(params, positions_A, cell_A, **run)
    avg: BlockAverage = block_average(rec[:, :6], max_blocks=max_blocks)
    return voigt_to_tensor(avg.mean), voigt_to_tensor(avg.error), avg, rec


BAROSTATS = ("nph-langevin", "npt", "berendsen-langevin")


def lammps_npt_lattice_record(params: TersoffParams, *, cells: int, a_start_A: float, temperature_K: float,
                              dt_fs: float, damping_fs: float, pdamp_fs: float, equilibration_steps: int,
                              production_steps: int, record_every: int, seed: int, barostat: str,
                              bulk_modulus_GPa: float) -> np.ndarray:
    """The production record (M, 3) of a LAMMPS run of the cubic n = `cells` sample at zero pressure:
    lattice parameter lx/n (Å; cubic `iso` coupling), kinetic temperature (K), pressure (GPa).
    `barostat`: nph-langevin = fix nph iso 0 0 pdamp + fix langevin T T damp seed zero yes (the NPT
    ensemble, MTK barostat); npt = fix npt (Nosé–Hoover chains on both); berendsen-langevin =
    fix nve + fix langevin + fix press/berendsen iso 0 0 pdamp modulus K (not the NPT ensemble, but its
    mean pressure is zero: small volume fluctuations, the zero-stress volume)."""
    if barostat not in BAROSTATS:
        raise ValueError(f"barostat {barostat!r}: expected one of {BAROSTATS}")
    from msdem.crystal import diamond_cell

    pos, cell = diamond_cell(a_start_A, cells)
    t = float(temperature_K)
    damp = float(damping_fs) * 1e-3
    pdamp = float(pdamp_fs) * 1e-3
    modulus_bar = float(bulk_modulus_GPa) / BAR_TO_GPA
    lang = f"fix lang all langevin {t!r} {t!r} {damp!r} {int(seed)} zero yes"
    fixes = {"nph-langevin": f"fix baro all nph iso 0.0 0.0 {pdamp!r}\n{lang}",
             "npt": f"fix baro all npt temp {t!r} {t!r} {damp!r} iso 0.0 0.0 {pdamp!r}",
             "berendsen-langevin": f"change_box all ortho\nfix integ all nve\n{lang}\n"
                                   f"fix baro all press/berendsen iso 0.0 0.0 {pdamp!r} modulus {modulus_bar!r}",
             }[barostat]
    lmp = new_lammps()
    try:
        with tempfile.TemporaryDirectory(prefix="msdem_npt_") as tmp:
            setup_tersoff(lmp, params, pos, cell)
            out = Path(tmp) / "record.txt"
            lmp.commands_string(f"""
                timestep {float(dt_fs) * 1e-3!r}
                velocity all create {t!r} {int(seed) + 1} mom yes rot no dist gaussian
                {fixes}
                run {int(equilibration_steps)}
                variable alat equal lx/{int(cells)}
                fix rec all ave/time 1 1 {int(record_every)} v_alat c_thermo_temp c_thermo_press file {out}
                run {int(production_steps)}
                unfix rec
                """)
            data = np.loadtxt(out, comments="#", ndmin=2)
    finally:
        lmp.close()
    rec = data[:, 1:4].copy()
    rec[:, 2] *= BAR_TO_GPA
    return rec
