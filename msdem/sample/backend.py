"""The one interface of the atomic-sample back ends (CPU `SampleBatch`, CUDA `CudaSampleBatch`).

`SampleBackend` holds what every back end shares: the constructor's settings, the periodic cells
D·Q·B (eq. 7), the reference volume, the determinant check, the `relax()` result dict and the
state (positions and neighbour topology) as host arrays under fixed names. A back end supplies
only where its arrays live and how it relaxes:

- `_init_storage(frac)` and `_alloc(k)`: its arrays (fractional positions; topology of width k,
  every sample marked for a rebuild);
- `_read(name)` / `_write(name, value)`: a host copy of one state array / overwrite it in place
  (names in `STATE_ARRAYS`; on a device these copy from and to the device);
- `_relax(cells, active, dstrain, tol)`: relax the active samples in the given cells, warm-started
  from their fractional positions moved by the predicted inner displacement Γ : ΔE' (`dstrain`
  (S, 6) the lattice-frame strain increments, Γ = `internal_strain`), each until its largest force is
  below its own tolerance `tol` (S,) eV/Å.

All of them are abstract, so a back end that lacks one fails at construction, not in a run.

The warm start (msdem/sample/predict.py): the last relaxed fractional positions, mapped affinely
to the new cell and, with `predict`, moved by the first-order internal-strain response of the
strain increment since that relaxation (without it the sublattice shift of a shear increment is
left to FIRE, which takes no step when the force it induces is below the tolerance: a dead band
in which the stress lags). The tolerance of a sample is `fmax_eV_A`, or with `fmax_rel`
min(fmax_eV_A, max(fmax_floor_eV_A, fmax_rel·|Φ : E'|)): relative to the force its strain E' (from
the undeformed sample) induces on the affinely mapped lattice, so the relative error of the inner
coordinates, and of the stress they carry, is bounded at any amplitude.
"""

from __future__ import annotations

import abc

import numpy as np

from msdem.crystal import diamond_fractional
from msdem.sample.predict import green_lagrange_lattice, voigt
from msdem.tersoff.params import TersoffParams
from msdem.units import MASS_SI_AMU

STATE_ARRAYS = ("frac", "count", "nbr_j", "nbr_shift", "ref_pos", "ref_cell", "tmax")
"""Per-sample state a resumed run needs: fractional positions (S, N, 3), neighbour counts (S, N),
neighbour indices (S, N, K) and image shifts (S, N, K, 3), positions (S, N, 3) Å and cell (S, 3, 3) Å of
the last neighbour build, largest image shift (S,) of that build."""

RESULT_KEYS = ("stress_GPa", "energy_eV_per_atom", "max_force_eV_per_A", "steps", "converged", "neighbor_builds",
               "active", "tolerance_eV_per_A")

PREDICTOR_ARRAYS = ("strain_ref", "internal_strain", "force_response")
"""Host state of the prediction: lattice-frame Green–Lagrange strain (S, 3, 3) of each sample's last
relaxation, Γ (N, 3, 6) and Φ (N, 3, 6) (msdem/sample/predict.py)."""


