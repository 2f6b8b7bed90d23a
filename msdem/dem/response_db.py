"""The response database of `dem.coupling.mode: shared` (issue 34): exact relaxed states of one crystal
and one potential, shared by every element (and, in a distributed run, every rank), keyed by the
crystal-frame Green–Lagrange strain.

Why one table serves every element. An element's sample sits in the cell D·Q·B (eq. 7); with
F' = Qᵀ·D·Q it is the unrotated sample in the cell F'·B, rotated by Q. The potential is rotation
invariant, so the relaxed sample's second Piola–Kirchhoff stress in the lattice frame, S', is a
function of the lattice-frame Green–Lagrange strain E' = Qᵀ·½(DᵀD − I)·Q alone, and the element's
Cauchy stress is σ = J⁻¹·D·(Q·S'·Qᵀ)·Dᵀ (J = det D): rotations, of the element and of its grain,
are factored out exactly (objective). The diamond lattice's point group m3̄m maps S' as
S'(P·E'·Pᵀ) = P·S'(E')·Pᵀ for every signed permutation P, so the key is E' in a canonical frame
(`canonical_frame`: diagonal ascending, E'_xy ≥ 0, E'_xz ≥ 0); a query near the edge of that frame
may miss a stored state that is nearer in another image (less reuse, never a wrong answer: the
distance used is always a true distance between two states of the one function).

This holds if the relaxed state is a function of the strain (path independent): true on a
homogeneous (Cauchy–Born) branch, where the 0 K minimum at given cell is unique and FIRE's end point
depends on the warm start only within the relaxation tolerance (measured in
tests/dem/test_shared_coupling.py). A relaxed state that breaks the n = 1 periodicity (a Cauchy–Born
instability) is path dependent: it is never stored, and its element is relaxed exactly from then on.

Each state i holds its strain x_i (Mandel 6-vector of the canonical E'), its exact relaxed stress s_i
(Mandel S', Pa), its energy w_i (J per m³ of reference volume, from the relaxed state at E' = 0), a
tangent K_i (6×6, dS'/dE') and a curvature a_i (Pa): the prediction at x from a state i (an element's
last source while its estimate holds, else the nearest: `SampleLaw._sources`),
s ≈ s_i + K_i·(x − x_i), is trusted while its estimated error a_i·|x − x_i|² is at most `tol` times
the element's stress. State 0 is the relaxed lattice at E' = 0 with the exact tangent (the relaxed
cubic C); every other state's tangent is its parent's (the state its element was predicted from)
corrected by the secant (Broyden) update that reproduces the parent-to-child step exactly. The
curvature is measured at every relaxation that the estimate asked for: a = |s_exact − s_pred|/|Δx|²
of the parent's rejected prediction, which sets the parent's a (at least half its previous value:
one lucky prediction cannot switch the estimate off) and the child inherits it; before the first
measurement a_0 is KAPPA0 × the largest eigenvalue of C (`msdem.dem.coupling.SampleLaw.KAPPA0`).
"""

from __future__ import annotations

import numpy as np


def canonical_frame(e) -> tuple[np.ndarray, np.ndarray]:
    """Signed permutations P (E, 3, 3) and canonical strains P·E·Pᵀ (E, 3, 3) of symmetric strains E
    (E, 3, 3): the diagonal ascending (a stable sort), then the signs of axes y and z chosen so that
    the xy and xz components are >= 0. P is one of m3̄m's operations, so S'(E) = Pᵀ·S'(P·E·Pᵀ)·P."""
    e = np.asarray(e, float)
    n = len(e)
    order = np.argsort(np.diagonal(e, axis1=1, axis2=2), axis=1, kind="stable")
    p = np.zeros((n, 3, 3))
    rows = np.arange(n)[:, None]
    p[rows, np.arange(3)[None, :], order] = 1.0
    ec = p @ e @ np.transpose(p, (0, 2, 1))
    s = np.ones((n, 3))
    s[:, 1] = np.where(ec[:, 0, 1] < 0, -1.0, 1.0)
    s[:, 2] = np.where(ec[:, 0, 2] < 0, -1.0, 1.0)
    p *= s[:, :, None]
    ec = ec * s[:, :, None] * s[:, None, :]
    return p, ec


