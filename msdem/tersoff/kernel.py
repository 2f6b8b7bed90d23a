"""Numba Tersoff kernel (the paper's eq. 12, LAMMPS convention): energy, forces, virial.

The kernel works on a neighbour list of (atom j, integer image shift T) entries per atom i:
the bond vector is d_ij = x_j - x_i + T·cell, so any periodic triclinic cell is exact, however
small (a cell thinner than twice the cutoff simply has several images of one atom as neighbours).
The list is built with a skin and reused until an atom has moved more than skin/2.

The virial returned is W_ab = Σ_bonds (∂E/∂d)_a d_b = ∂E/∂ε_ab for a homogeneous deformation
x -> (I + ε) x, so the stress with ASE's sign (tension positive) is W / V.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from msdem.tersoff.params import TersoffParams

_ARG_MAX = 69.0776  # |arg| beyond which exp((λ3 Δr)^m) is clamped, as LAMMPS does


@nb.njit(cache=True, inline="always")
def _cutoff(r, R, D):
    """f_C(r) and its derivative."""
    if r < R - D:
        return 1.0, 0.0
    if r >= R + D:
        return 0.0, 0.0
    arg = 0.5 * math.pi * (r - R) / D
    return 0.5 * (1.0 - math.sin(arg)), -0.25 * math.pi / D * math.cos(arg)


@nb.njit(cache=True, inline="always")
def _exp_term(dr, lam3, m):
    """exp((λ3 Δr)^m) and its derivative in Δr = r_ij - r_ik."""
    if m == 3.0:
        t = lam3 * dr
        arg = t * t * t
        darg = 3.0 * lam3 * t * t
    else:
        arg = lam3 * dr
        darg = lam3
    if arg > _ARG_MAX:
        return 1.0e30, 0.0
    if arg < -_ARG_MAX:
        return 0.0, 0.0
    e = math.exp(arg)
    return e, darg * e


@nb.njit(cache=True, inline="always")
def _bond_order(zeta, beta, n):
    """b_ij = (1 + (β ζ)^n)^(-1/2n) and db/dζ, in a form that neither overflows nor underflows."""
    if zeta <= 0.0:
        return 1.0, 0.0
    x = n * math.log(beta * zeta)  # ln (βζ)^n
    if x > 0.0:
        softplus = x + math.log1p(math.exp(-x))
        sig = 1.0 / (1.0 + math.exp(-x))
    else:
        ex = math.exp(x)
        softplus = math.log1p(ex)
        sig = ex / (1.0 + ex)
    b = math.exp(-softplus / (2.0 * n))
    return b, -0.5 * b * sig / zeta


# ---- one atom's bonds: the Tersoff body, shared by the CPU loop and the CUDA kernel ------------------------
# Plain Python functions that `make_atom_bonds` jits with the caller's decorator: numba's njit for the CPU
# (inlined into efv_core, so compiled with efv_core's fastmath flags), cuda.jit(device=True) for the GPU
# (msdem/sample/cuda_kernels.py); the two differ only in how a bond's gradient is scattered.
FASTMATH = {"nsz", "arcp", "contract", "afn"}  # efv_core's flags (what the CPU results are computed with)


def _bond_list(i, pos, cell, count_i, nbr_j_i, nbr_shift_i, R, D, dv, rr, fcv, dfcv, jv):
    """The bonds of atom i inside the cutoff r < R + D (d_ij into dv, r into rr, f_C and f_C' into fcv and
    dfcv, j into jv); returns their number and how many of them lie in the cutoff zone R − D < r < R + D."""
    rc2 = (R + D) * (R + D)
    nbond = 0
    nzone = 0
    xi0, xi1, xi2 = pos[i, 0], pos[i, 1], pos[i, 2]
    for a in range(count_i):
        j = nbr_j_i[a]
        t0 = nbr_shift_i[a, 0]
        t1 = nbr_shift_i[a, 1]
        t2 = nbr_shift_i[a, 2]
        dx = pos[j, 0] - xi0 + t0 * cell[0, 0] + t1 * cell[1, 0] + t2 * cell[2, 0]
        dy = pos[j, 1] - xi1 + t0 * cell[0, 1] + t1 * cell[1, 1] + t2 * cell[2, 1]
        dz = pos[j, 2] - xi2 + t0 * cell[0, 2] + t1 * cell[1, 2] + t2 * cell[2, 2]
        r2 = dx * dx + dy * dy + dz * dz
        if r2 < rc2:
            r = math.sqrt(r2)
            dv[nbond, 0] = dx
            dv[nbond, 1] = dy
            dv[nbond, 2] = dz
            rr[nbond] = r
            fcv[nbond], dfcv[nbond] = _cutoff(r, R, D)
            jv[nbond] = j
            nbond += 1
            if r > R - D:
                nzone += 1
    return nbond, nzone


def _zeta(a, nbond, dv, rr, fcv, cache, gamma, c2, d2, g0, h, lam3, m):
    """ζ_ij of bond a, caching cos, g, g', e, e' of every other bond b in cache (5, K) for the gradients."""
    ra = rr[a]
    ax, ay, az = dv[a, 0], dv[a, 1], dv[a, 2]
    zeta = 0.0
    for b in range(nbond):
        if b == a:
            continue
        cos = (ax * dv[b, 0] + ay * dv[b, 1] + az * dv[b, 2]) / (ra * rr[b])
        hc = h - cos
        den = d2 + hc * hc
        g = g0 - gamma * c2 / den
        e, de = _exp_term(ra - rr[b], lam3, m)
        cache[0, b] = cos
        cache[1, b] = g
        cache[2, b] = -2.0 * gamma * c2 * hc / (den * den)
        cache[3, b] = e
        cache[4, b] = de
        zeta += fcv[b] * g * e
    return zeta


def _add_virial(virial, gx, gy, gz, dv, b):
    """W += g ⊗ d_b, g = ∂E/∂d_b."""
    for q in range(3):
        virial[0, q] += gx * dv[b, q]
        virial[1, q] += gy * dv[b, q]
        virial[2, q] += gz * dv[b, q]


def make_atom_bonds(scatter, jit):
    """The Tersoff bonds of one atom i (energy, and every bond's gradient g = ∂E/∂d_ij scattered to atoms
    i and j), jitted with `jit` (with the helpers above).

    `scatter(forces, f_i, i, j, gx, gy, gz)` applies one gradient: −g to atom j, +g to atom i (the CPU:
    both in place in forces, f_i = forces; the GPU: an atomic add for j, a per-thread accumulator f_i
    for i). Returns `atom_bonds(energy, i, pos, cell, count_i, nbr_j_i, nbr_shift_i, p, forces, f_i,
    virial, dv, rr, fcv, dfcv, jv, cache) -> (energy + this atom's energy, bonds in the cutoff zone)`,
    adding the bonds' virial into `virial` (3, 3); count_i, nbr_j_i, nbr_shift_i are atom i's row of the
    neighbour list, dv (K, 3), rr, fcv, dfcv (K), jv (K) int and cache (5, K) scratch."""
    bond_list = jit(_bond_list)
    zeta_of = jit(_zeta)
    add_virial = jit(_add_virial)

    def atom_bonds(energy, i, pos, cell, count_i, nbr_j_i, nbr_shift_i, p, forces, f_i, virial, dv, rr, fcv, dfcv,
                   jv, cache):
        m, gamma, lam3, c, d, h = p[0], p[1], p[2], p[3], p[4], p[5]
        n, beta, lam2, Bp, R, D, lam1, Ap = p[6], p[7], p[8], p[9], p[10], p[11], p[12], p[13]
        c2 = c * c
        d2 = d * d
        g0 = gamma * (1.0 + c2 / d2)
        nbond, nzone = bond_list(i, pos, cell, count_i, nbr_j_i, nbr_shift_i, R, D, dv, rr, fcv, dfcv, jv)
        for a in range(nbond):
            ra = rr[a]
            ax, ay, az = dv[a, 0], dv[a, 1], dv[a, 2]
            zeta = zeta_of(a, nbond, dv, rr, fcv, cache, gamma, c2, d2, g0, h, lam3, m)
            fR = Ap * math.exp(-lam1 * ra)
            fA = -Bp * math.exp(-lam2 * ra)
            bij, dbij = _bond_order(zeta, beta, n)
            energy += 0.5 * fcv[a] * (fR + bij * fA)
            dEdr = 0.5 * (dfcv[a] * (fR + bij * fA) + fcv[a] * (-lam1 * fR - lam2 * bij * fA))
            gax = dEdr * ax / ra
            gay = dEdr * ay / ra
            gaz = dEdr * az / ra
            pref = 0.5 * fcv[a] * fA * dbij  # ∂E/∂ζ_ij
            if pref != 0.0:
                for b in range(nbond):
                    if b == a:
                        continue
                    rb = rr[b]
                    inv_ab = 1.0 / (ra * rb)
                    cos, g, dg, e, de = cache[0, b], cache[1, b], cache[2, b], cache[3, b], cache[4, b]
                    # ζ term t = f_C(r_b) g(cos) e(r_a - r_b): gradients in d_a and d_b
                    k = pref * fcv[b] * dg * e
                    kab = k * inv_ab
                    kar = pref * fcv[b] * g * de / ra - k * cos / (ra * ra)
                    kbr = pref * (dfcv[b] * g * e - fcv[b] * g * de) / rb - k * cos / (rb * rb)
                    gax += kab * dv[b, 0] + kar * ax
                    gay += kab * dv[b, 1] + kar * ay
                    gaz += kab * dv[b, 2] + kar * az
                    gbx = kab * ax + kbr * dv[b, 0]
                    gby = kab * ay + kbr * dv[b, 1]
                    gbz = kab * az + kbr * dv[b, 2]
                    scatter(forces, f_i, i, jv[b], gbx, gby, gbz)
                    add_virial(virial, gbx, gby, gbz, dv, b)
            scatter(forces, f_i, i, jv[a], gax, gay, gaz)
            add_virial(virial, gax, gay, gaz, dv, a)
        return energy, nzone

    return jit(atom_bonds)


@nb.njit(cache=True, inline="always")
def _scatter_in_place(forces, f_i, i, j, gx, gy, gz):
    """The CPU's scatter: forces[j] −= g, then forces[i] += g (f_i is forces)."""
    forces[j, 0] -= gx
    forces[j, 1] -= gy
    forces[j, 2] -= gz
    f_i[i, 0] += gx
    f_i[i, 1] += gy
    f_i[i, 2] += gz


