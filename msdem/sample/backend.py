"""The one interface of the atomic-sample back ends (CPU `SampleBatch`, CUDA `CudaSampleBatch`; the thermal
samples' `ThermalSampleBatch` of msdem/sample/thermal_backend.py, which runs an MD window where these relax).

`SampleBackend` holds what every back end shares: the constructor's settings, the periodic cells
D·Q·B (eq. 7), the reference volume, the determinant check, the `relax()` result dict and the
state (positions and neighbour topology) as host arrays under fixed names. A back end supplies
only where its arrays live and how it relaxes:

- `_init_storage(frac)` and `_alloc(k)`: its arrays (fractional positions; topology of width k,
  every sample marked for a rebuild);
- `_read(name)` / `_write(name, value)`: a host copy of one state array / overwrite it in place
  (names in `STATE_ARRAYS`; on a device these copy from and to the device);
- `_relax(cells, active, dstrain, tol, perturb_of, dfrac)`: relax the active samples in the given
  cells, warm-started from their fractional positions moved by the predicted inner displacement
  Γ : ΔE' (`dstrain` (S, 6) the lattice-frame strain increments, Γ = `internal_strain`) and, for sample s
  with perturb_of[s] = r >= 0, by the fractional perturbation dfrac[r] (N, 3), each until its largest
  force is below its own tolerance `tol` (S,) eV/Å; the neighbour topology is re-checked at every
  FIRE step (rebuilt when an atom moved beyond what the skin allows); per sample also the bonds in
  the cutoff zone and the periodicity deviation of the relaxed state (below).

All of them are abstract, so a back end that lacks one fails at construction, not in a run.

The warm start (msdem/sample/predict.py): the last relaxed fractional positions, mapped affinely
to the new cell and, with `predict`, moved by the first-order internal-strain response of the
strain increment since that relaxation (without it the sublattice shift of a shear increment is
left to FIRE, which takes no step when the force it induces is below the tolerance: a dead band
in which the stress lags). The tolerance of a sample is `fmax_eV_A`, or with `fmax_rel`
min(fmax_eV_A, max(fmax_floor_eV_A, fmax_rel·|Φ : E'|)): relative to the force its strain E' (from
the undeformed sample) induces on the affinely mapped lattice, so the relative error of the inner
coordinates, and of the stress they carry, is bounded at any amplitude.

Finite strain (issue 17):
- `perturb_A` > 0: before a relaxation, every active sample whose warm start still has the lattice
  periodicity of one cubic cell (n = 1: its last relaxed state did not break it, or it was never
  relaxed) gets a random displacement, each Cartesian component uniform in [−perturb_A, perturb_A] Å,
  mean removed (no net translation), drawn on the host from numpy's PCG64 seeded by (seed, the
  sample's global id, the number of its relaxations so far): deterministic, the same on every back
  end and however the samples are distributed. A sample with n >= 2 can so leave the homogeneous
  (Cauchy–Born) branch where that branch is unstable; a stable one relaxes back. Each relaxation then
  pays for removing the perturbation (more FIRE steps): 0 (the default) keeps the unperturbed warm start.
- `cauchy_born_broken`: the relaxed state breaks the n = 1 periodicity: an atom and its image one
  cubic cell away differ (after the cell translation) by more than 2·sqrt(N)·f / K_SOFT_EV_A2 Å (plus
  rounding), `periodicity_tolerance_A`, f = max(tol, the largest force left): a state whose largest
  force is f lies within |f|₂/λ_min <= sqrt(N)·f/λ_min of its minimum, and two atoms' displacements
  differ by at most twice that; λ_min >= K_SOFT_EV_A2 on a homogeneous branch not about to become
  unstable.
- `cutoff_zone_bonds`: bonds with R − D < r < R + D in the relaxed state, where the Tersoff cutoff
  function switches off and its steep derivative adds a spurious stress (the rise past ~38 % [100]
  strain); a sample is flagged when it has more than `cutoff_zone_max_bonds`, with a logged warning.
The cumulative flags `cauchy_born_ever` and `cutoff_zone_ever` are kept with the state.
"""

from __future__ import annotations

import abc
import logging

import numpy as np

from msdem.crystal import diamond_fractional
from msdem.sample.predict import green_lagrange_lattice, voigt
from msdem.sample.state import Relaxation, SampleSettings, SampleState, StrainResponse
from msdem.tersoff.params import TersoffParams
from msdem.units import MASS_SI_AMU

