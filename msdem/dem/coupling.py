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
- `tangent`: σ = C_e : sym(D − I), each element's rotated relaxed cubic C (geometrically linear:
  right only at small strain and rotation); it refuses any element whose strain or rotation exceeds
  `tangent_max_strain`, naming the element and the macro step.

Tensors in the updates are in Mandel form (6-vectors with √2 on the shear terms; a 6×6 K), so
|ΔU| is the Frobenius norm and the secant update is the Frobenius-least-change one.
"""

from __future__ import annotations

import numpy as np

from msdem.dem.model import max_wave_speed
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

    MODES = ("full", "adaptive", "tangent")
    KAPPA0 = 3.0
    """The curvature a_e of an element not yet measured, in units of its largest tangent eigenvalue.
    The relative error of the D = I tangent grows as κ·ε with κ ≈ 2.4 along Si [111] (LAMMPS, 5 %
    tension: 8.38 GPa against 9.5 linear) and ≈ 1 on the paths of tests/dem/test_coupling_modes.py; the
    largest eigenvalue (C11 + 2 C12) exceeds the uniaxial stiffness, so 3 is on the safe side. Only an
    element's first relaxation depends on it (a larger value relaxes sooner)."""

    def __init__(self, batch: SampleBackend, cubic_gpa, mode: str = "full", tol: float = 1e-4,
                 error_rel: float = 1e-3, tangent_max_strain: float = 1e-3, element_ids=None):
        if mode not in self.MODES:
            raise ValueError(f"coupling mode {mode!r}: expected one of {self.MODES}")
        self.batch = batch
        self.mode = mode
        self.tol = float(tol) if mode == "adaptive" else 1e-12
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
        self.calls = -1  # macro steps evaluated (0 = the initial state); the halo path's two calls share one D
        self._seen = None
        self.unconverged = np.zeros(n, dtype=int)
        self._tangent = None
        if mode in ("adaptive", "tangent"):
            # the exact tangent at D = I: the element's rotated relaxed cubic C (Q_e the sample's rotation)
            self._tangent = rotate_stiffness(self.c_crystal, batch.rotations)
        self.k_mandel = mandel_stiffness(self._tangent) if mode == "adaptive" else None
        self.curvature = np.zeros(n)  # a_e, Pa per unit |ΔU|²: KAPPA0·|K_e| until measured
        if mode == "adaptive":
            self.curvature = self.KAPPA0 * np.linalg.eigvalsh(self.k_mandel)[:, -1]
        self.h_ref = np.zeros((n, 3, 3))  # U − I at the last relaxation
        self.s_hat_ref = np.zeros((n, 6))  # Rᵀ σ R (Mandel) at the last relaxation, Pa
        self.work_since = np.zeros(n)  # J/m³ done since the last relaxation (adaptive, predicted elements)
        self._init_reference()

    def _init_reference(self) -> None:
        out = self.batch.relax(self.last_d)
        self._count(out, np.ones(self.n_elements, dtype=bool))
        self.e0 = out["energy_eV_per_atom"].copy()
        self.last_stress = out["stress_GPa"] * GPA_PA
        self.last_energy = self.e0.copy()
        self.s_hat_ref = mandel(self.last_stress)

    def _count(self, out, todo) -> None:
        self.atom_steps += int(np.asarray(out["steps"])[todo].sum()) * self.batch.n_atoms

    _STATE = ("last_d", "last_stress", "last_energy", "e0", "relaxations", "atom_steps", "calls", "unconverged",
              "k_mandel", "h_ref", "s_hat_ref", "curvature", "work_since")

    def state_dict(self) -> dict:
        """The law's history and its samples' state (copies: later steps do not change them)."""
        return {"law": {k: _copy(getattr(self, k)) for k in self._STATE}, "batch": self.batch.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        for k in self._STATE:
            setattr(self, k, _copy(state["law"][k]))
        self.batch.load_state_dict(state["batch"])

    @property
    def tangent(self) -> np.ndarray | None:
        """(E, 3, 3, 3, 3) Pa: the tangent in use (tangent: the rotated C; adaptive: the current K_e)."""
        return stiffness_from_mandel(self.k_mandel) if self.mode == "adaptive" else self._tangent

    def work_counters(self) -> dict:
        """This law's sample work so far: relaxations (element relaxations after the reference one) and
        sample atom-steps (FIRE steps × atoms, the reference relaxation at D = I included)."""
        return {"relaxations": int(self.relaxations), "sample_atom_steps": int(self.atom_steps)}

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
        return self._stress_adaptive(d, active)

    def _relax(self, d, todo) -> dict:
        out = self.batch.relax(d, active=todo)
        self._count(out, todo)
        self.last_energy[todo] = out["energy_eV_per_atom"][todo]
        self.last_d[todo] = d[todo]
        self.unconverged[todo & ~out["converged"]] += 1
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

    def energy_density(self, deformation) -> np.ndarray:
        if self.mode == "tangent":
            d = np.asarray(deformation)
            eps = 0.5 * (d + np.transpose(d, (0, 2, 1))) - np.eye(3)
            return 0.5 * np.einsum("eij,eijkl,ekl->e", eps, self._tangent, eps)
        energy = (self.last_energy - self.e0) * self._energy_scale
        return energy + self.work_since if self.mode == "adaptive" else energy