_atom_bonds = make_atom_bonds(_scatter_in_place, nb.njit(inline="always", fastmath=FASTMATH))


@nb.njit(cache=True, fastmath=FASTMATH)
def efv_core(pos, cell, count, nbr_j, nbr_shift, p, forces, virial, dv, rr, fcv, dfcv, jv, cache):
    """Kernel body with caller-owned scratch (dv (K,3), rr, fcv, dfcv (K), jv (K) int, cache (5,K)),
    so batched callers allocate nothing per call. Returns the energy; forces/virial overwritten."""
    forces[:, :] = 0.0
    virial[:, :] = 0.0
    energy = 0.0
    for i in range(pos.shape[0]):
        energy, _ = _atom_bonds(energy, i, pos, cell, count[i], nbr_j[i], nbr_shift[i], p, forces, forces, virial,
                                dv, rr, fcv, dfcv, jv, cache)
    return energy


@nb.njit(cache=True)
def energy_forces_virial(pos, cell, count, nbr_j, nbr_shift, p, forces, virial):
    """Total energy (eV); fills forces (N, 3) in eV/Å and virial (3, 3) in eV (both overwritten).

    p: the 14 numbers in LAMMPS field order (m gamma lam3 c d costheta0 n beta lam2 B R D lam1 A).
    """
    k = nbr_j.shape[1]
    return efv_core(pos, cell, count, nbr_j, nbr_shift, p, forces, virial, np.empty((k, 3)), np.empty(k),
                    np.empty(k), np.empty(k), np.empty(k, dtype=np.int64), np.empty((5, k)))