STATE_ARRAYS = ("frac", "count", "nbr_j", "nbr_shift", "ref_pos", "ref_cell", "tmax")
"""Per-sample state a resumed run needs: fractional positions (S, N, 3), neighbour counts (S, N),
neighbour indices (S, N, K) and image shifts (S, N, K, 3), positions (S, N, 3) Å and cell (S, 3, 3) Å of
the last neighbour build, largest image shift (S,) of that build."""

RESULT_KEYS = ("stress_GPa", "energy_eV_per_atom", "max_force_eV_per_A", "steps", "converged", "neighbor_builds",
               "active", "tolerance_eV_per_A", "cauchy_born_broken", "cutoff_zone_bonds", "periodicity_deviation_A",
               "periodicity_tolerance_A", "perturbed")

FLAG_ARRAYS = ("cauchy_born_ever", "cutoff_zone_ever", "cauchy_born_last", "relax_count", "cauchy_born_first")
"""Host state of the finite-strain flags (S,): ever broken the n = 1 periodicity, ever flagged for bonds
in the cutoff zone, the last relaxed state broke it (no perturbation then), relaxations so far (the
perturbation's stream), the sample's relaxation (0-based count) whose state first broke it (−1: never)."""

K_SOFT_EV_A2 = 0.1
"""Stiffness (eV/Å²) below which a homogeneous state counts as at its Cauchy–Born instability: the
smallest non-zero eigenvalue of the Hessian of a perfect 64-atom sample is 3.06 eV/Å² for the paper's set
and 0.40 eV/Å² for LAMMPS's Si.tersoff (finite differences, tests/sample/test_sample_finite_strain.py), so
K_SOFT is 4–30x softer: a stable homogeneous sample's residual non-periodicity stays below the
tolerance; past an instability the states differ by a finite fraction of an Å, far above it."""

log = logging.getLogger(__name__)

PREDICTOR_ARRAYS = ("strain_ref", "internal_strain", "force_response")
"""Host state of the prediction: lattice-frame Green–Lagrange strain (S, 3, 3) of each sample's last
relaxation, Γ (N, 3, 6) and Φ (N, 3, 6) (msdem/sample/predict.py)."""


def check_deformations(deformations, n_samples: int) -> np.ndarray:
    """`deformations` as (n_samples, 3, 3) floats; ValueError naming the first sample with det D <= 0 (or NaN)."""
    d = np.asarray(deformations, float).reshape(-1, 3, 3)
    if len(d) != n_samples:
        raise ValueError(f"{len(d)} deformation gradients for {n_samples} samples")
    det = (d[:, 0, 0] * (d[:, 1, 1] * d[:, 2, 2] - d[:, 1, 2] * d[:, 2, 1])  # a 3 x 3 determinant written out:
           - d[:, 0, 1] * (d[:, 1, 0] * d[:, 2, 2] - d[:, 1, 2] * d[:, 2, 0])  # 6x cheaper than numpy's batched LU
           + d[:, 0, 2] * (d[:, 1, 0] * d[:, 2, 1] - d[:, 1, 1] * d[:, 2, 0]))
    bad = np.flatnonzero(~(det > 0))
    if bad.size:
        raise ValueError(f"sample {bad[0]}: deformation gradient has det = {det[bad[0]]:.3g} <= 0")
    return d


