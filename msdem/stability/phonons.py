"""Lattice-dynamical stability of diamond for a candidate (`msdem stability-phonons`).

Harmonic phonons by finite displacements (phonopy's displacement API), the forces from the numba
Tersoff kernel through the ASE calculator `msdem.calculators.Tersoff`:

    cubic 8-atom cell at the candidate's own a0 (numba a0, `msdem.properties.equilibrium_lattice_constant`),
    fcc primitive cell, supercell `supercell` × the cubic cell (default 3: 216 atoms, whose
    6.5 a0 ... 16 Å span holds the full force-constant range of a 3 Å cutoff), displacement
    0.01 Å, force constants symmetrized (translational invariance, index symmetry).

Bands on the standard fcc path Γ–X–W–K–Γ–L (fractions of the primitive reciprocal vectors of
a1 = a/2 (0,1,1), a2 = a/2 (1,0,1), a3 = a/2 (1,1,0): X = (½,0,½), W = (½,¼,¾), K = (⅜,⅜,¾),
L = (½,½,½)) and on a Γ-centred `mesh`³ grid; phonopy reports an imaginary frequency as a
negative number. Checks and their defaults:

    min_frequency_THz = -0.05   lowest band (and mesh) frequency. Acoustic branches at Γ come
                                out at |ν| ≲ 1e-3 THz after symmetrization; a shear instability
                                as weak as C44 = -1 GPa gives about -0.1 THz one tenth of the way
                                to X, so -0.05 THz separates noise from instability.
    Born criteria (cubic)       C11 - C12 > 0, C11 + 2 C12 > 0, C44 > 0 (relaxed C44), from
                                the paper's eq. 16 on the numba kernel, Richardson-extrapolated
                                (`msdem.properties.richardson_properties`; the exact JAX constants
                                to about 1e-9).
                                The long-wavelength limit of the phonon check, stated directly,
                                so a rejection names the elastic constant.

`verlet_dt_limit_fs` = 2/ω_max is reported too: velocity Verlet diverges for ω dt > 2, so a set
whose limit is below the MD time step (1 fs) cannot survive `stability-md` (18 THz -> 17.5 fs).

The Γ optical (Raman) frequency is reported against experiment, 15.5 THz (the 520 cm⁻¹ Raman
line of silicon is 15.6 THz at room temperature); it is not a pass/fail check here (it is one
of the transferability entries).
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import time
from dataclasses import dataclass

import numpy as np

from msdem.crystal import PRIM_CELL
from msdem.errors import InputError
from msdem.properties import equilibrium_lattice_constant
from msdem.stability import SCHEMA_VERSION, UNSTABLE, check, finish, params_dict
from msdem.units import FS_PER_PS

log = logging.getLogger(__name__)

#: experimental Γ optical frequency of silicon (THz), as quoted by the issue (Raman 520 cm⁻¹)
GAMMA_OPTICAL_EXP_THZ = 15.5

SPECIAL_POINTS = {
    "Γ": (0.0, 0.0, 0.0), "X": (0.5, 0.0, 0.5), "W": (0.5, 0.25, 0.75), "K": (0.375, 0.375, 0.75),
    "L": (0.5, 0.5, 0.5),
}
BAND_PATH = ("Γ", "X", "W", "K", "Γ", "L")


@dataclass(frozen=True)
class PhononSettings:
    supercell: int = 3  # × the 8-atom cubic cell
    displacement_A: float = 0.01
    points_per_segment: int = 51
    mesh: int = 8  # 0: no mesh check
    min_frequency_THz: float = -0.05
    born: bool = True  # check the Born criteria with richardson_properties (eq. 16, numba, under a second)

    def validate(self) -> "PhononSettings":
        if self.supercell < 1 or self.points_per_segment < 2 or self.mesh < 0:
            raise InputError(f"phonon settings: supercell ({self.supercell}) >= 1, points_per_segment "
                             f"({self.points_per_segment}) >= 2 and mesh ({self.mesh}) >= 0 expected")
        if not (0 < self.displacement_A < 0.2):
            raise InputError(f"phonon settings: displacement_A = {self.displacement_A} must be in (0, 0.2) Å")
        return self


def diamond_phonopy(params, a0: float, supercell: int = 3, displacement_A: float = 0.01):
    """A phonopy object with force constants of diamond at `a0`, forces from msdem.calculators.Tersoff."""
    from msdem.crystal import DIAMOND_BASIS

    return cubic_cell_phonopy(params, a0 * np.eye(3), DIAMOND_BASIS.copy(), supercell, displacement_A)


def cubic_cell_phonopy(params, cell_A, frac, supercell: int = 3, displacement_A: float = 0.01):
    """Force constants (finite displacements, symmetrized) of the 8-atom cubic cell `cell_A` (rows: lattice
    vectors, Å; any shape) with fractional positions `frac` (8, 3), on the fcc primitive cell PRIM_CELL and
    a `supercell`³ supercell of it; forces from msdem.calculators.Tersoff."""
    from ase import Atoms
    from phonopy import Phonopy
    from phonopy.structure.atoms import PhonopyAtoms

    from msdem.calculators import Tersoff
    from msdem.units import MASS_SI_AMU

    unit = PhonopyAtoms(symbols=["Si"] * 8, cell=np.asarray(cell_A, float), scaled_positions=np.asarray(frac, float),
                        masses=[MASS_SI_AMU] * 8)
    ph = Phonopy(unit, supercell_matrix=np.eye(3, dtype=int) * supercell, primitive_matrix=PRIM_CELL)
    ph.generate_displacements(distance=displacement_A)
    calc = Tersoff(params)
    forces = []
    for sc in ph.supercells_with_displacements:
        atoms = Atoms(symbols=["Si"] * len(sc), cell=sc.cell, scaled_positions=sc.scaled_positions, pbc=True)
        atoms.calc = calc
        forces.append(np.array(atoms.get_forces()))
    ph.forces = forces
    ph.produce_force_constants()
    ph.symmetrize_force_constants()
    return ph


def strained_cubic_cell(params, a0: float, strain_lattice, fmax_eV_A: float = 1e-8):
    """The 8-atom cubic cell homogeneously strained by the lattice-frame Green–Lagrange strain
    `strain_lattice` (3, 3): cell a0·U (rows), U = (I + 2E)^½ (the symmetric stretch: rotation-free), and
    its fractional positions (8, 3), inner coordinates (the sublattice shift) relaxed by the CPU sample
    engine to `fmax_eV_A`."""
    from msdem.sample.factory import make_backend
    from msdem.sample.state import SampleSettings

    e = np.asarray(strain_lattice, float)
    w, v = np.linalg.eigh(np.eye(3) + 2.0 * 0.5 * (e + e.T))
    if not np.all(w > 0):
        raise InputError(f"strain {e.tolist()}: I + 2E is not positive definite")
    u = (v * np.sqrt(w)) @ v.T
    settings = _relax_settings(SampleSettings).replace(fmax_eV_A=fmax_eV_A)
    batch = make_backend(params, np.eye(3)[None], settings, device="cpu", a_A=a0, seed=0)
    out = batch.relax(u[None])
    if not out["converged"][0]:
        raise RuntimeError(f"strained cell at E = {e.tolist()}: inner relaxation did not reach {fmax_eV_A} eV/Å")
    return batch.cells(u[None])[0], batch.save_positions()[0]


def strained_phonopy(params, a0: float, strain_lattice, supercell: int = 3, displacement_A: float = 0.01,
                     fmax_eV_A: float = 1e-8):
    """`cubic_cell_phonopy` of `strained_cubic_cell` (the reference `DirectPhonons` is tested against)."""
    cell, frac = strained_cubic_cell(params, a0, strain_lattice, fmax_eV_A)
    return cubic_cell_phonopy(params, cell, frac, supercell, displacement_A)


#: THz per sqrt(eV / (Å² amu)) / 2π: ν = sqrt(λ) · this, λ an eigenvalue of the dynamical matrix in eV/(Å² amu)
THZ_PER_SQRT_EV_A2_AMU = float(np.sqrt(1.602176634e-19 / 1e-20 / 1.66053906660e-27) / (2.0 * np.pi) / 1e12)


class DirectPhonons:
    """Harmonic phonons of a (strained) diamond crystal given as its 8-atom cubic cell, without phonopy's
    symmetry machinery: the two sublattices' representative atoms displaced by ±`displacement_A` along x,
    y, z in the `supercell`³ supercell (12 force evaluations, central differences), the acoustic sum rule
    imposed on the self term, and the 6 × 6 dynamical matrix of the fcc primitive cell summed over
    minimum-image neighbours (exact while the force constants vanish beyond half the supercell, which
    __init__ checks). An order of magnitude cheaper than `cubic_cell_phonopy` (whose symmetry search and
    permutation tables take most of its time; benchmarks/macro_step.py), to which tests hold it; `frequencies(q)` takes q as fractions of the
    primitive reciprocal vectors, like phonopy's, and returns THz, imaginary as negative."""

    def __init__(self, params, cell_A, frac, supercell: int = 3, displacement_A: float = 0.01,
                 range_tol: float = 1e-6):
        from msdem.tersoff.kernel import TersoffNumba
        from msdem.units import MASS_SI_AMU

        cell = np.asarray(cell_A, float)
        frac = np.asarray(frac, float)
        n = int(supercell)
        shifts = np.array([(i, j, k) for i in range(n) for j in range(n) for k in range(n)], float)
        sc_frac = ((frac[None, :, :] + shifts[:, None, :]) / n).reshape(-1, 3)  # (n³·8, 3), cell-major
        sc_cell = n * cell
        pos = sc_frac @ sc_cell
        # sublattice of each atom from its own position (x = 0, ½: A; ¼, ¾: B; relaxation shifts are ≪ ⅛)
        sublattice = np.tile(np.round(4 * frac[:, 0]).astype(int) % 2, len(shifts))
        if len(frac) != 8 or np.count_nonzero(sublattice[:8]) != 4:
            raise ValueError("DirectPhonons: expected the 8-atom cubic diamond cell (four atoms on each sublattice)")
        engine = TersoffNumba(params)
        reps = [int(np.flatnonzero(sublattice == s)[0]) for s in (0, 1)]
        phi = np.zeros((2, 3, len(pos), 3))  # Φ(s α; j β), eV/Å²
        for s, r in enumerate(reps):
            for a in range(3):
                f = []
                for sign in (1.0, -1.0):
                    x = pos.copy()
                    x[r, a] += sign * displacement_A
                    f.append(engine.compute(x, sc_cell)[1])
                phi[s, a] = -(f[0] - f[1]) / (2.0 * displacement_A)
            phi[s, :, r, :] -= phi[s].sum(axis=1)  # acoustic sum rule: Σ_j Φ(s α; j β) = 0
        d = sc_frac[None, :, :] - sc_frac[reps][:, None, :]
        d -= np.round(d)  # minimum image (fractions of the supercell)
        far = np.max(np.abs(d), axis=2) > 0.5 - 1.0 / (4 * n)  # within a quarter cubic cell of the boundary
        size = np.max(np.abs(phi))
        if np.any(np.abs(phi.transpose(0, 2, 1, 3)[far]) > range_tol * size):
            raise ValueError(f"force constants reach the {n}³ supercell's boundary: a larger supercell is needed")
        self.phi, self.sublattice, self.mass = phi, sublattice, float(MASS_SI_AMU)
        self.d_cart = d @ sc_cell  # (2, N, 3) Å
        coupled = np.any(phi != 0.0, axis=(1, 3))  # (2, N): beyond the potential's range the forces are unchanged
        self.partners = [[np.flatnonzero(coupled[s] & (sublattice == t)) for t in (0, 1)] for s in (0, 1)]
        self.prim = PRIM_CELL @ cell  # primitive lattice vectors (rows) of the strained crystal
        self.recip = 2.0 * np.pi * np.linalg.inv(self.prim).T  # rows b_i, b_i · a_j = 2π δij

    def dynamical_matrices(self, qpoints) -> np.ndarray:
        """(Q, 6, 6) Hermitian dynamical matrices, eV/(Å² amu), at q fractions of the reciprocal vectors."""
        q = np.atleast_2d(np.asarray(qpoints, float)) @ self.recip
        dm = np.zeros((len(q), 6, 6), complex)
        for s in range(2):
            for t in range(2):
                on = self.partners[s][t]  # the atoms of sublattice t that atom s couples to (others: exactly 0)
                phase = np.exp(1j * (q @ self.d_cart[s][on].T))  # (Q, J)
                dm[:, 3 * s:3 * s + 3, 3 * t:3 * t + 3] = np.einsum("qj,ajb->qab", phase, self.phi[s][:, on, :])
        dm = 0.5 * (dm + np.conj(np.transpose(dm, (0, 2, 1))))
        return dm / self.mass

    def frequencies(self, qpoints) -> np.ndarray:
        """(Q, 6) frequencies, THz, ascending; imaginary ones negative (phonopy's convention)."""
        lam = np.linalg.eigvalsh(self.dynamical_matrices(qpoints))
        return np.sign(lam) * np.sqrt(np.abs(lam)) * THZ_PER_SQRT_EV_A2_AMU