@nb.njit(cache=True)
def det3(a):
    """The determinant of a 3 x 3 matrix, written out (np.linalg.det costs numba seconds to compile)."""
    return (a[0, 0] * (a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]) - a[0, 1] * (a[1, 0] * a[2, 2] - a[1, 2] * a[2, 0])
            + a[0, 2] * (a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]))


@nb.njit(cache=True)
def inverse3(a):
    """The inverse of a 3 x 3 matrix by cofactors (np.linalg.inv costs numba a second to compile)."""
    out = np.empty((3, 3))
    out[0, 0] = a[1, 1] * a[2, 2] - a[1, 2] * a[2, 1]
    out[0, 1] = a[0, 2] * a[2, 1] - a[0, 1] * a[2, 2]
    out[0, 2] = a[0, 1] * a[1, 2] - a[0, 2] * a[1, 1]
    out[1, 0] = a[1, 2] * a[2, 0] - a[1, 0] * a[2, 2]
    out[1, 1] = a[0, 0] * a[2, 2] - a[0, 2] * a[2, 0]
    out[1, 2] = a[0, 2] * a[1, 0] - a[0, 0] * a[1, 2]
    out[2, 0] = a[1, 0] * a[2, 1] - a[1, 1] * a[2, 0]
    out[2, 1] = a[0, 1] * a[2, 0] - a[0, 0] * a[2, 1]
    out[2, 2] = a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]
    det = a[0, 0] * out[0, 0] + a[0, 1] * out[1, 0] + a[0, 2] * out[2, 0]
    for i in range(3):
        for j in range(3):
            out[i, j] /= det
    return out