class ResponseDatabase:
    """Exact relaxed states (module docstring), in insertion order; `nearest` through a k-d tree
    rebuilt when states were added since the last query. Arrays grow by doubling."""

    _FIELDS = ("strain", "stress", "energy", "tangent", "curvature", "zone")

    def __init__(self, stress0, energy0: float, tangent0, curvature0: float, n_atoms: int):
        self.n = 0
        self.n_atoms = int(n_atoms)
        self._alloc(256)
        self.add(np.zeros((1, 6)), np.asarray(stress0, float)[None], np.array([energy0], float),
                 np.asarray(tangent0, float)[None], np.array([curvature0], float), np.zeros(1, bool))
        self.queries = 0

    def _alloc(self, capacity: int) -> None:
        old = {k: getattr(self, k) for k in self._FIELDS} if self.n else None
        self.strain = np.zeros((capacity, 6))
        self.stress = np.zeros((capacity, 6))
        self.energy = np.zeros(capacity)
        self.tangent = np.zeros((capacity, 6, 6))
        self.curvature = np.zeros(capacity)
        self.zone = np.zeros(capacity, bool)
        if old is not None:
            for k, v in old.items():
                getattr(self, k)[: self.n] = v[: self.n]
        self._tree = None

    def add(self, strain, stress, energy, tangent, curvature, zone) -> np.ndarray:
        """Append states (arrays with a leading count); returns their indices."""
        k = len(strain)
        if self.n + k > len(self.energy):
            self._alloc(max(2 * len(self.energy), self.n + k))
        idx = np.arange(self.n, self.n + k)
        for name, value in zip(self._FIELDS, (strain, stress, energy, tangent, curvature, zone)):
            getattr(self, name)[idx] = value
        self.n += k
        self._tree = None
        return idx

    BRUTE_FORCE = 1 << 16
    """Below this many (query, state) pairs `nearest` compares every pair (no tree to rebuild)."""

    def nearest(self, x) -> tuple[np.ndarray, np.ndarray]:
        """Index (Q,) of the nearest stored state of each canonical strain x (Q, 6) and x minus its strain."""
        self.queries += len(x)
        if len(x) * self.n <= self.BRUTE_FORCE:
            j = np.empty(len(x), dtype=np.int64)
            nearest_brute(x, self.strain[: self.n], j)
        else:
            from scipy.spatial import cKDTree

            if self._tree is None:
                self._tree = cKDTree(self.strain[: self.n], balanced_tree=False, compact_nodes=False)
            j = np.asarray(self._tree.query(x, k=1)[1], dtype=np.int64)
        return j, x - self.strain[j]

    def state_dict(self) -> dict:
        return {"n": self.n, "queries": self.queries, **{k: getattr(self, k)[: self.n].copy() for k in self._FIELDS}}

    def load_state_dict(self, state: dict) -> None:
        self.n = 0
        self._alloc(max(256, int(state["n"])))
        self.add(*(state[k] for k in self._FIELDS))
        self.queries = int(state["queries"])

    def summary(self) -> dict:
        """The table's size and its use (for summary.json and the benchmarks)."""
        return {"states": int(self.n), "queries": int(self.queries)}


def lattice_green_lagrange(d, rotations) -> np.ndarray:
    """Qᵀ·½(DᵀD − I)·Q (E, 3, 3) from G = D − I as ½(G + Gᵀ + GᵀG), which keeps the strain's relative
    precision at small strain."""
    g = np.asarray(d, float) - np.eye(3)
    gt = np.transpose(g, (0, 2, 1))
    e = 0.5 * (g + gt + gt @ g)
    q = np.asarray(rotations, float)
    return np.transpose(q, (0, 2, 1)) @ e @ q


# ---- compiled per-element work of one macro step (numba; the same arithmetic as the numpy functions above) ----
import numba as nb  # noqa: E402

_R2 = np.sqrt(2.0)


@nb.njit(cache=True)
def keys(d, q, x_out, p_out):
    """Per element: E' = Qᵀ·½(G + Gᵀ + GᵀG)·Q (G = D − I), its canonical frame P (`canonical_frame`) into
    p_out (E, 3, 3) and the canonical strain's Mandel vector into x_out (E, 6)."""
    n = d.shape[0]
    g = np.empty((3, 3))
    e = np.empty((3, 3))
    el = np.empty((3, 3))
    for s in range(n):
        for a in range(3):
            for b in range(3):
                g[a, b] = d[s, a, b] - (1.0 if a == b else 0.0)
        for a in range(3):
            for b in range(3):
                v = g[a, b] + g[b, a]
                for k in range(3):
                    v += g[k, a] * g[k, b]
                e[a, b] = 0.5 * v
        for a in range(3):  # Qᵀ e Q
            for b in range(3):
                v = 0.0
                for k in range(3):
                    for m in range(3):
                        v += q[s, k, a] * e[k, m] * q[s, m, b]
                el[a, b] = v
        # stable ascending order of the diagonal (three elements)
        o0, o1, o2 = 0, 1, 2
        if el[o1, o1] < el[o0, o0]:
            o0, o1 = o1, o0
        if el[o2, o2] < el[o1, o1]:
            o1, o2 = o2, o1
            if el[o1, o1] < el[o0, o0]:
                o0, o1 = o1, o0
        order = (o0, o1, o2)
        s1 = -1.0 if el[o0, o1] < 0 else 1.0
        s2 = -1.0 if el[o0, o2] < 0 else 1.0
        sg = (1.0, s1, s2)
        for a in range(3):
            for b in range(3):
                p_out[s, a, b] = 0.0
            p_out[s, a, order[a]] = sg[a]
        x_out[s, 0] = el[o0, o0]
        x_out[s, 1] = el[o1, o1]
        x_out[s, 2] = el[o2, o2]
        x_out[s, 3] = _R2 * s1 * s2 * el[o1, o2]
        x_out[s, 4] = _R2 * s2 * el[o0, o2]
        x_out[s, 5] = _R2 * s1 * el[o0, o1]