def gamma_mesh(mesh: int) -> np.ndarray:
    """The Γ-centred mesh³ grid of q fractions, each in [−½, ½)."""
    f = (np.arange(mesh) / mesh + 0.5) % 1.0 - 0.5
    return np.array(np.meshgrid(f, f, f, indexing="ij")).reshape(3, -1).T


@functools.cache
def _relax_settings(settings_cls):
    """An 8-atom sample's settings for an unperturbed inner relaxation (the schema read once)."""
    return settings_cls.from_config(cells=1, fmax_rel=None, predict=False, perturb_A=0.0, max_steps=200000)


def band_qpoints(path=BAND_PATH, points: int = 51) -> list[np.ndarray]:
    """The path as phonopy wants it: one (points, 3) array per segment, end points included."""
    out = []
    for a, b in zip(path[:-1], path[1:]):
        qa, qb = np.array(SPECIAL_POINTS[a]), np.array(SPECIAL_POINTS[b])
        out.append(qa + np.linspace(0.0, 1.0, points)[:, None] * (qb - qa))
    return out


def frequencies_at(ph, qpoints) -> np.ndarray:
    """(n_q, n_branch) frequencies in THz at q-points in primitive reciprocal coordinates."""
    ph.run_qpoints(np.atleast_2d(np.asarray(qpoints, float)))
    return np.asarray(ph.qpoints.frequencies)