@nb.njit(cache=True)
def build_neighbors(pos, cell, pbc, rlist, count, nbr_j, nbr_shift):
    """Fill the neighbour list of all pairs closer than `rlist`; returns the largest count.

    Binned search on fractional coordinates; along a periodic axis thinner than the list
    radius several images are visited. If the largest count exceeds nbr_j.shape[1], the
    arrays are too small: the caller enlarges them and calls again.
    """
    natoms = pos.shape[0]
    maxn = nbr_j.shape[1]
    inv = inverse3(cell)  # fractional s = x @ inv
    nbins = np.ones(3, dtype=np.int64)
    reach = np.zeros(3, dtype=np.int64)
    for ax in range(3):
        if pbc[ax]:
            height = 1.0 / math.sqrt(inv[0, ax] ** 2 + inv[1, ax] ** 2 + inv[2, ax] ** 2)
            nbins[ax] = max(1, int(height / rlist))
            reach[ax] = int(math.ceil(rlist * nbins[ax] / height))
    frac = np.empty((natoms, 3))
    for i in range(natoms):
        for ax in range(3):
            frac[i, ax] = pos[i, 0] * inv[0, ax] + pos[i, 1] * inv[1, ax] + pos[i, 2] * inv[2, ax]
    image = np.zeros((natoms, 3), dtype=np.int64)
    bin_of = np.zeros((natoms, 3), dtype=np.int64)
    for i in range(natoms):
        for ax in range(3):
            if pbc[ax]:
                fl = math.floor(frac[i, ax])
                image[i, ax] = fl
                frac[i, ax] -= fl
                b = int(frac[i, ax] * nbins[ax])
                bin_of[i, ax] = min(max(b, 0), nbins[ax] - 1)
    wrapped = np.empty((natoms, 3))
    for i in range(natoms):
        for ax in range(3):
            wrapped[i, ax] = frac[i, 0] * cell[0, ax] + frac[i, 1] * cell[1, ax] + frac[i, 2] * cell[2, ax]
    nb_total = nbins[0] * nbins[1] * nbins[2]
    flat = np.empty(natoms, dtype=np.int64)
    for i in range(natoms):
        flat[i] = (bin_of[i, 0] * nbins[1] + bin_of[i, 1]) * nbins[2] + bin_of[i, 2]
    start = np.zeros(nb_total + 1, dtype=np.int64)
    for i in range(natoms):
        start[flat[i] + 1] += 1
    for k in range(nb_total):
        start[k + 1] += start[k]
    order = np.empty(natoms, dtype=np.int64)
    fill = start[:-1].copy()
    for i in range(natoms):
        order[fill[flat[i]]] = i
        fill[flat[i]] += 1
    rl2 = rlist * rlist
    largest = 0
    for i in range(natoms):
        cnt = 0
        for o0 in range(-reach[0], reach[0] + 1):
            b0 = bin_of[i, 0] + o0
            w0 = b0 // nbins[0]
            b0 -= w0 * nbins[0]
            for o1 in range(-reach[1], reach[1] + 1):
                b1 = bin_of[i, 1] + o1
                w1 = b1 // nbins[1]
                b1 -= w1 * nbins[1]
                for o2 in range(-reach[2], reach[2] + 1):
                    b2 = bin_of[i, 2] + o2
                    w2 = b2 // nbins[2]
                    b2 -= w2 * nbins[2]
                    k = (b0 * nbins[1] + b1) * nbins[2] + b2
                    sx = w0 * cell[0, 0] + w1 * cell[1, 0] + w2 * cell[2, 0]
                    sy = w0 * cell[0, 1] + w1 * cell[1, 1] + w2 * cell[2, 1]
                    sz = w0 * cell[0, 2] + w1 * cell[1, 2] + w2 * cell[2, 2]
                    for kk in range(start[k], start[k + 1]):
                        j = order[kk]
                        if j == i and w0 == 0 and w1 == 0 and w2 == 0:
                            continue
                        dx = wrapped[j, 0] + sx - wrapped[i, 0]
                        dy = wrapped[j, 1] + sy - wrapped[i, 1]
                        dz = wrapped[j, 2] + sz - wrapped[i, 2]
                        if dx * dx + dy * dy + dz * dz < rl2:
                            if cnt < maxn:
                                nbr_j[i, cnt] = j
                                nbr_shift[i, cnt, 0] = w0 - image[j, 0] + image[i, 0]
                                nbr_shift[i, cnt, 1] = w1 - image[j, 1] + image[i, 1]
                                nbr_shift[i, cnt, 2] = w2 - image[j, 2] + image[i, 2]
                            cnt += 1
        count[i] = min(cnt, maxn)
        largest = max(largest, cnt)
    return largest


