"""Loading and driving LAMMPS (the `lammps[mpi]` wheel) from Python.

The wheel needs `libmpi.so.12` from the mpich wheel; it is loaded here with RTLD_GLOBAL before
`import lammps`, so users never set LD_LIBRARY_PATH.
"""

from __future__ import annotations

import ctypes
import glob
import os
import sys
import tempfile
from pathlib import Path

import numpy as np

from msdem.tersoff.params import TersoffParams
from msdem.units import BAR_TO_GPA, MASS_SI_AMU

_LOADED = False


def _load_mpi() -> None:
    global _LOADED
    if _LOADED:
        return
    candidates = [os.path.join(sys.prefix, "lib", "libmpi.so.12")]
    candidates += glob.glob(os.path.join(sys.prefix, "lib", "python*", "site-packages", "mpich", "**", "libmpi.so.12"), recursive=True)
    for lib in candidates:
        if os.path.exists(lib):
            ctypes.CDLL(lib, mode=ctypes.RTLD_GLOBAL)
            break
    _LOADED = True


def drop_stale_pmi(environ=os.environ) -> list[str]:
    """Remove the PMI_* variables when PMI_FD names no open descriptor, and return their names.

    A rule run by the Slurm executor inherits the job step's PMI variables (MpiDefault=pmi2) but not the
    descriptor (Snakemake's shell closes it), and MPICH's MPI_Init, which LAMMPS calls, then aborts
    ("PMI_Init returned -1"). Without PMI_FD the process initializes as a serial run (singleton)."""
    fd = environ.get("PMI_FD")
    if fd is None:
        return []
    try:
        os.fstat(int(fd))
        return []
    except (OSError, ValueError):
        stale = [k for k in environ if k.startswith("PMI_")]
        for k in stale:
            del environ[k]
        return stale


def new_lammps(extra_args=()):
    """A LAMMPS instance with screen and log output off."""
    _load_mpi()
    drop_stale_pmi()
    from lammps import lammps

    return lammps(cmdargs=["-screen", "none", "-log", "none", "-nocite", *extra_args])


def potentials_dir() -> Path:
    """Folder of the potential files shipped with the lammps wheel."""
    _load_mpi()
    import lammps

    return Path(lammps.__file__).parent / "share" / "lammps" / "potentials"


def shipped_potential(spec: str):
    """TersoffParams of "paper_table2" (the paper's Table 2 set) or "FILE[:ELEMENT]" from the lammps
    wheel's potentials folder (e.g. Si.tersoff, SiCGe.tersoff:Si(C)): the benchmarks' --potential."""
    from msdem.tersoff import PAPER_TABLE2, TersoffParams

    if spec == "paper_table2":
        return PAPER_TABLE2
    path, _, element = spec.partition(":")
    return TersoffParams.from_lammps(potentials_dir() / path, element or None)


def lammps_frame(cell) -> tuple[np.ndarray, np.ndarray]:
    """(L, Q): LAMMPS's lower-triangular cell L = cell @ Q, with Q orthogonal (x_lmp = x @ Q)."""
    q, r = np.linalg.qr(np.asarray(cell, float).T)
    signs = np.sign(np.diag(r))
    signs[signs == 0] = 1.0
    q = q * signs
    lower = np.asarray(cell, float) @ q
    lower[np.abs(lower) < 1e-14] = 0.0
    return lower, q


