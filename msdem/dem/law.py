"""What `DEM` needs from a material law: the one seam between the macro dynamics and a stress model.

Implemented by `LinearElasticLaw` (msdem/dem/model.py, the test double) and `SampleLaw`
(msdem/dem/coupling.py, the atomic samples). Arrays are per element: deformation (E, 3, 3),
stress (E, 3, 3) Pa, energy density (E,) J/m³ of reference volume.
"""

from __future__ import annotations

from typing import Protocol, runtime_checkable

import numpy as np


@runtime_checkable
class MaterialLaw(Protocol):
    density_kg_m3: float
    """Mass density of the undeformed material."""

    n_elements: int | None
    """How many elements the law serves (their order is the DEM's own elements); None: any number."""

    def stress(self, deformation: np.ndarray, active: np.ndarray | None = None) -> np.ndarray:
        """Cauchy stress (E, 3, 3) Pa of the elements at deformation gradients D (E, 3, 3); `active` (E,)
        bool, where given, marks the elements that must be updated (others may keep their last stress)."""

    def energy_density(self, deformation: np.ndarray) -> np.ndarray:
        """Strain energy (E,) J per m³ of reference volume."""

    def max_wave_speed(self) -> float:
        """Largest elastic wave speed, m/s (the CFL limit of the time step)."""

    def state_dict(self) -> dict:
        """What a resumed run needs to continue bit for bit (picklable)."""

    def load_state_dict(self, state: dict) -> None:
        """Restore a `state_dict()`."""