@nb.njit(cache=True)
def max_image_shift(count, nbr_shift):
    """t_max: the largest |image shift| component in a neighbour list (count (N,), nbr_shift (N, K, 3))."""
    t = 0
    for i in range(count.shape[0]):
        for a in range(count[i]):
            for q in range(3):
                t = max(t, abs(nbr_shift[i, a, q]))
    return t


class NeighborList:
    """Verlet list with a skin, rebuilt when an atom has moved more than skin/2 or the cell changed."""

    def __init__(self, cutoff_A: float, skin_A: float = 0.3, max_neighbors: int = 32):
        self.cutoff_A = cutoff_A
        self.skin_A = skin_A
        self.max_neighbors = max_neighbors
        self.count = self.nbr_j = self.nbr_shift = None
        self._ref_pos = self._ref_cell = None
        self.builds = 0

    def update(self, positions, cell, pbc) -> bool:
        """Rebuild if needed; returns True when rebuilt."""
        pos = np.ascontiguousarray(positions, dtype=float)
        cell = np.ascontiguousarray(cell, dtype=float)
        pbc = np.asarray(pbc, dtype=np.bool_)
        if self._ref_pos is not None and self._ref_pos.shape == pos.shape and np.array_equal(cell, self._ref_cell):
            if np.max(np.sum((pos - self._ref_pos) ** 2, axis=1)) < (0.5 * self.skin_A) ** 2:
                return False
        n = len(pos)
        while True:
            self.count = np.zeros(n, dtype=np.int64)
            self.nbr_j = np.zeros((n, self.max_neighbors), dtype=np.int64)
            self.nbr_shift = np.zeros((n, self.max_neighbors, 3), dtype=np.int64)
            largest = build_neighbors(pos, cell, pbc, self.cutoff_A + self.skin_A, self.count, self.nbr_j, self.nbr_shift)
            if largest <= self.max_neighbors:
                break
            self.max_neighbors = int(largest * 1.5) + 1
        self._ref_pos = pos.copy()
        self._ref_cell = cell.copy()
        self.builds += 1
        return True