def gamma_optical_THz(ph) -> float:
    """Mean of the three optical frequencies at Γ (triply degenerate in diamond)."""
    freqs = np.sort(frequencies_at(ph, [0.0, 0.0, 0.0])[0])
    return float(np.mean(freqs[3:]))


def phonon_check(params, settings: PhononSettings = PhononSettings(), name: str = "candidate",
                 potential: str | None = None, bands_netcdf=None) -> dict:
    """The JSON record of `msdem stability-phonons` (see the module docstring)."""
    settings.validate()
    t0 = time.perf_counter()
    record = {
        "kind": "stability-phonons", "schema_version": SCHEMA_VERSION, "candidate": name,
        "potential": None if potential is None else str(potential), "params": params_dict(params),
        "settings": dataclasses.asdict(settings), "measured": {}, "checks": {}, "reasons": [],
    }
    try:
        a0 = equilibrium_lattice_constant(params)
    except InputError as exc:
        record.update(status=UNSTABLE, reasons=[f"a0: {exc}"])
        return record
    m = record["measured"]
    m["a0_A"] = a0
    try:
        ph = diamond_phonopy(params, a0, settings.supercell, settings.displacement_A)
        paths = band_qpoints(BAND_PATH, settings.points_per_segment)
        ph.run_band_structure(paths, labels=list(BAND_PATH))
        bs = ph.band_structure
        freqs = [np.asarray(f) for f in bs.frequencies]
    except Exception as exc:  # noqa: BLE001 - a broken candidate must not stop the screen
        record.update(status=UNSTABLE, reasons=[f"phonon calculation failed: {type(exc).__name__}: {exc}"])
        return record
    if not all(np.all(np.isfinite(f)) for f in freqs):
        record.update(status=UNSTABLE, reasons=["phonon frequencies are not finite"])
        return record
    seg_min = {f"{a}-{b}": float(f.min()) for (a, b), f in zip(zip(BAND_PATH[:-1], BAND_PATH[1:]), freqs)}
    band_min = min(seg_min.values())
    m["band_path"] = "–".join(BAND_PATH)
    m["min_frequency_band_THz"] = band_min
    m["min_frequency_by_segment_THz"] = seg_min
    m["max_frequency_band_THz"] = float(max(f.max() for f in freqs))
    # velocity Verlet is stable for ω dt < 2: the largest usable step for the MD screen (fs)
    m["verlet_dt_limit_fs"] = 2.0 / (2.0 * np.pi * m["max_frequency_band_THz"]) * FS_PER_PS
    special = frequencies_at(ph, list(SPECIAL_POINTS.values()))
    m["special_points_THz"] = {k: [float(x) for x in np.sort(f)] for k, f in zip(SPECIAL_POINTS, special)}
    nu_g = gamma_optical_THz(ph)
    m["gamma_optical_THz"] = nu_g
    m["gamma_optical_exp_THz"] = GAMMA_OPTICAL_EXP_THZ
    m["gamma_optical_rel_error"] = (nu_g - GAMMA_OPTICAL_EXP_THZ) / GAMMA_OPTICAL_EXP_THZ
    lim = settings.min_frequency_THz
    record["checks"]["band_real"] = check(band_min, lim, band_min >= lim,
                                          "lowest frequency on Γ–X–W–K–Γ–L >= limit (THz; imaginary < 0)")
    if settings.mesh:
        ph.run_mesh([settings.mesh] * 3, is_gamma_center=True)
        mesh_min = float(np.min(ph.mesh.frequencies))
        m["min_frequency_mesh_THz"] = mesh_min
        record["checks"]["mesh_real"] = check(mesh_min, lim, mesh_min >= lim,
                                              f"lowest frequency on a Γ-centred {settings.mesh}³ mesh >= limit (THz)")
    if settings.born:
        born_checks(params, m, record["checks"])
    if bands_netcdf:
        write_bands_netcdf(bands_netcdf, bs, freqs, name)
    m["wall_s"] = time.perf_counter() - t0
    return finish(record)