@nb.njit(cache=True)
def nearest_brute(x, strain, j_out):
    """The nearest of `strain` (M, 6) to each x (Q, 6), the first of equals (every pair compared)."""
    for r in range(x.shape[0]):
        best, arg = np.inf, 0
        for i in range(strain.shape[0]):
            v = 0.0
            for a in range(6):
                t = x[r, a] - strain[i, a]
                v += t * t
            if v < best:
                best, arg = v, i
        j_out[r] = arg


@nb.njit(cache=True)
def predict(x, j, strain, stress, energy, tangent, curvature, tol, pred_out, w_out, scale_out, dx_out, ok_out):
    """Per queried element: the first-order prediction s_j + K_j·Δx of its nearest state j, its energy
    w_j + (s_j + ½K_jΔx)·Δx, the stress scale max(|pred|, |K_jΔx|) and whether a_j·|Δx|² <= tol·scale."""
    for r in range(x.shape[0]):
        i = j[r]
        du2 = 0.0
        for a in range(6):
            dx_out[r, a] = x[r, a] - strain[i, a]
            du2 += dx_out[r, a] * dx_out[r, a]
        p2 = 0.0
        st2 = 0.0
        w = energy[i]
        for a in range(6):
            st = 0.0
            for b in range(6):
                st += tangent[i, a, b] * dx_out[r, b]
            pred_out[r, a] = stress[i, a] + st
            p2 += pred_out[r, a] * pred_out[r, a]
            st2 += st * st
            w += (stress[i, a] + 0.5 * st) * dx_out[r, a]
        w_out[r] = w
        scale_out[r] = np.sqrt(max(p2, st2))
        ok_out[r] = curvature[i] * du2 <= tol * scale_out[r]


@nb.njit(cache=True)
def cauchy(d, q, p, s_c, out):
    """σ = J⁻¹·D·Q·(Pᵀ·S_c·P)·Qᵀ·Dᵀ (E, 3, 3) of deformations d, rotations q, canonical frames p and
    canonical-frame stresses s_c (Mandel) into out."""
    s = np.empty((3, 3))
    t = np.empty((3, 3))
    f = np.empty((3, 3))
    for e in range(d.shape[0]):
        s[0, 0], s[1, 1], s[2, 2] = s_c[e, 0], s_c[e, 1], s_c[e, 2]
        s[1, 2] = s[2, 1] = s_c[e, 3] / _R2
        s[0, 2] = s[2, 0] = s_c[e, 4] / _R2
        s[0, 1] = s[1, 0] = s_c[e, 5] / _R2
        for a in range(3):  # F = D Q Pᵀ
            for b in range(3):
                v = 0.0
                for k in range(3):
                    for m in range(3):
                        v += d[e, a, k] * q[e, k, m] * p[e, b, m]
                f[a, b] = v
        for a in range(3):
            for b in range(3):
                v = 0.0
                for k in range(3):
                    v += f[a, k] * s[k, b]
                t[a, b] = v
        jac = (d[e, 0, 0] * (d[e, 1, 1] * d[e, 2, 2] - d[e, 1, 2] * d[e, 2, 1])
               - d[e, 0, 1] * (d[e, 1, 0] * d[e, 2, 2] - d[e, 1, 2] * d[e, 2, 0])
               + d[e, 0, 2] * (d[e, 1, 0] * d[e, 2, 1] - d[e, 1, 1] * d[e, 2, 0]))
        for a in range(3):
            for b in range(3):
                v = 0.0
                for k in range(3):
                    v += t[a, k] * f[b, k]
                out[e, a, b] = v / jac
