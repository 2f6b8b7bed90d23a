"""Element stress from atomic samples (eq. 6–10), with the coupling modes that trade time for error.

- `full` (the paper's method, the reference): every element whose deformation changed (beyond
  round-off, 1e-12) since its last relaxation is relaxed again, warm-started; an element no wave
  has reached keeps D = I and is skipped, which changes nothing.
- `adaptive`: objective at any strain. D = R·U (polar decomposition); the sample's Cauchy stress is
  σ(R·U) = R·σ̂(U)·Rᵀ (the potential is rotation invariant), so only the stretch U is predicted:
  σ̂ ≈ σ̂_r + K_e : (U − U_r) from the element's last relaxed (U_r, σ̂_r), and the rotation is applied
  exactly. K_e starts at the exact tangent at D = I (the element's rotated relaxed cubic C) and is
  refreshed at every relaxation by a secant (Broyden) update, K_e ← K_e + (σ̂ − σ̂_pred) ⊗ ΔU / |ΔU|²,
  which makes K_e reproduce the last relaxed step exactly (no extra cost; a finite-difference
  recomputation costs 12 relaxations per element per refresh: measured 7x the atom-steps of the
  secant update at about the same error, benchmarks/tangent_refresh.py). Each relaxation also
  measures the element's own prediction error, a_e = |σ̂ − σ̂_pred| / |ΔU|² (the curvature of σ̂(U),
  at least half its previous value; before the first measurement KAPPA0 × its largest tangent
  eigenvalue); the element is relaxed again when its estimated error a_e |ΔU|² exceeds
  `error_rel` × the larger of |σ̂_pred| and |K_e : ΔU|, or when a component of its stretch moved by
  more than `tol`. Pure rotations never trigger a relaxation.
- `shared` (issue 34): one response database of exact relaxed states for all elements of the crystal and
  potential (msdem/dem/response_db.py), keyed by the canonical lattice-frame Green–Lagrange strain; an
  element takes the first-order prediction s_i + K_i·Δx of a stored state i (K_i the exact relaxed tangent
  at x_i; the state it was last predicted from while that state's estimate holds, else the nearest:
  `_stress_shared`) when the estimated error a_i·|Δx|² (a_i the largest curvature measured) is at most
  `tol` × the larger of its predicted stress and predicted stress step, otherwise its sample is relaxed
  exactly and the result stored: from the 2-atom cell's relaxed state of its strain, which FIRE confirms
  on the sample's own forces (0 K, no perturbations; else from its own last relaxation). Within one
  macro step the rejected elements are relaxed in rounds: the first of them, then any other farther from every state relaxed in this round than
  sqrt(tol·|s|/a) (nearer ones wait for the round's new states), at most SHARED_ROUNDS rounds. In a
  distributed run every rank's new states (and curvature measurements) are gathered after each
  round and applied in rank order, so all ranks hold one table. Relaxations that did not converge
  are used but not stored; a sample whose relaxed state broke the n = 1 periodicity (Cauchy–Born
  instability, path dependent) is not stored and its element is relaxed as in `full` from then on.
- `tangent`: σ = C_e : sym(D − I), each element's rotated relaxed cubic C (geometrically linear:
  right only at small strain and rotation); it refuses any element whose strain or rotation exceeds
  `tangent_max_strain`, naming the element and the macro step.

Tensors in the updates are in Mandel form (6-vectors with √2 on the shear terms; a 6×6 K), so
|ΔU| is the Frobenius norm and the secant update is the Frobenius-least-change one.
"""

from __future__ import annotations

import numpy as np

from msdem.dem.model import max_wave_speed
from msdem.dem.response_db import (ResponseDatabase, canonical_states, cauchy, greedy_cover, held_round,
                                   lattice_green_lagrange, predict)
from msdem.elasticity import (cubic_stiffness_pa, from_mandel, mandel, mandel_stiffness, rotate_stiffness,
                              stiffness_from_mandel)
from msdem.sample.backend import SampleBackend
from msdem.units import A3_M3, AMU_KG, EV_J, GPA_PA


def _copy(value):
    return value.copy() if isinstance(value, np.ndarray) else value