def born_checks(params, measured: dict, checks: dict) -> None:
    """Born's criteria of a cubic crystal from its elastic constants (GPa) at its own a0: the paper's eq. 16
    on the numba kernel, Richardson-extrapolated (msdem.properties.richardson_properties: no JAX, whose import,
    tracing and compilation were 8 of a check's 14 s; within about 1e-9 of the exact constants, tested)."""
    from msdem.properties import PROPERTY_KEYS, equilibrium_lattice_constant, richardson_properties

    try:
        a0 = equilibrium_lattice_constant(params)
        props = {"a0": a0, **richardson_properties(params, a0)}
    except InputError as exc:
        checks["born"] = check(None, None, False, f"elastic constants unavailable: {exc}")
        return
    el = {k: float(props[k]) for k in ("a0", "B", "C11", "C12", "C44_0", "C44")}
    measured["elastic_GPa"] = el
    # all of `msdem properties` (PROPERTY_KEYS): the winner's results/properties/best.json is copied
    # from here (msdem.stability.winner_properties), so they are not recomputed after the screen
    measured["diamond_properties"] = {k: float(props[k]) for k in PROPERTY_KEYS}
    c11, c12, c44 = el["C11"], el["C12"], el["C44"]
    checks["born_C11_minus_C12"] = check(c11 - c12, 0.0, c11 - c12 > 0, "C11 - C12 > 0 (GPa; tetragonal shear)")
    checks["born_C11_plus_2C12"] = check(c11 + 2 * c12, 0.0, c11 + 2 * c12 > 0, "C11 + 2 C12 > 0 (GPa; bulk)")
    checks["born_C44"] = check(c44, 0.0, c44 > 0, "C44 > 0 (GPa; relaxed shear)")


def write_bands_netcdf(path, bs, freqs, name: str) -> None:
    """The band structure as netCDF (distance along the path, branch), CF-style attributes."""
    import xarray as xr

    dist = np.concatenate([np.asarray(d) for d in bs.distances])
    nu = np.concatenate(freqs)
    seg = np.concatenate([np.full(len(f), k) for k, f in enumerate(freqs)])
    ds = xr.Dataset(
        {"frequency": (("q", "branch"), nu, {"units": "THz", "long_name": "phonon frequency (negative: imaginary)"}),
         "segment": (("q",), seg, {"long_name": "index of the path segment", "labels": "–".join(BAND_PATH)})},
        coords={"distance": (("q",), dist, {"units": "1/Å", "long_name": "distance along the path (phonopy, no 2π)"})},
        attrs={"candidate": name, "path": "–".join(BAND_PATH)},
    )
    from msdem.io_utils import atomic_write_netcdf

    atomic_write_netcdf(ds, path)
