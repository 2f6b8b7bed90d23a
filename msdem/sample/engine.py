"""Batched atomic samples (the paper's eq. 7–9): deform, relax at 0 K by FIRE, measure stress.

Sample s: n×n×n cubic diamond cells at the potential's a0, basis B = n·a0·I, lattice rotation
Q_s; deformed by D_s the atoms sit at P_g = D_s·Q_s·B·P (P fractional) in the periodic cell
D_s·Q_s·B (eq. 7). The relaxed fractional positions are kept and mapped affinely to the next D
(warm start: "the obtained positions are used on the next step as initial conditions"), moved by
the predicted first-order inner displacement of the strain increment (msdem/sample/predict.py).

Stress (eq. 9) is the Cauchy stress σ = (1/V)(−Σ m (v − v̄)(v − v̄)ᵀ + W), W = Σ_bonds ∂E/∂d ⊗ d,
V = |det D·Q·B|, in GPa, tension positive, in the global frame: σ = −P with P the LAMMPS
pressure tensor (the paper's eq. 9 mixes the two sign conventions; we follow LAMMPS/ASE). At 0 K
the kinetic part vanishes: the relaxed state is static.

CPU: numba `prange` over samples; per sample the neighbour topology (atom, image shift) is
reused while a rigorous bound on the change of every bond vector, 2·max|Δx| + t_max·Σ|Δcell_a|,
stays below the skin, and rebuilt otherwise: tested at the start of a relaxation and again after
every FIRE move (the cell is fixed during a relaxation, so the bound grows only with the atoms'
displacements; at finite strain, or from a perturbed start, atoms can travel further than the skin
within one relaxation). After the relaxation: the bonds in the cutoff zone R − D < r < R + D and the
deviation of the relaxed state from the n = 1 lattice periodicity (msdem/sample/backend.py).
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from msdem.sample.backend import SampleBackend
from msdem.tersoff.kernel import build_neighbors, det3, efv_core, inverse3, max_image_shift
from msdem.units import EV_PER_A3_TO_GPA, FORCE_PER_MASS_TO_A_PER_PS2, MASS_SI_AMU

# FIRE (Bitzek et al., PRL 97, 170201 (2006)) constants
_N_MIN, _F_INC, _F_DEC, _ALPHA0, _F_ALPHA = 5, 1.1, 0.5, 0.1, 0.99


@nb.njit(cache=True, inline="always")
def _max_force(f):
    best = 0.0
    for i in range(f.shape[0]):
        v = f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1] + f[i, 2] * f[i, 2]
        if v > best:
            best = v
    return math.sqrt(best)


@nb.njit(cache=True, inline="always")
def _displacement_bound(pos, ref_pos, tmax, dcell):
    """2·max|Δx| + t_max·Σ|Δcell_a|: a rigorous bound on the change of every bond vector since the last
    neighbour build (positions ref_pos, cells that differ by Σ|Δcell_a| = dcell)."""
    disp = 0.0
    for i in range(pos.shape[0]):
        dd = 0.0
        for q in range(3):
            dd += (pos[i, q] - ref_pos[i, q]) ** 2
        disp = max(disp, dd)
    return 2.0 * math.sqrt(disp) + tmax * dcell


@nb.njit(cache=True)
def _build(s, pos, cell, count, nbr_j, nbr_shift, ref_pos, ref_cell, tmax, rlist):
    """Rebuild the topology of sample s at `pos`; False if a list overflows the width K."""
    largest = build_neighbors(pos, cell, np.ones(3, dtype=np.bool_), rlist, count[s], nbr_j[s], nbr_shift[s])
    if largest > nbr_j.shape[2]:
        return False
    for i in range(pos.shape[0]):  # written out: an array-slice assignment costs numba seconds to compile
        for q in range(3):
            ref_pos[s, i, q] = pos[i, q]
    for a in range(3):
        for q in range(3):
            ref_cell[s, a, q] = cell[a, q]
    tmax[s] = max_image_shift(count[s], nbr_shift[s])
    return True


@nb.njit(cache=True)
def cutoff_zone_bonds(pos, cell, count, nbr_j, nbr_shift, r_lo, r_hi):
    """Bonds (each once) of one sample with r_lo < r < r_hi (the Tersoff cutoff zone R − D < r < R + D),
    from its full neighbour list."""
    n = 0
    for i in range(pos.shape[0]):
        for a in range(count[i]):
            j = nbr_j[i, a]
            r2 = 0.0
            for q in range(3):
                x = pos[j, q] - pos[i, q]
                for b in range(3):
                    x += nbr_shift[i, a, b] * cell[b, q]
                r2 += x * x
            r = math.sqrt(r2)
            if r_lo < r < r_hi:
                n += 1
    return n // 2


@nb.njit(cache=True)
def periodicity_deviation(frac, cell, partner, n_cells):
    """Largest |(x_π(i) − x_i) − a_c| (Å) over atoms i and the three cubic-cell translations a_c = cell_c / n
    (π(i) the atom a_c away from i in the perfect lattice, `partner` (3, N)): 0 while the sample keeps the
    lattice periodicity of one cubic cell (n = 1); translation invariant."""
    worst = 0.0
    inv_n = 1.0 / n_cells
    for c in range(3):
        for i in range(frac.shape[0]):
            j = partner[c, i]
            d = np.empty(3)
            for q in range(3):
                x = frac[j, q] - frac[i, q] - (inv_n if q == c else 0.0)
                d[q] = x - np.floor(x + 0.5)
            dd = 0.0
            for q in range(3):
                y = d[0] * cell[0, q] + d[1] * cell[1, q] + d[2] * cell[2, q]
                dd += y * y
            worst = max(worst, dd)
    return math.sqrt(worst)


@nb.njit(cache=True)
def _relax_one(s, frac, cells, count, nbr_j, nbr_shift, ref_pos, ref_cell, tmax, p, skin, gamma, dstrain, tol,
               max_steps, dt0, dt_max, acc, perturb_of, dfrac, partner, n_cells, out_stress, out_energy, out_fmax,
               out_steps, out_builds, out_zone, out_dev):
    natoms = frac.shape[1]
    k = nbr_j.shape[2]
    cell = cells[s]
    fmax_tol = tol[s]
    rlist = p[10] + p[11] + skin
    # warm start: the last relaxed fractional positions plus the predicted inner displacement Γ : ΔE'
    # (plus the seeded perturbation of the samples that get one)
    start = np.empty((natoms, 3))
    row = perturb_of[s]
    for i in range(natoms):
        for q in range(3):
            x = frac[s, i, q]
            for c in range(6):
                x += gamma[i, q, c] * dstrain[s, c]
            if row >= 0:
                x += dfrac[row, i, q]
            start[i, q] = x
    pos = np.empty((natoms, 3))
    for i in range(natoms):
        for q in range(3):
            pos[i, q] = start[i, 0] * cell[0, q] + start[i, 1] * cell[1, q] + start[i, 2] * cell[2, q]
    # reuse the topology while no bond vector can have changed by more than the skin; the cell is fixed
    # during the relaxation, so after a build only the atoms' displacements count (checked every step)
    dcell = 0.0
    for a in range(3):
        dd = 0.0
        for q in range(3):
            dd += (cell[a, q] - ref_cell[s, a, q]) ** 2
        dcell += math.sqrt(dd)
    if _displacement_bound(pos, ref_pos[s], tmax[s], dcell) >= skin:
        if not _build(s, pos, cell, count, nbr_j, nbr_shift, ref_pos, ref_cell, tmax, rlist):
            out_steps[s] = -1  # caller enlarges K and retries
            return
        dcell = 0.0
        out_builds[s] += 1
    forces = np.empty((natoms, 3))
    vel = np.zeros((natoms, 3))
    virial = np.empty((3, 3))
    dv = np.empty((k, 3))
    rr = np.empty(k)
    fcv = np.empty(k)
    dfcv = np.empty(k)
    jv = np.empty(k, dtype=np.int64)
    cache = np.empty((5, k))
    energy = efv_core(pos, cell, count[s], nbr_j[s], nbr_shift[s], p, forces, virial, dv, rr, fcv, dfcv, jv, cache)
    fmax = _max_force(forces)
    dt = dt0
    alpha = _ALPHA0
    n_pos = 0
    steps = 0
    while fmax > fmax_tol and steps < max_steps:
        # FIRE: mix velocity towards the force direction, then a velocity-Verlet step
        pw = 0.0
        vv = 0.0
        ff = 0.0
        for i in range(natoms):
            for q in range(3):
                pw += forces[i, q] * vel[i, q]
                vv += vel[i, q] * vel[i, q]
                ff += forces[i, q] * forces[i, q]
        if pw > 0.0:
            mix = alpha * math.sqrt(vv / ff) if ff > 0.0 else 0.0
            for i in range(natoms):
                for q in range(3):
                    vel[i, q] = (1.0 - alpha) * vel[i, q] + mix * forces[i, q]
            n_pos += 1
            if n_pos > _N_MIN:
                dt = min(dt * _F_INC, dt_max)
                alpha *= _F_ALPHA
        else:
            n_pos = 0
            dt *= _F_DEC
            alpha = _ALPHA0
            vel[:, :] = 0.0
        for i in range(natoms):
            for q in range(3):
                vel[i, q] += 0.5 * dt * acc * forces[i, q]
                pos[i, q] += dt * vel[i, q]
        if _displacement_bound(pos, ref_pos[s], tmax[s], dcell) >= skin:  # moved beyond the skin: rebuild
            if not _build(s, pos, cell, count, nbr_j, nbr_shift, ref_pos, ref_cell, tmax, rlist):
                out_steps[s] = -1
                return
            dcell = 0.0
            out_builds[s] += 1
        energy = efv_core(pos, cell, count[s], nbr_j[s], nbr_shift[s], p, forces, virial, dv, rr, fcv, dfcv, jv,
                          cache)
        for i in range(natoms):
            for q in range(3):
                vel[i, q] += 0.5 * dt * acc * forces[i, q]
        fmax = _max_force(forces)
        steps += 1
    vol = abs(det3(cell))
    for a in range(3):
        for b in range(3):
            out_stress[s, a, b] = 0.5 * (virial[a, b] + virial[b, a]) / vol * EV_PER_A3_TO_GPA
    out_energy[s] = energy / natoms
    out_fmax[s] = fmax
    out_steps[s] = steps
    out_zone[s] = cutoff_zone_bonds(pos, cell, count[s], nbr_j[s], nbr_shift[s], p[10] - p[11], p[10] + p[11])
    inv = inverse3(cell)
    for i in range(natoms):
        for q in range(3):
            frac[s, i, q] = pos[i, 0] * inv[0, q] + pos[i, 1] * inv[1, q] + pos[i, 2] * inv[2, q]
    out_dev[s] = periodicity_deviation(frac[s], cell, partner, n_cells)


@nb.njit(cache=True, parallel=True)
def relax_batch(active, frac, cells, count, nbr_j, nbr_shift, ref_pos, ref_cell, tmax, p, skin, gamma, dstrain, tol,
                max_steps, dt0, dt_max, acc, perturb_of, dfrac, partner, n_cells, out_stress, out_energy, out_fmax,
                out_steps, out_builds, out_zone, out_dev):
    """Relax every active sample (parallel over samples), warm-started from frac + Γ : dstrain, sample s
    until its largest force is <= tol[s]; results into the out_* arrays."""
    for s in nb.prange(frac.shape[0]):
        if active[s]:
            # s as int64: prange's index is uint64, and a uint64 call compiled _relax_one (and _build) a second
            # time beside relax_batch_serial's int64 one (a multi-thread run's cold compile; the pipeline's 1-thread
            # scenes compile relax_batch_serial only)
            _relax_one(np.int64(s), frac, cells, count, nbr_j, nbr_shift, ref_pos, ref_cell, tmax, p, skin, gamma, dstrain, tol,
                       max_steps, dt0, dt_max, acc, perturb_of, dfrac, partner, n_cells, out_stress, out_energy,
                       out_fmax, out_steps, out_builds, out_zone, out_dev)


@nb.njit(cache=True)
def relax_batch_serial(active, frac, cells, count, nbr_j, nbr_shift, ref_pos, ref_cell, tmax, p, skin, gamma, dstrain,
                       tol, max_steps, dt0, dt_max, acc, perturb_of, dfrac, partner, n_cells, out_stress, out_energy,
                       out_fmax, out_steps, out_builds, out_zone, out_dev):
    """`relax_batch` on one thread (a plain loop): what a 1-thread run calls, because numba compiles it in
    45 s against 83 s for the parallel loop (measured, cold cache); each sample's arithmetic is the same."""
    for s in range(frac.shape[0]):
        if active[s]:
            _relax_one(s, frac, cells, count, nbr_j, nbr_shift, ref_pos, ref_cell, tmax, p, skin, gamma, dstrain, tol,
                       max_steps, dt0, dt_max, acc, perturb_of, dfrac, partner, n_cells, out_stress, out_energy,
                       out_fmax, out_steps, out_builds, out_zone, out_dev)