class SampleBackend(abc.ABC):
    """All atomic samples of a mesh: one rotation each, warm-started relaxations, stresses.

    >>> batch = SampleBatch(params, rotations)          # (S, 3, 3) lattice rotations Q
    >>> out = batch.relax(deformations)                 # (S, 3, 3) deformation gradients D
    >>> out["stress_GPa"]                               # (S, 3, 3), tension positive, global frame

    Attributes: n_samples S, n_atoms N per sample, mass_amu of one sample, k the neighbour-array
    width, total_steps the FIRE steps of all relaxations so far.
    """

    def __init__(self, params: TersoffParams, rotations, n_cells: int = 2, a_A: float | None = None,
                 fmax_eV_A: float = 1e-4, max_steps: int = 5000, skin_A: float = 0.5, dt_fs: float = 1.0,
                 dt_max_fs: float = 5.0, predict: bool = True, fmax_rel: float | None = 1e-3,
                 fmax_floor_eV_A: float = 1e-8):
        from msdem.properties import equilibrium_lattice_constant

        rotations = np.ascontiguousarray(rotations, dtype=float).reshape(-1, 3, 3)
        if n_cells < 1:
            raise ValueError("n_cells must be >= 1")
        self.params = params
        self.n_cells = n_cells
        self.a_A = float(a_A) if a_A is not None else equilibrium_lattice_constant(params)
        self.rotations = rotations
        self.basis = n_cells * self.a_A * np.eye(3)
        self.fmax_eV_A = fmax_eV_A
        if fmax_rel is not None and not fmax_rel > 0:
            raise ValueError(f"fmax_rel = {fmax_rel} must be > 0 (or None: the absolute tolerance alone)")
        self.predict = bool(predict)
        self.fmax_rel = fmax_rel
        self.fmax_floor_eV_A = float(fmax_floor_eV_A)
        self.max_steps = max_steps
        self.skin_A = skin_A
        self.dt_ps = dt_fs * 1e-3
        self.dt_max_ps = dt_max_fs * 1e-3
        self._p = params.as_array()
        frac0 = diamond_fractional(n_cells)
        self.n_samples = len(rotations)
        self.n_atoms = len(frac0)
        self.total_steps = 0
        self.mass_amu = MASS_SI_AMU * self.n_atoms
        self.k = 0
        self._init_storage(np.ascontiguousarray(np.broadcast_to(frac0, (self.n_samples, self.n_atoms, 3))))
        self._alloc(16)
        self.strain_ref = np.zeros((self.n_samples, 3, 3))
        if self.predict or self.fmax_rel is not None:
            from msdem.sample.predict import strain_response

            self.internal_strain, self.force_response = strain_response(params, n_cells, self.a_A)
        else:
            self.internal_strain = np.zeros((self.n_atoms, 3, 6))
            self.force_response = np.zeros((self.n_atoms, 3, 6))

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
    def _relax(self, cells: np.ndarray, active: np.ndarray, dstrain: np.ndarray, tol: np.ndarray) -> dict:
        """Relax the active samples in `cells` (S, 3, 3) from their warm start moved by Γ : dstrain (S, 6),
        sample s until its largest force is <= tol[s] eV/Å (or max_steps); arrays stress_GPa,
        energy_eV_per_atom, max_force_eV_per_A, steps, neighbor_builds (entries of inactive samples
        are ignored) plus any back-end diagnostics."""

    # ---- shared ---------------------------------------------------------------------------------------
    def cells(self, deformations) -> np.ndarray:
        """Periodic cells (rows = lattice vectors) (D·Q·B)ᵀ of all samples."""
        d = np.asarray(deformations, float).reshape(-1, 3, 3)
        return np.ascontiguousarray(np.transpose(d @ self.rotations @ self.basis, (0, 2, 1)))

    def reference_volume_A3(self) -> float:
        """Volume of an undeformed sample, Å³."""
        return float(abs(np.linalg.det(self.basis)))

    def check_deformations(self, deformations) -> np.ndarray:
        """The deformations as (S, 3, 3) floats; ValueError naming the first sample with det D <= 0 (or NaN)."""
        d = np.asarray(deformations, float).reshape(-1, 3, 3)
        if len(d) != self.n_samples:
            raise ValueError(f"{len(d)} deformation gradients for {self.n_samples} samples")
        det = np.linalg.det(d)
        bad = np.flatnonzero(~(det > 0))
        if bad.size:
            raise ValueError(f"sample {bad[0]}: deformation gradient has det = {det[bad[0]]:.3g} <= 0")
        return d

    def relax(self, deformations, active=None) -> dict:
        """Deform every (active) sample by D, relax from its warm start, return stress and diagnostics
        (RESULT_KEYS; zeros for the samples left alone, whose positions are kept)."""
        d = self.check_deformations(deformations)
        active = np.ones(self.n_samples, dtype=np.bool_) if active is None else np.asarray(active, dtype=np.bool_)
        strain = green_lagrange_lattice(d, self.rotations)
        dstrain = voigt(strain - self.strain_ref) if self.predict else np.zeros((self.n_samples, 6))
        dstrain[~active] = 0.0
        tol = self.tolerances(strain)
        out = self._relax(self.cells(d), active, np.ascontiguousarray(dstrain), tol)
        for key in ("stress_GPa", "energy_eV_per_atom", "max_force_eV_per_A", "steps", "neighbor_builds"):
            out[key][~active] = 0
        self.strain_ref[active] = strain[active]
        self.total_steps += int(out["steps"][active].sum())
        out["converged"] = out["max_force_eV_per_A"] <= tol
        out["active"] = active
        out["tolerance_eV_per_A"] = tol
        return out

    def tolerances(self, strain) -> np.ndarray:
        """Convergence tolerance (S,) eV/Å of each sample at lattice-frame strains E' (S, 3, 3):
        fmax_eV_A, or min(fmax_eV_A, max(fmax_floor_eV_A, fmax_rel·max_atoms |Φ : E'|))."""
        if self.fmax_rel is None:
            return np.full(self.n_samples, float(self.fmax_eV_A))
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

    def state_dict(self) -> dict:
        """Everything a resumed run needs to continue bit for bit (positions, neighbour topology and the
        prediction's state), as host arrays; the same keys on every back end."""
        return {**{name: self._read(name) for name in STATE_ARRAYS},
                **{name: getattr(self, name).copy() for name in PREDICTOR_ARRAYS},
                "k": self.k, "total_steps": self.total_steps}

    def load_state_dict(self, state: dict) -> None:
        k = int(state["k"])
        s, n = self.n_samples, self.n_atoms
        shapes = {"frac": (s, n, 3), "count": (s, n), "nbr_j": (s, n, k), "nbr_shift": (s, n, k, 3),
                  "ref_pos": (s, n, 3), "ref_cell": (s, 3, 3), "tmax": (s,)}
        values = {name: self._checked(name, state[name], shapes[name]) for name in STATE_ARRAYS}
        predictor = {name: self._checked(name, state[name], getattr(self, name).shape) for name in PREDICTOR_ARRAYS}
        if k != self.k:
            self._alloc(k)
        for name in STATE_ARRAYS:
            self._write(name, values[name])
        for name in PREDICTOR_ARRAYS:
            setattr(self, name, np.array(predictor[name], dtype=float))
        self.total_steps = int(state["total_steps"])

    @staticmethod
    def _checked(name: str, value, shape: tuple) -> np.ndarray:
        value = np.asarray(value)
        if value.shape != shape:
            raise ValueError(f"sample state {name!r}: shape {value.shape}, expected {shape}")
        return value