@nb.njit(cache=True)
def energy_fresh_list(pos, cell, pbc, rlist, p, count, nbr_j, nbr_shift, forces, virial):
    """(energy, largest count): `build_neighbors` then `energy_forces_virial` in one call; energy NaN when
    the largest count exceeds nbr_j.shape[1] (the caller enlarges the arrays and calls again)."""
    largest = build_neighbors(pos, cell, pbc, rlist, count, nbr_j, nbr_shift)
    if largest > nbr_j.shape[1]:
        return np.nan, largest
    return energy_forces_virial(pos, cell, count, nbr_j, nbr_shift, p, forces, virial), largest


def check_cell(cell) -> np.ndarray:
    cell = np.ascontiguousarray(cell, dtype=float)
    if cell.shape != (3, 3) or not np.all(np.isfinite(cell)) or abs(np.linalg.det(cell)) < 1e-12:
        raise ValueError("cell must be a finite, non-singular 3x3 matrix (rows are lattice vectors)")
    return cell


class TersoffNumba:
    """Energy, forces and virial of one periodic (or partly periodic) system with the numba kernel."""

    def __init__(self, params: TersoffParams, skin_A: float = 0.3):
        self.params = params
        self._p = params.as_array()
        self.neighbors = NeighborList(params.cutoff, skin_A)

    def compute(self, positions, cell, pbc=(True, True, True)):
        """Returns (energy eV, forces (N,3) eV/Å, virial (3,3) eV = ∂E/∂ε)."""
        cell = check_cell(cell)
        pos = np.ascontiguousarray(positions, dtype=float)
        self.neighbors.update(pos, cell, pbc)
        forces = np.empty_like(pos)
        virial = np.empty((3, 3))
        nl = self.neighbors
        energy = energy_forces_virial(pos, cell, nl.count, nl.nbr_j, nl.nbr_shift, self._p, forces, virial)
        return energy, forces, virial

    def energy(self, positions, cell) -> float:
        """The energy (eV) of a fully periodic system, its neighbour list built afresh: bit for bit `compute`'s
        energy whenever compute rebuilds its list (a changed cell), at a third of its cost (one compiled
        call, no Python-side checks: `cell` must be a valid cell). For scans over cells (transferability)."""
        pos = np.ascontiguousarray(positions, dtype=float)
        cell = np.ascontiguousarray(cell, dtype=float)
        n = len(pos)
        scratch = getattr(self, "_scratch", None)
        if scratch is None or scratch[0].shape[0] != n:
            k = self.neighbors.max_neighbors
            scratch = self._scratch = (np.zeros(n, np.int64), np.zeros((n, k), np.int64), np.zeros((n, k, 3), np.int64),
                                       np.empty((n, 3)), np.empty((3, 3)))
        while True:
            e, largest = energy_fresh_list(pos, cell, _ALL_PERIODIC, self.neighbors.cutoff_A + self.neighbors.skin_A,
                                           self._p, *scratch)
            if largest <= scratch[1].shape[1]:
                return float(e)
            k = int(largest * 1.5) + 1
            scratch = self._scratch = (scratch[0], np.zeros((n, k), np.int64), np.zeros((n, k, 3), np.int64),
                                       scratch[3], scratch[4])


_ALL_PERIODIC = np.ones(3, dtype=np.bool_)