class SampleBatch(SampleBackend):
    """The CPU back end (numba, parallel over samples); the interface is `SampleBackend`'s."""

    def _init_storage(self, frac: np.ndarray) -> None:
        self._frac = frac.copy()

    def _alloc(self, k: int) -> None:
        s, n = self.n_samples, self.n_atoms
        self.k = k
        self._count = np.zeros((s, n), dtype=np.int64)
        self._nbr_j = np.zeros((s, n, k), dtype=np.int64)
        self._nbr_shift = np.zeros((s, n, k, 3), dtype=np.int64)
        self._ref_pos = np.full((s, n, 3), 1e6)  # forces a build on first use
        self._ref_cell = np.zeros((s, 3, 3))
        self._tmax = np.zeros(s)

    def _read(self, name: str) -> np.ndarray:
        return getattr(self, f"_{name}").copy()

    def _write(self, name: str, value: np.ndarray) -> None:
        target = getattr(self, f"_{name}")
        target[...] = value

    def _relax(self, cells: np.ndarray, active: np.ndarray, dstrain: np.ndarray, tol: np.ndarray,
               perturb_of: np.ndarray, dfrac: np.ndarray) -> dict:
        s = self.n_samples
        stress = np.zeros((s, 3, 3))
        energy = np.zeros(s)
        fmax = np.zeros(s)
        steps = np.zeros(s, dtype=np.int64)
        builds = np.zeros(s, dtype=np.int64)
        zone = np.zeros(s, dtype=np.int64)
        dev = np.zeros(s)
        acc = FORCE_PER_MASS_TO_A_PER_PS2 / MASS_SI_AMU
        todo = active.copy()
        kernel = relax_batch if nb.get_num_threads() > 1 else relax_batch_serial
        while True:
            kernel(todo, self._frac, cells, self._count, self._nbr_j, self._nbr_shift, self._ref_pos,
                   self._ref_cell, self._tmax, self._p, self.skin_A, self.internal_strain, dstrain, tol,
                   self.max_steps, self.dt_ps, self.dt_max_ps, acc, perturb_of, dfrac, self.partner,
                   self.n_cells, stress, energy, fmax, steps, builds, zone, dev)
            todo = steps < 0
            if not todo.any():
                break
            self._alloc(2 * self.k)  # neighbour arrays too small (strong compression): enlarge, retry
        return {"stress_GPa": stress, "energy_eV_per_atom": energy, "max_force_eV_per_A": fmax, "steps": steps,
                "neighbor_builds": builds, "cutoff_zone_bonds": zone, "periodicity_deviation_A": dev}