def polar(d):
    """D = R·U of deformation gradients (E, 3, 3) with det D > 0: rotations R and the stretch as
    H = U − I, computed from DᵀD − I = G + Gᵀ + GᵀG (G = D − I) so that H keeps its relative precision
    at small strain."""
    d = np.asarray(d, float)
    g = d - np.eye(3)
    m = g + np.transpose(g, (0, 2, 1)) + np.transpose(g, (0, 2, 1)) @ g
    lam, v = np.linalg.eigh(m)
    h_lam = lam / (np.sqrt(1.0 + lam) + 1.0)  # sqrt(1 + λ) − 1 without cancellation
    vt = np.swapaxes(v, 1, 2)
    h = (v * h_lam[:, None, :]) @ vt
    u_inv = (v * (1.0 / (1.0 + h_lam))[:, None, :]) @ vt
    return d @ u_inv, h


class TangentLimitError(ValueError):
    """`tangent` mode asked for a strain or rotation it cannot represent."""


class SampleLaw:
    """Element stresses from a batch of atomic samples (one per element): a `MaterialLaw`
    (msdem/dem/law.py) over any `SampleBackend`. `element_ids` (E,) names the elements in messages
    (a distributed run's global indices; default 0..E−1)."""

    MODES = ("full", "adaptive", "tangent", "shared")
    SHARED_ROUNDS = 4
    """shared: relaxation rounds per macro step; the last round relaxes every element still rejected."""
    SHARED_CURVATURE_DECAY = 1.0
    """shared: a state's curvature after a new measurement is max(measured, this × its previous value). 1: a
    running maximum over the directions measured so far, so the estimate a·|Δx|² bounds the error in each of
    them (0.5, the earlier rule, let a smaller later measurement halve it: on a path that turns, 2–4 × tol
    errors with exact tangents, tests/dem/test_shared_coupling.py)."""
    KAPPA0 = 3.0
    """The curvature a_e of an element not yet measured, in units of its largest tangent eigenvalue.
    The relative error of the D = I tangent grows as κ·ε with κ ≈ 2.4 along Si [111] (LAMMPS, 5 %
    tension: 8.38 GPa against 9.5 linear) and ≈ 1 on the paths of tests/dem/test_coupling_modes.py; the
    largest eigenvalue (C11 + 2 C12) exceeds the uniaxial stiffness, so 3 is on the safe side. Only an
    element's first relaxation depends on it (a larger value relaxes sooner)."""

    def __init__(self, batch: SampleBackend, cubic_gpa, mode: str = "full", tol: float = 1e-4,
                 error_rel: float = 1e-3, tangent_max_strain: float = 1e-3, element_ids=None, comm=None):
        if mode not in self.MODES:
            raise ValueError(f"coupling mode {mode!r}: expected one of {self.MODES}")
        from msdem.dem.parallel import SerialComm

        self.batch = batch
        self.mode = mode
        self.comm = comm or SerialComm()
        self.tol = float(tol) if mode in ("adaptive", "shared") else 1e-12
        self.error_rel = float(error_rel)
        self.tangent_max_strain = float(tangent_max_strain)
        n = batch.n_samples
        self.n_elements = n
        self.element_ids = np.arange(n) if element_ids is None else np.asarray(element_ids)
        vol_m3 = batch.reference_volume_A3() * A3_M3
        self.density_kg_m3 = batch.mass_amu * AMU_KG / vol_m3
        self._energy_scale = batch.n_atoms * EV_J / vol_m3  # eV/atom -> J/m^3 of reference volume
        self.c_crystal = cubic_stiffness_pa(*cubic_gpa)
        self.last_d = np.tile(np.eye(3), (n, 1, 1))
        self.last_stress = np.zeros((n, 3, 3))
        self.last_energy = np.zeros(n)
        self.e0 = None
        self.relaxations = 0
        self.atom_steps = 0
        self.cell_evaluations = 0  # shared, 0 K: 2-atom cell evaluations of the stored states' tangents and starts
        self.calls = -1  # macro steps evaluated (0 = the initial state); the halo path's two calls share one D
        self._seen = None
        self.unconverged = np.zeros(n, dtype=int)
        self._tangent = None
        if mode in ("adaptive", "tangent", "shared"):
            # the exact tangent at D = I: the element's rotated relaxed cubic C (Q_e the sample's rotation)
            self._tangent = rotate_stiffness(self.c_crystal, batch.rotations)
        self.k_mandel = mandel_stiffness(self._tangent) if mode == "adaptive" else None
        self.curvature = np.zeros(n)  # a_e, Pa per unit |ΔU|²: KAPPA0·|K_e| until measured
        if mode == "adaptive":
            self.curvature = self.KAPPA0 * np.linalg.eigvalsh(self.k_mandel)[:, -1]
        self.h_ref = np.zeros((n, 3, 3))  # U − I at the last relaxation
        self.s_hat_ref = np.zeros((n, 6))  # Rᵀ σ R (Mandel) at the last relaxation, Pa
        self.work_since = np.zeros(n)  # J/m³ done since the last relaxation (adaptive, predicted elements)
        self.db = None  # shared: the response database
        self.private = np.zeros(n, dtype=bool)  # shared: elements relaxed as in full (path-dependent states)
        self.source = np.zeros(n, dtype=np.int64)  # shared: the state each element's last stress came from (-1: own)
        self.energy_w = np.zeros(n)  # shared: each element's energy density, J/m³
        self.d_seen = np.tile(np.eye(3), (n, 1, 1))  # shared: each element's D at its last evaluation
        self.frame = np.tile(np.eye(3), (n, 1, 1))  # shared: the m3̄m frame P its last prediction was made in
        # shared: each stored state's tangent exact (the 2-atom cell relaxed at its strain: the 0 K samples'
        # tangent on the homogeneous branch) instead of the parent's secant-updated one (thermal samples)
        self.exact_tangents = mode == "shared" and float(batch.settings.temperature_K) == 0.0
        # shared: a stored state's relaxation starts at the 2-atom cell's relaxed state of its strain (not with
        # perturbations, which test the homogeneous branch from the element's own state)
        self.exact_start = self.exact_tangents and batch.perturb_A == 0.0
        if self.exact_start:
            from msdem.crystal import diamond_fractional

            self._ideal_frac = diamond_fractional(batch.n_cells)
            self._second_site = (np.arange(len(self._ideal_frac)) % 8 >= 4).astype(float)  # DIAMOND_BASIS[4:]
        self._init_reference()
        if mode == "shared":
            self._init_database()

    def _init_reference(self) -> None:
        out = self.batch.relax(self.last_d)
        self._count(out, np.ones(self.n_elements, dtype=bool))
        self.e0 = out["energy_eV_per_atom"].copy()
        self.last_stress = out["stress_GPa"] * GPA_PA
        self.last_energy = self.e0.copy()
        self.s_hat_ref = mandel(self.last_stress)

    def _count(self, out, todo) -> None:
        self.atom_steps += int(np.asarray(out.steps)[todo].sum()) * self.batch.n_atoms

    _STATE = ("last_d", "last_stress", "last_energy", "e0", "relaxations", "atom_steps", "calls", "unconverged",
              "k_mandel", "h_ref", "s_hat_ref", "curvature", "work_since", "private", "source", "energy_w", "d_seen",
              "frame", "cell_evaluations")

    def state_dict(self) -> dict:
        """The law's history, its samples' state and (shared) the database (copies: later steps do not
        change them)."""
        out = {"law": {k: _copy(getattr(self, k)) for k in self._STATE}, "batch": self.batch.state_dict()}
        if self.db is not None:
            out["db"] = self.db.state_dict()
        return out

    def load_state_dict(self, state: dict) -> None:
        for k in self._STATE:
            if k in state["law"] or k not in ("private", "source", "energy_w", "d_seen", "frame", "cell_evaluations"):
                # (those missing: a checkpoint written before `shared` or before its exact tangents)
                setattr(self, k, _copy(state["law"][k]))
        self.batch.load_state_dict(state["batch"])
        if self.db is not None:
            self.db.load_state_dict(state["db"])

    @property
    def tangent(self) -> np.ndarray | None:
        """(E, 3, 3, 3, 3) Pa: the tangent in use (tangent: the rotated C; adaptive: the current K_e)."""
        return stiffness_from_mandel(self.k_mandel) if self.mode == "adaptive" else self._tangent

    def work_counters(self) -> dict:
        """This law's sample work so far: relaxations (element relaxations after the reference one) and
        sample atom-steps (FIRE steps × atoms, the reference relaxation at D = I included); shared: also
        the database's states and queries, and (0 K) the 2-atom cell evaluations of its states' tangents and starts."""
        out = {"relaxations": int(self.relaxations), "sample_atom_steps": int(self.atom_steps)}
        if self.exact_tangents:
            out["cell_evaluations"] = int(self.cell_evaluations)
        if self.db is not None:  # every rank holds the one table: its states are counted on rank 0 (a sum over
            # the ranks is then the table's size), its queries on each rank
            out.update({"database_states": int(self.db.n) if self.comm.rank == 0 else 0,
                        "database_queries": int(self.db.queries)})
        return out

    def max_wave_speed(self) -> float:
        return max_wave_speed(self.c_crystal, self.density_kg_m3)

    def small_strain_stiffness(self) -> np.ndarray:
        """(E, 3, 3, 3, 3) Pa: each element's rotated relaxed cubic C, the samples' tangent at D = I
        (`DEM`'s dt_limit 'eigenvalue')."""
        return self._tangent if self._tangent is not None else rotate_stiffness(self.c_crystal, self.batch.rotations)

    def _check_tangent_range(self, d) -> None:
        g = d - np.eye(3)
        strain = np.max(np.abs(0.5 * (g + np.transpose(g, (0, 2, 1)))), axis=(1, 2))
        rotation = np.max(np.abs(0.5 * (g - np.transpose(g, (0, 2, 1)))), axis=(1, 2))
        bad = np.flatnonzero((strain > self.tangent_max_strain) | (rotation > self.tangent_max_strain))
        if bad.size:
            e = bad[0]
            raise TangentLimitError(
                f"coupling mode tangent: element {self.element_ids[e]} at macro step {self.calls}: strain "
                f"{strain[e]:.3g}, rotation {rotation[e]:.3g} rad exceed dem.coupling.tangent_max_strain = "
                f"{self.tangent_max_strain:g} (the linear law is wrong there; use mode adaptive or full)")

    def stress(self, deformation, active=None) -> np.ndarray:
        if deformation is not self._seen:  # a new macro step (the halo path evaluates one D in two calls)
            self.calls += 1
            self._seen = deformation
        d = np.asarray(deformation)
        if self.mode == "tangent":
            self._check_tangent_range(d)
            eps = 0.5 * (d + np.transpose(d, (0, 2, 1))) - np.eye(3)
            return np.einsum("eijkl,ekl->eij", self._tangent, eps)
        if self.mode == "full":
            return self._stress_full(d, active)
        if self.mode == "shared":
            return self._stress_shared(d, active)
        return self._stress_adaptive(d, active)

    def _relax(self, d, todo, start_frac=None) -> dict:
        out = self.batch.relax(d, active=todo) if start_frac is None else self.batch.relax(d, todo, start_frac)
        self._count(out, todo)
        self.last_energy[todo] = out.energy_eV_per_atom[todo]
        self.last_d[todo] = d[todo]
        self.unconverged[todo & ~out.converged] += 1
        self.relaxations += int(todo.sum())
        return out

    def _stress_full(self, d, active) -> np.ndarray:
        todo = np.max(np.abs(d - self.last_d), axis=(1, 2)) > self.tol
        if active is not None:
            todo &= active
        if todo.any():
            out = self._relax(d, todo)
            self.last_stress[todo] = out["stress_GPa"][todo] * GPA_PA
        return self.last_stress.copy()

    def _stress_adaptive(self, d, active) -> np.ndarray:
        rot, h = polar(d)
        du = mandel(h - self.h_ref)
        step = (self.k_mandel @ du[:, :, None])[:, :, 0]
        pred = self.s_hat_ref + step
        du2 = np.sum(du * du, axis=1)
        scale = np.maximum(np.linalg.norm(pred, axis=1), np.linalg.norm(step, axis=1))
        todo = (np.max(np.abs(h - self.h_ref), axis=(1, 2)) > self.tol) | (self.curvature * du2 > self.error_rel * scale)
        if active is not None:
            todo &= active
        s_hat = pred
        if todo.any():
            out = self._relax(d, todo)
            sig = out["stress_GPa"][todo] * GPA_PA
            new = mandel(np.transpose(rot[todo], (0, 2, 1)) @ sig @ rot[todo])
            miss = new - pred[todo]
            h2 = du2[todo]
            moved = h2 > 0
            self._refresh_tangent(todo, d, du[todo], miss, h2)
            cur = self.curvature[todo]
            # a lucky (near-exact) prediction can at most halve the estimate, never switch it off
            cur[moved] = np.maximum(np.linalg.norm(miss[moved], axis=1) / h2[moved], 0.5 * cur[moved])
            self.curvature[todo] = cur
            self.h_ref[todo] = h[todo]
            self.s_hat_ref[todo] = new
            self.work_since[todo] = 0.0
            s_hat = pred.copy()
            s_hat[todo] = new
        skipped = ~todo
        # energy of the predicted elements: trapezoidal work of σ̂ on the stretch since their relaxation
        self.work_since[skipped] = np.einsum("ea,ea->e", self.s_hat_ref[skipped] + 0.5 * step[skipped], du[skipped])
        sigma = rot @ from_mandel(s_hat) @ np.transpose(rot, (0, 2, 1))
        self.last_stress = sigma.copy()
        return sigma

    def _refresh_tangent(self, todo, d, du, miss, h2) -> None:
        """Secant (Broyden) update of the relaxed elements' K: afterwards K ΔU reproduces the relaxed
        step Δσ̂ exactly (benchmarks/tangent_refresh.py compares it with a finite-difference recomputation)."""
        upd = np.zeros_like(miss)
        moved = h2 > 0
        upd[moved] = miss[moved] / h2[moved, None]
        self.k_mandel[todo] += np.einsum("ea,eb->eab", upd, du)

    # ---- shared -------------------------------------------------------------------------------------
    def _init_database(self) -> None:
        """State 0: element 0's sample relaxed at D = I (S' = Qᵀ σ Q), the exact tangent C (the relaxed cubic
        C is invariant under m3̄m: no canonical frame needed at E' = 0), the prior curvature KAPPA0·|C|."""
        q0 = self.batch.rotations[0]
        s0 = mandel(q0.T @ self.last_stress[0] @ q0)
        k0 = mandel_stiffness(self.c_crystal)
        self.db = ResponseDatabase(s0, 0.0, k0, self.KAPPA0 * np.linalg.eigvalsh(k0)[-1], self.batch.n_atoms)
        self.source[:] = 0

    def _exact_start(self, d, idx) -> np.ndarray:
        """Fractional positions (k, N, 3) of samples idx (ascending) at the relaxed homogeneous state of their
        lattice-frame strain (`_start_from_shift` of the 2-atom cell's relaxed u, `_lattice_tangents`)."""
        return self._start_from_shift(self._lattice_tangents(d, idx)[1])

    def _start_from_shift(self, u) -> np.ndarray:
        """Fractional positions (k, N, 3) of the ideal n-cell sample with its second sublattice shifted by the
        2-atom cell's relaxed u (k, 3) Å (msdem.nonlinear.relaxed_tangent_mandel, lattice frame), so that FIRE
        starts at the minimum it converges to on the Cauchy–Born branch (it still checks every sample's own
        forces) instead of the element's stale state."""
        n = self.batch.n_cells
        return self._ideal_frac[None] + self._second_site[None, :, None] * (u / (n * self.batch.a_A))[:, None, :]

    def _lattice_tangents(self, d, idx) -> tuple[np.ndarray, np.ndarray]:
        """(K (k, 6, 6) Pa, u (k, 3) Å): the relaxed tangent and sublattice shift of the 2-atom cell at each
        element's own lattice-frame strain (one compiled call for a state's tangent and its sample's start)."""
        from msdem.nonlinear import relaxed_tangent_mandel

        strain = mandel(lattice_green_lagrange(d[idx], self.batch.rotations[idx]))
        k, _, u, evals = relaxed_tangent_mandel(self.batch.params, self.batch.a_A, strain, shift=True, evals=True)
        self.cell_evaluations += int(evals.sum())
        return k, u

    def _stress_shared(self, d, active) -> np.ndarray:
        """The database's prediction where its estimate allows, exact relaxations (stored) elsewhere; an
        element whose D is bit for bit the one of its last evaluation keeps its stress and energy.

        First (compiled: `held_round`) every moved element that holds a source state, the one its last
        stress came from, is predicted from it in the m3̄m frame it came in (S'(P E Pᵀ) = P S'(E) Pᵀ for
        every signed permutation P, so the distance stays a true one) and keeps it while the estimate holds.
        This hysteresis keeps an element's stress continuous in D while it moves about the boundary between
        two states' regions or between two canonical frames (two equal diagonal strains, a shear through
        zero): re-keyed to the nearest canonical state at every step, each crossing jumped by up to
        tol × |σ|, and damped quasi-static increments near such boundaries did not settle in 5000 steps
        (limit cycles of the nodal forces at a few times the residual-force tolerance, in the ±5 % tensions
        of benchmarks/time_vs_error.py). The others (`sel`, local index r, element sel[r]) take the nearest
        state in the canonical frame, or are relaxed, in rounds."""
        db, tol, n = self.db, self.tol, self.n_elements
        act = np.ones(n, dtype=np.bool_) if active is None else np.asarray(active, dtype=np.bool_)
        d = np.ascontiguousarray(d, dtype=float)
        q_all = self.batch.rotations
        sel, x, p = np.empty(n, np.int64), np.empty((n, 6)), np.empty((n, 3, 3))
        k = held_round(d, self.d_seen, q_all, act, self.private, self.source, self.frame, db.strain, db.stress,
                       db.energy, db.tangent, db.curvature, db.zone, tol, self.last_stress, self.energy_w,
                       self.batch.cutoff_zone_ever, sel, x, p)
        if not k and self.comm.size == 1:  # nothing left (a distributed run goes on: its rounds are collective)
            return self.last_stress.copy()
        sel, x, p = sel[:k], x[:k], p[:k]
        d_sel = np.ascontiguousarray(d[sel])
        q_sel = np.ascontiguousarray(q_all[sel])
        s_c = np.empty((k, 6))  # the database's stresses (canonical frame) of the predicted elements
        from_db = np.zeros(k, dtype=bool)
        pending = np.ones(k, dtype=bool)
        priv = np.flatnonzero(self.private[sel])  # path-dependent elements: relaxed as in `full`
        if priv.size:
            self._relax_and_record(d, sel, priv, None, None, None, p, x, pending, store=False)
        for rnd in range(self.SHARED_ROUNDS):
            cand = np.flatnonzero(pending)
            m = cand.size
            pred, w, scale, dx, ok = np.empty((m, 6)), np.empty(m), np.empty(m), np.empty((m, 6)), np.empty(m, bool)
            if m:
                j = db.nearest(x[cand])[0]
                predict(np.ascontiguousarray(x[cand]), j, db.strain, db.stress, db.energy, db.tangent, db.curvature,
                        tol, pred, w, scale, dx, ok)
            else:
                j = np.zeros(0, np.int64)
            acc = cand[ok]
            s_c[acc] = pred[ok]
            from_db[acc] = True
            pending[acc] = False
            ja = j[ok]
            self.energy_w[sel[acc]] = w[ok]
            self.source[sel[acc]] = ja
            self.frame[sel[acc]] = p[acc]
            zone = db.zone[ja]
            if zone.any():
                self.batch.cutoff_zone_ever[sel[acc[zone]]] = True
            rej = np.flatnonzero(~ok)
            if self.comm.size == 1 and not rej.size:
                break
            last = rnd == self.SHARED_ROUNDS - 1
            pick = rej if last else rej[self._cover(x[cand[rej]], tol * scale[rej] / db.curvature[j[rej]])]
            records = self._relax_and_record(d, sel, cand[pick], j[pick], dx[pick], pred[pick], p, x, pending)
            self._apply_records(records)
            if self.comm.size == 1:
                if not pending.any():
                    break
            elif self.comm.sum(np.array([float(np.count_nonzero(pending))]))[0] == 0:
                break
        # the database's: σ = J⁻¹ D Q (Pᵀ S_c P) Qᵀ Dᵀ (the relaxed ones hold their samples' own stress already)
        r = np.flatnonzero(from_db)
        if r.size:
            out = np.empty((r.size, 3, 3))
            cauchy(d_sel[r], q_sel[r], np.ascontiguousarray(p[r]), np.ascontiguousarray(s_c[r]), out)
            self.last_stress[sel[r]] = out
        return self.last_stress.copy()

    @staticmethod
    def _cover(x, radius2) -> np.ndarray:
        """Greedy cover of rejected strains x (k, 6), in their order: the indices of those relaxed in this
        round (each farther than sqrt(radius2) of every earlier pick from it; compiled: `greedy_cover`)."""
        return greedy_cover(np.ascontiguousarray(x, float), np.ascontiguousarray(radius2, float))

    _NO_RECORDS = {"parent": np.zeros(0, np.int64), "measured": np.zeros(0), "strain": np.zeros((0, 6)),
                   "stress": np.zeros((0, 6)), "energy": np.zeros(0), "tangent": np.zeros((0, 6, 6)),
                   "zone": np.zeros(0, bool), "child_parent": np.zeros(0, np.int64)}

    def _relax_and_record(self, d, sel, loc, parent, dx, pred, p, x, pending, store=True) -> dict:
        """Relax elements sel[loc] exactly (their stress and energy this step are their samples' own); with
        `store`, the records of those that converged on a homogeneous branch (new states) and the curvature
        measurements of their parents (`parent`, their rejected predictions `pred` at Δx = `dx`)."""
        if loc.size == 0:
            return self._NO_RECORDS
        idx = sel[loc]
        todo = np.zeros(self.n_elements, dtype=bool)
        todo[idx] = True
        k_lat = start = None
        if self.exact_tangents and store:  # the state's tangent (frame of its lattice) and its sample's start
            k_lat, u = self._lattice_tangents(d, idx)
            start = self._start_from_shift(u[np.argsort(idx)]) if self.exact_start else None
        out = self._relax(d, todo, start)
        sig = out.stress_GPa[idx] * GPA_PA
        self.last_stress[idx] = sig
        pending[loc] = False
        w = (out.energy_eV_per_atom[idx] - self.e0[idx]) * self._energy_scale
        self.energy_w[idx] = w
        self.source[idx] = -1
        broken = out.cauchy_born_broken[idx]
        self.private[idx[broken]] = True
        keep = out.converged[idx] & ~broken
        if not store or not keep.any():
            return self._NO_RECORDS
        # the relaxed lattice-frame S' in the canonical frame P (and the 2-atom tangent taken there: P K Pᵀ, m3̄m)
        s_new, k_canon = np.empty((len(idx), 6)), np.empty((len(idx), 6, 6))
        canonical_states(np.ascontiguousarray(d[idx]), np.ascontiguousarray(self.batch.rotations[idx]),
                         np.ascontiguousarray(p[loc]), np.ascontiguousarray(sig),
                         k_lat if k_lat is not None else np.zeros((len(idx), 6, 6)), s_new, k_canon)
        miss = s_new - pred
        h2 = np.einsum("ea,ea->e", dx, dx)
        moved = keep & (h2 > 0)
        measured = np.zeros(len(idx))
        measured[moved] = np.linalg.norm(miss[moved], axis=1) / h2[moved]
        if self.exact_tangents:  # the 2-atom cell's relaxed tangent
            tangent = k_canon
        else:  # the parent's, corrected along the step (Broyden): exact along Δx only
            tangent = self.db.tangent[parent].copy()
            upd = np.zeros_like(miss)
            upd[moved] = miss[moved] / h2[moved, None]
            tangent += np.einsum("ea,eb->eab", upd, dx)
        zone = out.cutoff_zone_bonds[idx] > self.batch.cutoff_zone_max_bonds
        return {"parent": parent[moved], "measured": measured[moved], "strain": x[loc][keep], "stress": s_new[keep],
                "energy": w[keep], "tangent": tangent[keep], "zone": zone[keep], "child_parent": parent[keep]}

    def _apply_records(self, records: dict) -> None:
        """Every rank's records, in rank order: the parents' measured curvatures (a ← max(largest
        measurement, SHARED_CURVATURE_DECAY × a), once per rank's round), then the new states with their
        parents' curvature."""
        db = self.db
        for rec in self.comm.allgather(records):
            if rec["parent"].size:
                m = np.zeros(db.n)
                np.maximum.at(m, rec["parent"], rec["measured"])
                hit = np.zeros(db.n, dtype=bool)
                hit[rec["parent"]] = True
                db.curvature[: db.n][hit] = np.maximum(m[hit], self.SHARED_CURVATURE_DECAY * db.curvature[: db.n][hit])
            if rec["strain"].size:
                db.add(rec["strain"], rec["stress"], rec["energy"], rec["tangent"],
                       db.curvature[rec["child_parent"]], rec["zone"])

    def energy_density(self, deformation) -> np.ndarray:
        if self.mode == "shared":
            return self.energy_w.copy()
        if self.mode == "tangent":
            d = np.asarray(deformation)
            eps = 0.5 * (d + np.transpose(d, (0, 2, 1))) - np.eye(3)
            return 0.5 * np.einsum("eij,eijkl,ekl->e", eps, self._tangent, eps)
        energy = (self.last_energy - self.e0) * self._energy_scale
        return energy + self.work_since if self.mode == "adaptive" else energy