def setup_tersoff(lmp, params: TersoffParams, positions, cell, pbc=(True, True, True), workdir=None):
    """Create box, atoms and the pair style of one single-species Tersoff system.

    Returns the rotation Q from our frame to LAMMPS's (x_lmp = x @ Q). The potential file goes to
    `workdir` (kept) or to a temporary folder removed once pair_coeff has read it.
    """
    lower, q = lammps_frame(cell)
    frac = np.asarray(positions, float) @ np.linalg.inv(np.asarray(cell, float))
    for ax in range(3):  # LAMMPS creates only atoms inside the box: wrap periodic directions
        if pbc[ax]:
            frac[:, ax] -= np.floor(frac[:, ax])
    pos = frac @ lower
    xx, yy, zz = (float(lower[k, k]) for k in range(3))
    xy, xz, yz = float(lower[1, 0]), float(lower[2, 0]), float(lower[2, 1])
    bnd = " ".join("p" if p else "s" for p in pbc)
    lmp.commands_string(
        f"""
        units metal
        atom_style atomic
        atom_modify map array sort 0 0.0
        boundary {bnd}
        box tilt large
        region box prism 0 {xx!r} 0 {yy!r} 0 {zz!r} {xy!r} {xz!r} {yz!r} units box
        create_box 1 box
        mass 1 {MASS_SI_AMU}
        """
    )
    n = len(pos)
    lmp.create_atoms(n, list(range(1, n + 1)), [1] * n, pos.ravel().tolist(), shrinkexceed=True)
    if lmp.get_natoms() != n:
        raise RuntimeError(f"LAMMPS created {lmp.get_natoms()} of {n} atoms")
    with tempfile.TemporaryDirectory(prefix="msdem_lmp_") as own_dir:  # LAMMPS reads it at pair_coeff
        pot = Path(workdir or own_dir) / "pot.tersoff"
        params.write_lammps(pot)
        lmp.commands_string(f"pair_style tersoff\npair_coeff * * {pot} {params.element}")
    lmp.commands_string(
        f"""
        neighbor 1.0 bin
        compute pvir all pressure NULL virial
        thermo_style custom step pe c_pvir[1] c_pvir[2] c_pvir[3] c_pvir[4] c_pvir[5] c_pvir[6]
        """
    )
    return q


def lammps_energy_forces_stress(params: TersoffParams, positions, cell, pbc=(True, True, True)):
    """Energy (eV), forces (N,3) eV/Å and virial stress (3,3) GPa, tension positive, in our frame."""
    lmp = new_lammps()
    try:
        q = setup_tersoff(lmp, params, positions, cell, pbc)
        lmp.command("run 0")
        energy = lmp.get_thermo("pe")
        nlocal = lmp.extract_global("nlocal")
        ids = np.asarray(lmp.numpy.extract_atom("id"))[:nlocal].astype(int)
        f = np.array(lmp.numpy.extract_atom("f"))[:nlocal]
        forces = np.empty_like(f)
        forces[ids - 1] = f
        from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR

        pv = np.array(lmp.numpy.extract_compute("pvir", LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR))  # xx yy zz xy xz yz, bar
        p_lmp = np.array([[pv[0], pv[3], pv[4]], [pv[3], pv[1], pv[5]], [pv[4], pv[5], pv[2]]])
        stress = -(q @ p_lmp @ q.T) * BAR_TO_GPA
        return energy, forces @ q.T, stress
    finally:
        lmp.close()


def lammps_energy_per_atom(params: TersoffParams, a_A: float):
    """energy_per_atom(F, relax) of the 8-atom cubic diamond cell computed by LAMMPS (relaxation
    by conjugate gradients at fixed cell), for `properties.finite_difference_properties`."""
    from msdem.crystal import diamond_cell


    def energy_per_atom(f, relax):
        pos, cell = diamond_cell(a_A, 1, deformation=f)
        lmp = new_lammps()
        try:
            setup_tersoff(lmp, params, pos, cell)
            if relax:
                lmp.commands_string("min_style cg\nmin_modify line quadratic\nminimize 0.0 1.0e-13 10000 100000")
            else:
                lmp.command("run 0")
            return lmp.get_thermo("pe") / len(pos)
        finally:
            lmp.close()

    return energy_per_atom


def lammps_relaxed_stress(params: TersoffParams, positions, cell, ftol_eV_A: float = 1e-10):
    """Relax the atoms at fixed periodic cell by LAMMPS CG; returns (energy eV, stress (3,3) GPa in
    our frame, tension positive)."""
    lmp = new_lammps()
    try:
        q = setup_tersoff(lmp, params, positions, cell)
        lmp.commands_string(f"min_style cg\nminimize 0.0 {ftol_eV_A} 100000 1000000")
        from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR

        pv = np.array(lmp.numpy.extract_compute("pvir", LMP_STYLE_GLOBAL, LMP_TYPE_VECTOR))
        p_lmp = np.array([[pv[0], pv[3], pv[4]], [pv[3], pv[1], pv[5]], [pv[4], pv[5], pv[2]]])
        return lmp.get_thermo("pe"), -(q @ p_lmp @ q.T) * BAR_TO_GPA
    finally:
        lmp.close()