class SampleBackend(abc.ABC):
    """All atomic samples of a mesh: one rotation each, warm-started relaxations, stresses.

    >>> batch = make_backend(params, rotations, SampleSettings.from_config(), device="cpu", a_A=5.431, seed=0)
    >>>                                                 # (S, 3, 3) lattice rotations Q (msdem.sample.factory)
    >>> out = batch.relax(deformations)                 # (S, 3, 3) deformation gradients D
    >>> out["stress_GPa"]                               # (S, 3, 3), tension positive, global frame

    Attributes: n_samples S, n_atoms N per sample, mass_amu of one sample, k the neighbour-array
    width, total_steps the FIRE steps of all relaxations so far.
    """

    def __init__(self, params: TersoffParams, rotations, settings: SampleSettings, *, a_A: float, seed: int,
                 sample_ids, response: StrainResponse | None):
        """`settings` (SampleSettings.from_config: the schema's defaults), `a_A` the lattice constant (Å),
        `seed` the perturbation's stream, `sample_ids` the samples' global ids (None: 0..S−1), `response`
        the strain response of one unrotated sample (None when `settings.needs_response` is false);
        `msdem.sample.factory.make_backend` supplies a_A and the response."""
        rotations = np.ascontiguousarray(rotations, dtype=float).reshape(-1, 3, 3)
        n_cells = settings.cells
        if n_cells < 1:
            raise ValueError("n_cells must be >= 1")
        self.settings = settings
        self.params = params
        self.n_cells = n_cells
        self.a_A = float(a_A)
        self.rotations = rotations
        self.basis = n_cells * self.a_A * np.eye(3)
        self.fmax_eV_A = settings.fmax_eV_A
        fmax_rel = settings.fmax_rel
        if fmax_rel is not None and not fmax_rel > 0:
            raise ValueError(f"fmax_rel = {fmax_rel} must be > 0 (or None: the absolute tolerance alone)")
        self.predict = bool(settings.predict)
        self.fmax_rel = fmax_rel
        self.fmax_floor_eV_A = float(settings.fmax_floor_eV_A)
        self.max_steps = settings.max_steps
        self.skin_A = settings.skin_A
        self.dt_ps = settings.dt_fs * 1e-3
        self.dt_max_ps = settings.dt_max_fs * 1e-3
        self._p = params.as_array()
        frac0 = diamond_fractional(n_cells)
        self.n_samples = len(rotations)
        self.n_atoms = len(frac0)
        self.total_steps = 0
        self.mass_amu = MASS_SI_AMU * self.n_atoms
        perturb_A, cutoff_zone_max_bonds = settings.perturb_A, settings.cutoff_zone_max_bonds
        if not perturb_A >= 0:
            raise ValueError(f"perturb_A = {perturb_A} must be >= 0")
        if not cutoff_zone_max_bonds >= 0:
            raise ValueError(f"cutoff_zone_max_bonds = {cutoff_zone_max_bonds} must be >= 0")
        self.perturb_A = float(perturb_A)
        self.seed = int(seed)
        self.cutoff_zone_max_bonds = int(cutoff_zone_max_bonds)
        self.sample_ids = (np.arange(self.n_samples) if sample_ids is None
                           else np.asarray(sample_ids, dtype=np.int64).reshape(-1))
        if len(self.sample_ids) != self.n_samples:
            raise ValueError(f"{len(self.sample_ids)} sample_ids for {self.n_samples} samples")
        self.partner = lattice_partners(n_cells)
        for name in ("cauchy_born_ever", "cutoff_zone_ever", "cauchy_born_last"):
            setattr(self, name, np.zeros(self.n_samples, dtype=np.bool_))
        self.relax_count = np.zeros(self.n_samples, dtype=np.int64)
        self.cauchy_born_first = np.full(self.n_samples, -1, dtype=np.int64)
        self.k = 0
        self._init_storage(np.ascontiguousarray(np.broadcast_to(frac0, (self.n_samples, self.n_atoms, 3))))
        self._alloc(16)
        self.strain_ref = np.zeros((self.n_samples, 3, 3))
        self._last_cells = None  # `_cells_of_active`: every sample's cell at its last relaxation
        if response is None:
            if settings.needs_response:
                raise ValueError("predict or fmax_rel needs the strain response: build the batch with "
                                 "msdem.sample.factory.make_backend (or pass response=)")
            response = StrainResponse.zeros(self.n_atoms)
        if response.internal_strain.shape != (self.n_atoms, 3, 6):
            raise ValueError(f"strain response for {len(response.internal_strain)} atoms, "
                             f"the samples have {self.n_atoms}")
        self.internal_strain = np.array(response.internal_strain, dtype=float)
        self.force_response = np.array(response.force_response, dtype=float)

    # ---- what a back end supplies -------------------------------------------------------------------
    @abc.abstractmethod
    def _init_storage(self, frac: np.ndarray) -> None:
        """Create the arrays of the back end; the samples start at fractional positions `frac` (S, N, 3)."""

    @abc.abstractmethod
    def _alloc(self, k: int) -> None:
        """(Re)create the topology arrays with width k (sets self.k); every sample is rebuilt on next use."""

    @abc.abstractmethod
    def _read(self, name: str) -> np.ndarray:
        """A host copy of the state array `name` (one of STATE_ARRAYS)."""

    @abc.abstractmethod
    def _write(self, name: str, value: np.ndarray) -> None:
        """Overwrite the state array `name` with `value` (same shape; cast to the back end's dtype)."""

    @abc.abstractmethod
    def _relax(self, cells: np.ndarray, active: np.ndarray, dstrain: np.ndarray, tol: np.ndarray,
               perturb_of: np.ndarray, dfrac: np.ndarray) -> dict:
        """Relax the active samples in `cells` (S, 3, 3) from their warm start moved by Γ : dstrain (S, 6)
        and by dfrac[perturb_of[s]] where perturb_of[s] >= 0, sample s until its largest force is <=
        tol[s] eV/Å (or max_steps), re-checking the topology every FIRE step; arrays stress_GPa,
        energy_eV_per_atom, max_force_eV_per_A, steps, neighbor_builds, cutoff_zone_bonds,
        periodicity_deviation_A (`periodicity_deviation` of the relaxed state; entries of inactive
        samples are ignored) plus any back-end diagnostics."""

    # ---- shared ---------------------------------------------------------------------------------------
    def cells(self, deformations) -> np.ndarray:
        """Periodic cells (rows = lattice vectors) (D·Q·B)ᵀ of all samples."""
        d = np.asarray(deformations, float).reshape(-1, 3, 3)
        return np.ascontiguousarray(np.transpose(d @ self.rotations @ self.basis, (0, 2, 1)))

    def _cells_of_active(self, d, act) -> np.ndarray:
        """`cells(d)` in the rows `act`; every other row the cell it last had (a back end may invert every
        cell, so each row stays a valid one), computed row for row as `cells` does: a few active samples
        of many (`shared` coupling) no longer pay for all."""
        if self._last_cells is None:
            self._last_cells = self.cells(np.broadcast_to(np.eye(3), (self.n_samples, 3, 3)))
        self._last_cells[act] = np.transpose(d[act] @ self.rotations[act] @ self.basis, (0, 2, 1))
        return self._last_cells

    def reference_volume_A3(self) -> float:
        """Volume of an undeformed sample, Å³."""
        return float(abs(np.linalg.det(self.basis)))

    def check_deformations(self, deformations) -> np.ndarray:
        """The deformations as (S, 3, 3) floats (module function `check_deformations`)."""
        return check_deformations(deformations, self.n_samples)

    def relax(self, deformations, active=None, start_frac=None) -> Relaxation:
        """Deform every (active) sample by D, relax from its warm start, return stress and diagnostics
        (a `Relaxation`, fields RESULT_KEYS; zeros for the samples left alone, whose positions are kept).
        `start_frac` (k, N, 3), one per active sample in index order: the fractional positions the relaxation
        starts from instead of the warm start (the shared coupling's exact homogeneous state; not with
        perturbations, whose seeded displacement it would replace)."""
        d = self.check_deformations(deformations)
        active = np.ones(self.n_samples, dtype=np.bool_) if active is None else np.asarray(active, dtype=np.bool_)
        # the strains and tolerances of the active samples only (a few of many: `shared` coupling)
        act = np.flatnonzero(active)
        strain = self.strain_ref.copy()
        strain[act] = green_lagrange_lattice(d[act], self.rotations[act])
        dstrain = np.zeros((self.n_samples, 6))
        if self.predict and start_frac is None:  # a given start takes no predicted step
            dstrain[act] = voigt(strain[act] - self.strain_ref[act])
        tol = np.full(self.n_samples, float(self.fmax_eV_A))
        tol[act] = self.tolerances(strain[act])
        cells = self._cells_of_active(d, act)
        perturb_of = np.full(self.n_samples, -1, dtype=np.int64)
        dfrac = np.zeros((0, self.n_atoms, 3))
        if start_frac is not None:  # the start itself: frac + dfrac with no predicted step
            if self.perturb_A > 0:
                raise ValueError("start_frac replaces the seeded perturbation: not with perturb_A > 0")
            start_frac = np.asarray(start_frac, float)
            if start_frac.shape != (len(act), self.n_atoms, 3):
                raise ValueError(f"start_frac: shape {start_frac.shape}, expected {(len(act), self.n_atoms, 3)}")
            perturb_of[act] = np.arange(len(act))
            dfrac = np.ascontiguousarray(start_frac - self._read("frac")[act])
        elif self.perturb_A > 0:
            idx = np.flatnonzero(active & ~self.cauchy_born_last)
            perturb_of[idx] = np.arange(len(idx))
            dfrac = np.ascontiguousarray(self.perturbation_A(idx) @ np.linalg.inv(cells[idx]))
        out = self._relax(cells, active, np.ascontiguousarray(dstrain), tol, perturb_of, dfrac)
        inactive = ~active
        for key in ("stress_GPa", "energy_eV_per_atom", "max_force_eV_per_A", "steps", "neighbor_builds",
                    "cutoff_zone_bonds", "periodicity_deviation_A"):
            out[key][inactive] = 0
        self.strain_ref[active] = strain[active]
        self.total_steps += int(out["steps"][active].sum())
        self.relax_count[active] += 1
        out["converged"] = out["max_force_eV_per_A"] <= tol
        out["active"] = active
        out["tolerance_eV_per_A"] = tol
        out["perturbed"] = (perturb_of >= 0) & (start_frac is None)
        self._flag(out, active, tol)
        return Relaxation(**out)

    def periodicity_tolerance_A(self, force_eV_A) -> np.ndarray:
        """Largest periodicity deviation (Å) a relaxed state with largest force <= force_eV_A may keep on a
        stable homogeneous branch: 2·sqrt(N)·force / K_SOFT_EV_A2, plus 1e-9 Å for rounding (module docstring)."""
        return 2.0 * np.sqrt(self.n_atoms) * np.asarray(force_eV_A, float) / K_SOFT_EV_A2 + 1e-9

    def _flag(self, out: dict, active: np.ndarray, tol: np.ndarray) -> None:
        """The finite-strain flags of one relaxation: into `out`, the cumulative arrays, and the log."""
        # the relaxation's residual force: its tolerance, or the force it stopped at (max_steps)
        out["periodicity_tolerance_A"] = self.periodicity_tolerance_A(np.maximum(tol, out["max_force_eV_per_A"]))
        broken = active & (out["periodicity_deviation_A"] > out["periodicity_tolerance_A"])
        zone = active & (out["cutoff_zone_bonds"] > self.cutoff_zone_max_bonds)
        out["cauchy_born_broken"] = broken
        new_cb = broken & ~self.cauchy_born_ever
        new_zone = zone & ~self.cutoff_zone_ever
        self.cauchy_born_last[active] = broken[active]
        self.cauchy_born_first[new_cb] = self.relax_count[new_cb] - 1  # this relaxation (already counted)
        self.cauchy_born_ever |= broken
        self.cutoff_zone_ever |= zone
        if new_cb.any():
            log.warning("%d samples' relaxed states break the n = 1 lattice periodicity (Cauchy-Born instability; "
                        "largest deviation %.3g A)", int(new_cb.sum()), float(out["periodicity_deviation_A"].max()))
        if new_zone.any():
            log.warning("%d samples have more than %d bonds in the Tersoff cutoff zone R - D < r < R + D (up to %d): "
                        "their stress carries the cutoff artefact", int(new_zone.sum()), self.cutoff_zone_max_bonds,
                        int(out["cutoff_zone_bonds"][new_zone].max()))

    def perturbation_A(self, idx) -> np.ndarray:
        """The Cartesian perturbation (len(idx), N, 3) Å the next relaxation gives samples `idx` (module
        docstring): uniform in [−perturb_A, perturb_A] per component, mean removed, PCG64 seeded by
        (seed, global sample id, relaxations so far)."""
        out = np.empty((len(idx), self.n_atoms, 3))
        for r, s in enumerate(np.asarray(idx, dtype=np.int64)):
            rng = np.random.default_rng([self.seed, int(self.sample_ids[s]), int(self.relax_count[s])])
            u = rng.uniform(-self.perturb_A, self.perturb_A, size=(self.n_atoms, 3))
            out[r] = u - u.mean(axis=0)
        return out

    def tolerances(self, strain) -> np.ndarray:
        """Convergence tolerance (k,) eV/Å of samples at lattice-frame strains E' (k, 3, 3):
        fmax_eV_A, or min(fmax_eV_A, max(fmax_floor_eV_A, fmax_rel·max_atoms |Φ : E'|))."""
        if self.fmax_rel is None:
            return np.full(len(strain), float(self.fmax_eV_A))
        f = np.einsum("nqc,sc->snq", self.force_response, voigt(strain))
        induced = np.sqrt(np.max(np.sum(f * f, axis=2), axis=1))
        return np.minimum(self.fmax_eV_A, np.maximum(self.fmax_floor_eV_A, self.fmax_rel * induced))

    def save_positions(self) -> np.ndarray:
        """A host copy of the fractional positions (S, N, 3), for `restore_positions`."""
        return self._read("frac")

    def restore_positions(self, saved: np.ndarray) -> None:
        """Put the samples back at positions from `save_positions` (the topology stays as it is; so does
        the strain the next prediction starts from: to return to an earlier relaxed state use
        `save_warm_start` / `restore_warm_start`)."""
        self._write("frac", self._checked("frac", saved, (self.n_samples, self.n_atoms, 3)))

    def save_warm_start(self) -> dict:
        """The complete warm start (host copies): fractional positions and the strain they were relaxed at."""
        return {"frac": self._read("frac"), "strain_ref": self.strain_ref.copy()}

    def restore_warm_start(self, saved: dict) -> None:
        """Go back to a `save_warm_start()`: the next relaxation predicts from that state."""
        self.restore_positions(saved["frac"])
        self.strain_ref[...] = self._checked("strain_ref", saved["strain_ref"], (self.n_samples, 3, 3))

    def state_dict(self) -> SampleState:
        """Everything a resumed run needs to continue bit for bit (positions, neighbour topology and the
        prediction's state), as host arrays; the same fields on every back end."""
        return SampleState(**{name: self._read(name) for name in STATE_ARRAYS},
                           **{name: getattr(self, name).copy() for name in PREDICTOR_ARRAYS},
                           **{name: getattr(self, name).copy() for name in FLAG_ARRAYS},
                           k=self.k, total_steps=self.total_steps)

    def load_state_dict(self, state: SampleState | dict) -> None:
        """Restore a `state_dict()` (or the dict of a checkpoint written before `SampleState`)."""
        state = SampleState.from_saved(state)
        k = int(state.k)
        s, n = self.n_samples, self.n_atoms
        shapes = {"frac": (s, n, 3), "count": (s, n), "nbr_j": (s, n, k), "nbr_shift": (s, n, k, 3),
                  "ref_pos": (s, n, 3), "ref_cell": (s, 3, 3), "tmax": (s,)}
        values = {name: self._checked(name, state[name], shapes[name]) for name in STATE_ARRAYS}
        predictor = {name: self._checked(name, state[name], getattr(self, name).shape) for name in PREDICTOR_ARRAYS}
        flags = {name: self._checked(name, state[name], (s,)) for name in FLAG_ARRAYS}
        if k != self.k:
            self._alloc(k)
        for name in STATE_ARRAYS:
            self._write(name, values[name])
        for name in PREDICTOR_ARRAYS:
            setattr(self, name, np.array(predictor[name], dtype=float))
        for name in FLAG_ARRAYS:
            setattr(self, name, np.array(flags[name], dtype=getattr(self, name).dtype))
        self.total_steps = int(state.total_steps)

    @staticmethod
    def _checked(name: str, value, shape: tuple) -> np.ndarray:
        value = np.asarray(value)
        if value.shape != shape:
            raise ValueError(f"sample state {name!r}: shape {value.shape}, expected {shape}")
        return value


