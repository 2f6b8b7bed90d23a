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
last source while its estimate holds, else the nearest: `SampleLaw._stress_shared`),
s ≈ s_i + K_i·(x − x_i), is trusted while its estimated error a_i·|x − x_i|² is at most `tol` times
the element's stress. Every tangent is exact: the relaxed tangent of the 2-atom primitive cell at the
element's own lattice-frame strain (msdem.nonlinear.relaxed_tangent_mandel: sublattice shift relaxed by BFGS
steps, then 18 cell evaluations; about 25 evaluations of half the cell's bonds, 60–100 µs a state on this
machine), taken to the canonical frame by m3̄m (`canonical_states`: R·K·Rᵀ), which on the homogeneous branch
is the tangent of the n-cell sample relaxed there (held to the 8-atom samples' own differences to 1e-9, and
every stored state to the cell at its canonical strain, by tests/dem/test_shared_coupling.py). State 0's is
the relaxed cubic C. (The earlier rule, the parent's tangent corrected by the secant (Broyden) update of the
parent-to-child step, was exact along that step only: where an element's path turned, its prediction
errors reached 8–21 × tol; thermal samples, whose tangent is not the 0 K cell's, still use it.) The
curvature is measured at every relaxation that the estimate asked for: a = |s_exact − s_pred|/|Δx|²
of the parent's rejected prediction, which raises the parent's a (a running maximum,
`SampleLaw.SHARED_CURVATURE_DECAY`) and the child inherits it; before the first measurement a_0 is
KAPPA0 × the largest eigenvalue of C (`msdem.dem.coupling.SampleLaw.KAPPA0`).
A state's sample relaxation (0 K, no perturbations) starts at the 2-atom cell's relaxed state of its
strain (the same call as its tangent, `SampleLaw._lattice_tangents`): FIRE confirms it on the n-cell
sample's own forces, usually in no step, where a start from the element's stale state took some thirty.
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


@nb.njit(cache=True, inline="always")
def _key_one(d, q, x, p):
    """One element's key: E' = Qᵀ·½(G + Gᵀ + GᵀG)·Q (G = D − I) of d, q (3, 3), its canonical frame P
    (`canonical_frame`) into p (3, 3) and the canonical strain's Mandel vector into x (6,)."""
    g = np.empty((3, 3))
    e = np.empty((3, 3))
    el = np.empty((3, 3))
    for a in range(3):
        for b in range(3):
            g[a, b] = d[a, b] - (1.0 if a == b else 0.0)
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
                    v += q[k, a] * e[k, m] * q[m, b]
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
            p[a, b] = 0.0
        p[a, order[a]] = sg[a]
    x[0] = el[o0, o0]
    x[1] = el[o1, o1]
    x[2] = el[o2, o2]
    x[3] = _R2 * s1 * s2 * el[o1, o2]
    x[4] = _R2 * s2 * el[o0, o2]
    x[5] = _R2 * s1 * el[o0, o1]


@nb.njit(cache=True)
def keys(d, q, x_out, p_out):
    """Per element: `_key_one` of d (E, 3, 3), q (E, 3, 3) into x_out (E, 6), p_out (E, 3, 3)."""
    for s in range(d.shape[0]):
        _key_one(d[s], q[s], x_out[s], p_out[s])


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
def greedy_cover(x, radius2):
    """Greedy cover of strains x (k, 6), in their order: the indices of the picks, each farther than
    sqrt(radius2[i]) from every strain left to an earlier pick i (those it covers)."""
    k = x.shape[0]
    left = np.ones(k, dtype=np.bool_)
    picks = np.empty(k, dtype=np.int64)
    n = 0
    for i in range(k):
        if not left[i]:
            continue
        picks[n] = i
        n += 1
        for r in range(i + 1, k):
            if left[r]:
                v = 0.0
                for a in range(6):
                    t = x[r, a] - x[i, a]
                    v += t * t
                if v <= radius2[i]:
                    left[r] = False
    return picks[:n]


@nb.njit(cache=True, inline="always")
def _predict_one(x, i, strain, stress, energy, tangent, curvature, tol, pred, dx):
    """The first-order prediction s_i + K_i·Δx of state i at x (6,) into pred and Δx into dx; returns its
    energy w_i + (s_i + ½K_iΔx)·Δx, the stress scale max(|pred|, |K_iΔx|) and whether a_i·|Δx|² <= tol·scale."""
    du2 = 0.0
    for a in range(6):
        dx[a] = x[a] - strain[i, a]
        du2 += dx[a] * dx[a]
    p2 = 0.0
    st2 = 0.0
    w = energy[i]
    for a in range(6):
        st = 0.0
        for b in range(6):
            st += tangent[i, a, b] * dx[b]
        pred[a] = stress[i, a] + st
        p2 += pred[a] * pred[a]
        st2 += st * st
        w += (stress[i, a] + 0.5 * st) * dx[a]
    scale = np.sqrt(max(p2, st2))
    return w, scale, curvature[i] * du2 <= tol * scale


@nb.njit(cache=True)
def predict(x, j, strain, stress, energy, tangent, curvature, tol, pred_out, w_out, scale_out, dx_out, ok_out):
    """Per queried element r: `_predict_one` of state j[r] at x[r]."""
    for r in range(x.shape[0]):
        w, scale, ok = _predict_one(x[r], j[r], strain, stress, energy, tangent, curvature, tol, pred_out[r],
                                    dx_out[r])
        w_out[r] = w
        scale_out[r] = scale
        ok_out[r] = ok


@nb.njit(cache=True, inline="always")
def _from_mandel_one(v, out):
    """The symmetric (3, 3) tensor of Mandel vector v (6,) into out."""
    out[0, 0], out[1, 1], out[2, 2] = v[0], v[1], v[2]
    out[1, 2] = out[2, 1] = v[3] / _R2
    out[0, 2] = out[2, 0] = v[4] / _R2
    out[0, 1] = out[1, 0] = v[5] / _R2


@nb.njit(cache=True, inline="always")
def _cauchy_one(d, q, p, s_c, out):
    """σ = J⁻¹·D·Q·(Pᵀ·S_c·P)·Qᵀ·Dᵀ (3, 3) of one element into out."""
    s = np.empty((3, 3))
    t = np.empty((3, 3))
    f = np.empty((3, 3))
    _from_mandel_one(s_c, s)
    for a in range(3):  # F = D Q Pᵀ
        for b in range(3):
            v = 0.0
            for k in range(3):
                for m in range(3):
                    v += d[a, k] * q[k, m] * p[b, m]
            f[a, b] = v
    for a in range(3):
        for b in range(3):
            v = 0.0
            for k in range(3):
                v += f[a, k] * s[k, b]
            t[a, b] = v
    jac = (d[0, 0] * (d[1, 1] * d[2, 2] - d[1, 2] * d[2, 1])
           - d[0, 1] * (d[1, 0] * d[2, 2] - d[1, 2] * d[2, 0])
           + d[0, 2] * (d[1, 0] * d[2, 1] - d[1, 1] * d[2, 0]))
    for a in range(3):
        for b in range(3):
            v = 0.0
            for k in range(3):
                v += t[a, k] * f[b, k]
            out[a, b] = v / jac


@nb.njit(cache=True)
def cauchy(d, q, p, s_c, out):
    """`_cauchy_one` per element of deformations d, rotations q, canonical frames p and canonical-frame
    stresses s_c (Mandel) into out (E, 3, 3)."""
    for e in range(d.shape[0]):
        _cauchy_one(d[e], q[e], p[e], s_c[e], out[e])


_MI = np.array([0, 1, 2, 1, 0, 0])  # Mandel component I: tensor entry (_MI[I], _MJ[I])
_MJ = np.array([0, 1, 2, 2, 2, 1])


@nb.njit(cache=True)
def canonical_states(d, q, p, sigma, k_lat, s_out, k_out):
    """Per relaxed element e: its lattice-frame second Piola–Kirchhoff stress S' = J·Qᵀ·D⁻¹·σ·D⁻ᵀ·Q in its
    canonical frame, Mandel of P·S'·Pᵀ, into s_out (E, 6), and a lattice-frame Mandel tangent k_lat (E, 6, 6)
    taken to that frame, R·K·Rᵀ with mandel(P·T·Pᵀ) = R·mandel(T), into k_out (E, 6, 6)."""
    dinv = np.empty((3, 3))
    a_ = np.empty((3, 3))
    s = np.empty((3, 3))
    r = np.empty((6, 6))
    for e in range(d.shape[0]):
        de = d[e]
        jac = (de[0, 0] * (de[1, 1] * de[2, 2] - de[1, 2] * de[2, 1])
               - de[0, 1] * (de[1, 0] * de[2, 2] - de[1, 2] * de[2, 0])
               + de[0, 2] * (de[1, 0] * de[2, 1] - de[1, 1] * de[2, 0]))
        dinv[0, 0] = (de[1, 1] * de[2, 2] - de[1, 2] * de[2, 1]) / jac
        dinv[0, 1] = (de[0, 2] * de[2, 1] - de[0, 1] * de[2, 2]) / jac
        dinv[0, 2] = (de[0, 1] * de[1, 2] - de[0, 2] * de[1, 1]) / jac
        dinv[1, 0] = (de[1, 2] * de[2, 0] - de[1, 0] * de[2, 2]) / jac
        dinv[1, 1] = (de[0, 0] * de[2, 2] - de[0, 2] * de[2, 0]) / jac
        dinv[1, 2] = (de[0, 2] * de[1, 0] - de[0, 0] * de[1, 2]) / jac
        dinv[2, 0] = (de[1, 0] * de[2, 1] - de[1, 1] * de[2, 0]) / jac
        dinv[2, 1] = (de[0, 1] * de[2, 0] - de[0, 0] * de[2, 1]) / jac
        dinv[2, 2] = (de[0, 0] * de[1, 1] - de[0, 1] * de[1, 0]) / jac
        for i in range(3):  # A = P Qᵀ D⁻¹: S_c = J A σ Aᵀ
            for j in range(3):
                v = 0.0
                for k in range(3):
                    for m in range(3):
                        v += p[e, i, k] * q[e, m, k] * dinv[m, j]
                a_[i, j] = v
        for i in range(3):
            for j in range(3):
                v = 0.0
                for k in range(3):
                    for m in range(3):
                        v += a_[i, k] * sigma[e, k, m] * a_[j, m]
                s[i, j] = jac * v
        for c in range(6):
            s_out[e, c] = s[_MI[c], _MJ[c]] * (1.0 if c < 3 else _R2)
        for c in range(6):  # R[c, g] = w_c / w_g Σ over the entries (k, l) of component g of P[a_c, k] P[b_c, l]
            for g in range(6):
                k, m = _MI[g], _MJ[g]
                v = p[e, _MI[c], k] * p[e, _MJ[c], m]
                if g >= 3:
                    v += p[e, _MI[c], m] * p[e, _MJ[c], k]
                wc = 1.0 if c < 3 else _R2
                wg = 1.0 if g < 3 else _R2
                r[c, g] = v * wc / wg
        for i in range(6):  # R K Rᵀ, written out (matmul and slice assignment cost numba seconds to compile)
            for j in range(6):
                v = 0.0
                for k in range(6):
                    for m in range(6):
                        v += r[i, k] * k_lat[e, k, m] * r[j, m]
                k_out[e, i, j] = v


@nb.njit(cache=True, inline="always")
def _reframe_one(x, p, f, out):
    """Mandel vector of F·Pᵀ·X·P·Fᵀ into out (6,): the canonical strain x (6,) in its canonical frame p,
    taken back to the lattice frame and into the frame f (3, 3)."""
    e = np.empty((3, 3))
    t = np.empty((3, 3))
    r = np.empty((3, 3))
    _from_mandel_one(x, e)
    for a in range(3):  # R = F Pᵀ
        for b in range(3):
            v = 0.0
            for k in range(3):
                v += f[a, k] * p[b, k]
            r[a, b] = v
    for a in range(3):  # T = R E
        for b in range(3):
            v = 0.0
            for k in range(3):
                v += r[a, k] * e[k, b]
            t[a, b] = v
    for a in range(3):  # R E Rᵀ, symmetric: the upper triangle
        for b in range(a, 3):
            v = 0.0
            for k in range(3):
                v += t[a, k] * r[b, k]
            e[a, b] = v
    out[0], out[1], out[2] = e[0, 0], e[1, 1], e[2, 2]
    out[3] = _R2 * e[1, 2]
    out[4] = _R2 * e[0, 2]
    out[5] = _R2 * e[0, 1]


@nb.njit(cache=True)
def reframe(x, p, f, x_out):
    """`_reframe_one` per row: x (k, 6), p and f (k, 3, 3) into x_out (k, 6)."""
    for s in range(x.shape[0]):
        _reframe_one(x[s], p[s], f[s], x_out[s])


@nb.njit(cache=True)
def held_round(d, d_seen, q, active, private, source, frame, strain, stress, energy, tangent, curvature, zone, tol,
               sigma_out, energy_out, zone_out, sel_out, x_out, p_out) -> int:
    """The first round of `SampleLaw._stress_shared`, compiled: every active element whose D differs bit for
    bit from d_seen (d_seen then set to D) gets its key (`_key_one`); one that holds a source state
    (source >= 0, not private) is predicted from it in its own frame (`_reframe_one`, `_predict_one`) and,
    where the estimate holds, gets the Cauchy stress (`_cauchy_one`), energy density and the state's
    cutoff-zone flag at once. The others, in element order, go to sel_out with their canonical keys in
    x_out, p_out (rows 0..k−1). Returns k."""
    k = 0
    x = np.empty(6)
    p = np.empty((3, 3))
    xf = np.empty(6)
    dx = np.empty(6)
    pred = np.empty(6)
    for e in range(d.shape[0]):
        if not active[e]:
            continue
        moved = False
        for a in range(3):
            for b in range(3):
                if d[e, a, b] != d_seen[e, a, b]:
                    moved = True
        if not moved:
            continue
        for a in range(3):
            for b in range(3):
                d_seen[e, a, b] = d[e, a, b]
        _key_one(d[e], q[e], x, p)
        i = source[e]
        if i >= 0 and not private[e]:
            _reframe_one(x, p, frame[e], xf)
            w, scale, ok = _predict_one(xf, i, strain, stress, energy, tangent, curvature, tol, pred, dx)
            if ok:
                _cauchy_one(d[e], q[e], frame[e], pred, sigma_out[e])
                energy_out[e] = w
                if zone[i]:
                    zone_out[e] = True
                continue
        sel_out[k] = e
        for a in range(6):
            x_out[k, a] = x[a]
        for a in range(3):
            for b in range(3):
                p_out[k, a, b] = p[a, b]
        k += 1
    return k
