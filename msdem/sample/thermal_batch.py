"""The thermal samples of a mesh (issue 31): one `ThermalSample` per element, carried from macro step to macro
step (the heterogeneous-multiscale way: no re-equilibration from scratch).

Sample s has the lattice rotation Q_s and the basis B = n·a·I; at a macro step with deformation D_s its
cell becomes D_s·Q_s·B (eq. 7: positions follow the deformation increment affinely, peculiar velocities
are kept), then it runs one MD window (equilibration, then the averaged production) and returns the
time-averaged eq. 9 stress (global frame, tension positive, kinetic term included) with its block-averaging
error. Sample s draws its noise from its own stream (seed, sample_ids[s]), so the result does not depend on
how the samples are distributed. `state_dict()` holds everything a resumed run needs, bit for bit.

Not yet behind the `SampleBackend` seam: the DEM does not call this (dem.sample.temperature_K > 0 is refused).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msdem.crystal import diamond_fractional
from msdem.sample.backend import check_deformations
from msdem.sample.thermal import ThermalSample, ThermalSettings, ThermalState
from msdem.tersoff.params import TersoffParams


@dataclass(frozen=True)
class ThermalRun:
    """One macro step of a batch, per sample (S leading; zeros for the samples left alone): the averaged
    stress (S, 3, 3) GPa and its error, the mean kinetic temperature (K) and potential energy (eV/atom),
    the blocks and their length (steps), and whether the blocks are reliable (msdem.sample.thermal)."""

    stress_GPa: np.ndarray
    stress_error_GPa: np.ndarray
    temperature_K: np.ndarray
    energy_eV_per_atom: np.ndarray
    blocks: np.ndarray
    block_steps: np.ndarray
    blocks_reliable: np.ndarray
    active: np.ndarray


class ThermalBatch:
    """All thermal samples of a mesh: `run(deformations)` per macro step (module docstring)."""

    def __init__(self, params: TersoffParams, rotations, settings: ThermalSettings, *, cells: int, a_A: float,
                 seed: int, sample_ids=None):
        """`rotations` (S, 3, 3) lattice rotations Q, `cells` n (n >= 2: 8 n³ atoms), `a_A` the lattice
        parameter of the undeformed samples (a(T) for a body at rest without thermal stress,
        msdem/sample/thermal_expansion.py), `seed` and `sample_ids` (None: 0..S−1) their random streams."""
        self.rotations = np.ascontiguousarray(rotations, dtype=float).reshape(-1, 3, 3)
        self.n_samples = len(self.rotations)
        self.basis = int(cells) * float(a_A) * np.eye(3)
        self.sample_ids = (np.arange(self.n_samples) if sample_ids is None
                           else np.asarray(sample_ids, dtype=np.int64).reshape(-1))
        if len(self.sample_ids) != self.n_samples:
            raise ValueError(f"{len(self.sample_ids)} sample_ids for {self.n_samples} samples")
        frac = diamond_fractional(int(cells))
        reference = self.cells(np.broadcast_to(np.eye(3), (self.n_samples, 3, 3)))
        self.samples = [ThermalSample.new(params, frac, reference[s], settings, seed=seed,
                                          sample_id=int(self.sample_ids[s])) for s in range(self.n_samples)]
        self.n_atoms = len(frac)

    def cells(self, deformations) -> np.ndarray:
        """Periodic cells (rows = lattice vectors) (D·Q·B)ᵀ of all samples (eq. 7)."""
        d = np.asarray(deformations, float).reshape(-1, 3, 3)
        return np.ascontiguousarray(np.transpose(d @ self.rotations @ self.basis, (0, 2, 1)))

    def run(self, deformations, active=None) -> ThermalRun:
        """One macro step: every (active) sample's cell follows D (eq. 7), then one MD window each."""
        d = check_deformations(deformations, self.n_samples)
        active = np.ones(self.n_samples, dtype=bool) if active is None else np.asarray(active, dtype=bool)
        cells = self.cells(d)
        s = self.n_samples
        out = {"stress_GPa": np.zeros((s, 3, 3)), "stress_error_GPa": np.zeros((s, 3, 3)),
               "temperature_K": np.zeros(s), "energy_eV_per_atom": np.zeros(s), "blocks": np.zeros(s, dtype=int),
               "block_steps": np.zeros(s, dtype=int), "blocks_reliable": np.zeros(s, dtype=bool)}
        for i in np.flatnonzero(active):
            sample = self.samples[i]
            sample.deform(cells[i])
            r = sample.run()
            out["stress_GPa"][i], out["stress_error_GPa"][i] = r.stress_GPa, r.stress_error_GPa
            out["temperature_K"][i], out["energy_eV_per_atom"][i] = r.temperature_K, r.energy_eV_per_atom
            out["blocks"][i], out["block_steps"][i] = r.blocks, r.block_steps
            out["blocks_reliable"][i] = r.blocks_reliable
        return ThermalRun(**out, active=active)

    def state_dict(self) -> list[ThermalState]:
        """Copies of every sample's `ThermalState` (positions, velocities, cell, sites, random stream, steps)."""
        return [sample.state.copy() for sample in self.samples]

    def load_state_dict(self, states) -> None:
        """Restore a `state_dict()`: the next `run` continues bit for bit."""
        states = list(states)
        if len(states) != self.n_samples:
            raise ValueError(f"thermal batch state of {len(states)} samples, the batch has {self.n_samples}")
        for sample, state in zip(self.samples, states):
            if state.positions_A.shape != (self.n_atoms, 3):
                raise ValueError(f"thermal sample state of {len(state.positions_A)} atoms, expected {self.n_atoms}")
            sample.state = state.copy()