def lattice_partners(n_cells: int) -> np.ndarray:
    """(3, N): partner[c, i] = the atom one cubic cell (a0 along lattice axis c) away from atom i in the
    perfect n x n x n block (i itself for n = 1)."""
    frac = diamond_fractional(n_cells)
    key = {tuple(np.rint(f * 4 * n_cells).astype(int) % (4 * n_cells)): i for i, f in enumerate(frac)}
    partner = np.empty((3, len(frac)), dtype=np.int64)
    for c in range(3):
        shifted = frac + np.eye(3)[c] / n_cells
        for i, f in enumerate(shifted):
            partner[c, i] = key[tuple(np.rint(f * 4 * n_cells).astype(int) % (4 * n_cells))]
    return partner


def sample_flags_summary(batch: SampleBackend) -> dict:
    """The finite-strain flags of a batch for summary.json: samples that ever broke the n = 1 lattice
    periodicity (Cauchy–Born instabilities) and that ever had more than `cutoff_zone_max_bonds` bonds
    in the cutoff zone (this batch only: a distributed run sums the ranks')."""
    return {"cauchy_born_instabilities": int(np.count_nonzero(batch.cauchy_born_ever)),
            "cutoff_zone_elements": int(np.count_nonzero(batch.cutoff_zone_ever))}
