"""Element stress from atomic samples (eq. 6–10), with the coupling modes that trade time for error.

- `full` (the paper's method, the reference): every element whose deformation changed (beyond
  round-off, 1e-12) since its last relaxation is relaxed again, warm-started; an element no wave
  has reached keeps D = I and is skipped, which changes nothing.
- `adaptive`: an element is relaxed only when its D has moved more than `tol` since its last
  relaxation; meanwhile its stress is advanced with its own tangent stiffness (from its sample).
- `tangent`: stress from each element's tangent stiffness alone (exact only at small strain).
"""

from __future__ import annotations

import numpy as np

from msdem.dem.model import max_wave_speed
from msdem.polycrystal import cubic_tensor
from msdem.sample.backend import SampleBackend
from msdem.units import A3_M3, AMU_KG, EV_J, GPA_PA


def _copy(value):
    return value.copy() if isinstance(value, np.ndarray) else value


def cubic_stiffness_pa(c11_gpa, c12_gpa, c44_gpa) -> np.ndarray:
    """C_ijkl (3, 3, 3, 3) Pa of a cubic crystal in its cube axes, from C11, C12, C44 in GPa."""
    return cubic_tensor(c11_gpa, c12_gpa, c44_gpa) * GPA_PA


class SampleLaw:
    """Element stresses from a batch of atomic samples (one per element): a `MaterialLaw`
    (msdem/dem/law.py) over any `SampleBackend`."""

    MODES = ("full", "adaptive", "tangent")

    def __init__(self, batch: SampleBackend, cubic_gpa, mode: str = "full", tol: float = 1e-12,
                 tangent_strain: float = 1e-4):
        if mode not in self.MODES:
            raise ValueError(f"coupling mode {mode!r}: expected one of {self.MODES}")
        self.batch = batch
        self.mode = mode
        self.tol = tol if mode == "adaptive" else 1e-12
        n = batch.n_samples
        self.n_elements = n
        vol_m3 = batch.reference_volume_A3() * A3_M3
        self.density_kg_m3 = batch.mass_amu * AMU_KG / vol_m3
        self._energy_scale = batch.n_atoms * EV_J / vol_m3  # eV/atom -> J/m^3 of reference volume
        self.c_crystal = cubic_stiffness_pa(*cubic_gpa)
        self.last_d = np.tile(np.eye(3), (n, 1, 1))
        self.last_stress = np.zeros((n, 3, 3))
        self.last_energy = np.zeros(n)
        self.e0 = None
        self.relaxations = 0
        self.unconverged = np.zeros(n, dtype=int)
        self.tangent = None
        if mode in ("adaptive", "tangent"):
            self.tangent = self._tangents(tangent_strain)
        self._init_reference()

    def _init_reference(self) -> None:
        out = self.batch.relax(self.last_d)
        self.e0 = out["energy_eV_per_atom"].copy()
        self.last_stress = out["stress_GPa"] * GPA_PA
        self.last_energy = self.e0.copy()

    def _tangents(self, h: float) -> np.ndarray:
        """Per-element tangent stiffness (E, 3, 3, 3, 3) Pa from ± symmetric strains of its sample."""
        n = self.n_elements
        tan = np.zeros((n, 3, 3, 3, 3))
        eye = np.eye(3)
        saved = self.batch.save_warm_start()
        for k in range(3):
            for m in range(k, 3):
                e = np.zeros((3, 3))
                e[k, m] = e[m, k] = h
                sp = self.batch.relax(np.broadcast_to(eye + e, (n, 3, 3)).copy())["stress_GPa"]
                self.batch.restore_warm_start(saved)
                sm = self.batch.relax(np.broadcast_to(eye - e, (n, 3, 3)).copy())["stress_GPa"]
                self.batch.restore_warm_start(saved)
                ds = (sp - sm) * GPA_PA / (2 * h)  # dσ/dε_km for a symmetric pair (ε_km = ε_mk = h)
                if k == m:
                    tan[:, :, :, k, k] = ds
                else:
                    tan[:, :, :, k, m] = tan[:, :, :, m, k] = 0.5 * ds
        return tan

    _STATE = ("last_d", "last_stress", "last_energy", "e0", "relaxations", "unconverged")

    def state_dict(self) -> dict:
        """The law's history and its samples' state (copies: later steps do not change them)."""
        return {"law": {k: _copy(getattr(self, k)) for k in self._STATE}, "batch": self.batch.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        for k in self._STATE:
            setattr(self, k, _copy(state["law"][k]))
        self.batch.load_state_dict(state["batch"])

    def max_wave_speed(self) -> float:
        return max_wave_speed(self.c_crystal, self.density_kg_m3)

    def stress(self, deformation, active=None) -> np.ndarray:
        d = np.asarray(deformation)
        if self.mode == "tangent":
            eps = 0.5 * (d + np.transpose(d, (0, 2, 1))) - np.eye(3)
            return np.einsum("eijkl,ekl->eij", self.tangent, eps)
        change = np.max(np.abs(d - self.last_d), axis=(1, 2))
        todo = change > self.tol
        if active is not None:
            todo &= active
        sigma = self.last_stress.copy()
        if todo.any():
            out = self.batch.relax(d, active=todo)
            sigma[todo] = out["stress_GPa"][todo] * GPA_PA
            self.last_stress[todo] = sigma[todo]
            self.last_energy[todo] = out["energy_eV_per_atom"][todo]
            self.last_d[todo] = d[todo]
            self.unconverged[todo & ~out["converged"]] += 1
            self.relaxations += int(todo.sum())
        if self.mode == "adaptive":
            skipped = ~todo
            if skipped.any():  # advance with the element's own tangent from its last relaxation
                dd = d[skipped] - self.last_d[skipped]
                de = 0.5 * (dd + np.transpose(dd, (0, 2, 1)))
                sigma[skipped] += np.einsum("eijkl,ekl->eij", self.tangent[skipped], de)
        return sigma

    def energy_density(self, deformation) -> np.ndarray:
        if self.mode == "tangent":
            d = np.asarray(deformation)
            eps = 0.5 * (d + np.transpose(d, (0, 2, 1))) - np.eye(3)
            return 0.5 * np.einsum("eij,eijkl,ekl->e", eps, self.tangent, eps)
        return (self.last_energy - self.e0) * self._energy_scale
