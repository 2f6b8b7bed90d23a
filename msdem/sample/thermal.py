"""Thermal atomic samples (issue 31): Langevin MD of one periodic sample and its time-averaged eq. 9 stress.

The seed paper runs each sample's molecular dynamics "until the steady state is reached" and takes the
stress of eq. 9, σ = (1/V)(−Σ m (v − v̄)(v − v̄)ᵀ + W), W = Σ_bonds ∂E/∂d ⊗ d (the kernel's virial),
tension positive, the same convention as the 0 K stress of msdem/sample/engine.py (σ = −P, P the LAMMPS
pressure tensor with its kinetic part). Here that stress is averaged over an MD window at temperature T.

Thermostat: Langevin dynamics in the BAOAB splitting (Leimkuhler & Matthews, Appl. Math. Res. Express
2013, 34), not Bussi's stochastic velocity rescaling, because
- the sample is a stress *sampler* (the macro motion is carried by the mesh), so its own dynamics need not
  be preserved, while its canonical averages must be right: BAOAB's configurational sampling is exact for
  a harmonic crystal at any step and O(Δt²) with a small constant otherwise, and the virial is a
  configurational average;
- a 64-atom crystal at 300 K is nearly harmonic: a global rescaling (Bussi) scales all phonon modes alike
  and leaves the energy exchange between modes to the weak anharmonicity, so the mode energies, and the
  stress, decorrelate slowly (poor ergodicity); the local Langevin noise thermalizes every mode at the
  rate γ. Measured (benchmarks/thermal_vs_lammps.py --cells 2 --ps 50 --thermostats csvr langevin
  --lammps-seeds 21 22 23: LAMMPS on the deformed 64-atom sample of tests/sample/test_thermal.py, 300 K,
  damping 100 fs, 50 ps): with fix temp/csvr σ_xx = 1.044, 1.122, 1.061 ± 0.006 GPa for three seeds, a
  spread (0.04 GPa) 7x each run's block error; with fix langevin 1.099 ± 0.003 GPa, as ours.
The price: the dynamics are damped (time constant `damping_fs`), so a sample's stress is isothermal, not
adiabatic. The random kicks have their mean over atoms removed (LAMMPS `fix langevin ... zero yes`), so a
sample started at zero total momentum keeps it (up to rounding): 3N − 3 degrees of freedom, the internal
modes at exactly T, T = Σ m (v − v̄)² / (3 (N − 1) k_B).

One step (h = Δt, forces F known): v += h/2·F/m; x += h/2·v; v = c₁ v + c₂ ξ (c₁ = exp(−h/τ),
c₂ = sqrt((1 − c₁²) k_B T/m), ξ standard normal, mean over atoms removed); x += h/2·v; F = F(x);
v += h/2·F/m. Stress, temperature and energy are recorded at full steps. For a harmonic mode of frequency ω
the positions are sampled exactly and the full-step velocities with ⟨v²⟩ = (k_B T/m)(1 − (hω/2)²) (BAOAB on
a harmonic oscillator, Leimkuhler & Matthews 2013): at 1 fs and silicon's highest frequency (15.5 THz)
0.24 % low, a bound on the bias of the kinetic temperature and of the kinetic term (5e-4 GPa for 64
atoms at 300 K).

Random stream: counter-based, explicit state. Normal ξ number c of a sample is a pure function of
(key, c): SplitMix64's output function applied to key + (c + 1)·φ (φ = 0x9E3779B97F4A7C15, i.e. SplitMix64
itself, which passes BigCrush), two uniforms per Box–Muller pair. The state is the pair (key, counter)
of two integers in `ThermalState`: saving and restoring it continues a run bit for bit, on any back end
(a GPU thread can draw its own numbers from the same function).

Cell update (eq. 7): at a new macro step the cell becomes D·Q·B; the positions follow affinely,
x ↦ x·(old cell)⁻¹·(new cell), i.e. by the deformation increment; the velocities are peculiar velocities
(the macro motion is carried by the mesh) and are kept as they are.

The DEM's back end of these samples, one per element carried from macro step to macro step, is
msdem/sample/thermal_backend.py.

The neighbour topology is rebuilt at the start of every window (so a window's result depends only on
the `ThermalState` it starts from) and whenever the displacement bound 2·max|Δx| reaches the skin.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from msdem.errors import InputError
from msdem.tersoff.kernel import build_neighbors, det3, efv_core
from msdem.tersoff.params import TersoffParams
from msdem.units import EV_PER_A3_TO_GPA, FORCE_PER_MASS_TO_A_PER_PS2, KB_EV_PER_K, MASS_SI_AMU, PS_PER_FS

MIN_THERMAL_ATOMS = 64
"""Smallest thermal sample (n = 2 cubic cells). An 8-atom (n = 1) periodic cell holds only 4 phonon
wavevectors (Γ and the three X points of the fcc zone): its thermal fluctuations and their stress are
not those of the crystal."""

RECORD_COLUMNS = ("sxx", "syy", "szz", "syz", "sxz", "sxy", "temperature_K", "energy_eV", "uf_x", "uf_y", "uf_z")
"""Columns of a window's record: the instantaneous eq. 9 stress in GPa (Voigt order), the kinetic
temperature, the potential energy and Σ_i (u_i − ū)_α ∂E/∂x_iα (eV) per axis α, u the displacement from
`sites_A` (generalized equipartition: its mean is (N − 1) k_B T)."""

log = logging.getLogger(__name__)

_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_M1 = np.uint64(0xBF58476D1CE4E5B9)
_M2 = np.uint64(0x94D049BB133111EB)
_TWO_M53 = 1.0 / 9007199254740992.0


def uniform_of(key, c):
    """Uniform in [0, 1) number c of stream `key` (uint64): SplitMix64's output function of key + (c + 1)·φ.
    The one body of the stream: jitted here for the CPU (`_uniform`) and as a CUDA device function by
    msdem/sample/cuda_thermal.py."""
    z = key + (c + np.uint64(1)) * _GOLDEN
    z = (z ^ (z >> np.uint64(30))) * _M1
    z = (z ^ (z >> np.uint64(27))) * _M2
    z = z ^ (z >> np.uint64(31))
    return float(z >> np.uint64(11)) * _TWO_M53


_uniform = nb.njit(cache=True, inline="always")(uniform_of)


@nb.njit(cache=True)
def normals(key, counter, out):
    """Fill `out` (N, 3) with standard normals number counter, counter + 1, ... of stream `key` (Box–Muller,
    two uniforms per pair of normals); returns the next counter (uint64)."""
    flat = out.reshape(-1)
    n = flat.shape[0]
    c = np.uint64(counter)
    for k in range(0, n, 2):
        u1 = 1.0 - _uniform(key, c)  # (0, 1]
        u2 = _uniform(key, c + np.uint64(1))
        c += np.uint64(2)
        r = math.sqrt(-2.0 * math.log(u1))
        flat[k] = r * math.cos(2.0 * math.pi * u2)
        if k + 1 < n:
            flat[k + 1] = r * math.sin(2.0 * math.pi * u2)
    return c


@nb.njit(cache=True)
def _remove_mean(a):
    for q in range(3):
        m = 0.0
        for i in range(a.shape[0]):
            m += a[i, q]
        m /= a.shape[0]
        for i in range(a.shape[0]):
            a[i, q] -= m


@nb.njit(cache=True)
def _record(rec, row, pos, vel, sites, forces, virial, energy, vol, mass_amu):
    """One row of the record (RECORD_COLUMNS) at the current full step."""
    n = pos.shape[0]
    vbar = np.zeros(3)
    ubar = np.zeros(3)
    for i in range(n):
        for q in range(3):
            vbar[q] += vel[i, q] / n
            ubar[q] += (pos[i, q] - sites[i, q]) / n
    kin = np.zeros((3, 3))  # Σ m (v − v̄)(v − v̄)ᵀ in eV
    uf = np.zeros(3)
    to_ev = mass_amu / FORCE_PER_MASS_TO_A_PER_PS2
    for i in range(n):
        for a in range(3):
            uf[a] -= (pos[i, a] - sites[i, a] - ubar[a]) * forces[i, a]
            for b in range(3):
                kin[a, b] += to_ev * (vel[i, a] - vbar[a]) * (vel[i, b] - vbar[b])
    voigt_a = (0, 1, 2, 1, 0, 0)
    voigt_b = (0, 1, 2, 2, 2, 1)
    for c in range(6):
        a = voigt_a[c]
        b = voigt_b[c]
        rec[row, c] = (0.5 * (virial[a, b] + virial[b, a]) - kin[a, b]) / vol * EV_PER_A3_TO_GPA
    rec[row, 6] = (kin[0, 0] + kin[1, 1] + kin[2, 2]) / (3.0 * (n - 1) * KB_EV_PER_K)
    rec[row, 7] = energy
    for a in range(3):
        rec[row, 8 + a] = uf[a]


@nb.njit(cache=True)
def _build(pos, cell, rlist, count, nbr_j, nbr_shift, ref_pos):
    largest = build_neighbors(pos, cell, np.ones(3, dtype=np.bool_), rlist, count, nbr_j, nbr_shift)
    for i in range(pos.shape[0]):  # written out: an array-slice assignment costs numba seconds to compile
        for q in range(3):
            ref_pos[i, q] = pos[i, q]
    return largest <= nbr_j.shape[1]


@nb.njit(cache=True)
def baoab_window(pos, vel, cell, sites, p, skin, mass_amu, kt_ev, dt_ps, damping_ps, key, counter, n_steps,
                 record_every, count, nbr_j, nbr_shift, rec):
    """`n_steps` BAOAB steps of one periodic sample in place (pos (N, 3) Å unwrapped, vel (N, 3) Å/ps,
    fixed cell (3, 3) rows = lattice vectors), noise from stream (key, counter); a row of `rec`
    (RECORD_COLUMNS) every `record_every` steps. Returns (next counter, neighbour builds), builds −1 when
    the neighbour arrays (width K) overflowed (the caller enlarges them and reruns from its copy)."""
    n = pos.shape[0]
    k = nbr_j.shape[1]
    rlist = p[10] + p[11] + skin
    ref_pos = np.empty((n, 3))
    if not _build(pos, cell, rlist, count, nbr_j, nbr_shift, ref_pos):
        return np.uint64(counter), -1
    builds = 1
    forces = np.empty((n, 3))
    virial = np.empty((3, 3))
    dv = np.empty((k, 3))
    rr = np.empty(k)
    fcv = np.empty(k)
    dfcv = np.empty(k)
    jv = np.empty(k, dtype=np.int64)
    cache = np.empty((5, k))
    xi = np.empty((n, 3))
    vol = abs(det3(cell))
    acc = FORCE_PER_MASS_TO_A_PER_PS2 / mass_amu  # (eV/Å)/amu -> Å/ps²
    c1 = math.exp(-dt_ps / damping_ps)
    c2 = math.sqrt((1.0 - c1 * c1) * kt_ev * acc)  # Å/ps: sqrt(k_B T / m) in Å/ps
    h = 0.5 * dt_ps
    c = np.uint64(counter)
    energy = efv_core(pos, cell, count, nbr_j, nbr_shift, p, forces, virial, dv, rr, fcv, dfcv, jv, cache)
    row = np.int64(0)  # not the literal 0: _record was compiled for Literal[int](0) and for int64
    for step in range(n_steps):
        for i in range(n):
            for q in range(3):
                vel[i, q] += h * acc * forces[i, q]
                pos[i, q] += h * vel[i, q]
        c = normals(key, c, xi)
        _remove_mean(xi)
        for i in range(n):
            for q in range(3):
                vel[i, q] = c1 * vel[i, q] + c2 * xi[i, q]
                pos[i, q] += h * vel[i, q]
        disp = 0.0
        for i in range(n):
            dd = 0.0
            for q in range(3):
                dd += (pos[i, q] - ref_pos[i, q]) ** 2
            disp = max(disp, dd)
        if 2.0 * math.sqrt(disp) >= skin:
            if not _build(pos, cell, rlist, count, nbr_j, nbr_shift, ref_pos):
                return c, -1
            builds += 1
        energy = efv_core(pos, cell, count, nbr_j, nbr_shift, p, forces, virial, dv, rr, fcv, dfcv, jv, cache)
        for i in range(n):
            for q in range(3):
                vel[i, q] += h * acc * forces[i, q]
        if (step + 1) % record_every == 0:
            _record(rec, row, pos, vel, sites, forces, virial, energy, vol, mass_amu)
            row += 1
    return c, builds



# ---- block averages --------------------------------------------------------------------------------------
def integrated_autocorrelation_time(x) -> float:
    """τ_int = 1/2 + Σ_t ρ(t) of series x (in samples), Sokal's automatic window (t <= 5 τ_int)."""
    x = np.asarray(x, float) - np.mean(x)
    n = len(x)
    if n < 4 or not np.any(x):
        return 0.5
    f = np.fft.rfft(x, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n]
    acf /= acf[0]
    tau = 0.5
    for t in range(1, n):
        tau += acf[t]
        if t >= 5.0 * tau:
            break
    return max(tau, 0.5)


@dataclass(frozen=True)
class BlockAverage:
    """Mean and statistical error of a record's columns from `blocks` block means of `block_length`
    samples each; `tau_int` (samples) the largest integrated autocorrelation time of the columns
    averaged; `blocks_reliable`: every block is at least 10 τ_int long and there are at least 8 blocks."""

    mean: np.ndarray
    error: np.ndarray
    blocks: int
    block_length: int
    tau_int: float
    blocks_reliable: bool


def block_average(series, *, max_blocks: int) -> BlockAverage:
    """Block average of `series` (M, k): blocks of at least 10 τ_int samples (τ_int the largest over the
    columns), at most `max_blocks` of them, at least 2; error = std(block means)/sqrt(blocks)."""
    series = np.asarray(series, float)
    if series.ndim == 1:
        series = series[:, None]
    m = len(series)
    tau = max(integrated_autocorrelation_time(series[:, j]) for j in range(series.shape[1]))
    blocks = int(min(max_blocks, m // max(1, math.ceil(10.0 * tau))))
    blocks = max(blocks, 2)
    length = m // blocks
    if length < 1:
        raise ValueError(f"block_average: {m} samples cannot make {blocks} blocks")
    means = series[: blocks * length].reshape(blocks, length, -1).mean(axis=1)
    return BlockAverage(mean=means.mean(axis=0), error=means.std(axis=0, ddof=1) / math.sqrt(blocks), blocks=blocks,
                        block_length=length, tau_int=float(tau),
                        blocks_reliable=bool(blocks >= 8 and length >= 10.0 * tau))


# ---- the sample --------------------------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class ThermalSettings:
    """One thermal window: temperature_K, time step dt_fs, Langevin damping time damping_fs (1/γ),
    equilibration_steps discarded then production_steps averaged, a record every record_every steps,
    at most max_blocks blocks, neighbour skin_A."""

    temperature_K: float
    dt_fs: float
    damping_fs: float
    equilibration_steps: int
    production_steps: int
    record_every: int
    max_blocks: int
    skin_A: float

    def __post_init__(self):
        if not (self.temperature_K > 0 and math.isfinite(self.temperature_K)):
            raise InputError(f"thermal sample: temperature_K = {self.temperature_K} must be > 0 "
                             "(0 K is the static relaxation of msdem.sample.engine)")
        for name in ("dt_fs", "damping_fs", "skin_A"):
            if not getattr(self, name) > 0:
                raise InputError(f"thermal sample: {name} = {getattr(self, name)} must be > 0")
        if self.production_steps < self.record_every * 2 or self.record_every < 1 or self.equilibration_steps < 0:
            raise InputError(f"thermal sample: production_steps = {self.production_steps} must hold at least 2 "
                             f"records of record_every = {self.record_every} steps; equilibration_steps >= 0")

    def replace(self, **changes) -> "ThermalSettings":
        return dataclasses.replace(self, **changes)


@dataclass
class ThermalState:
    """Everything a resumed thermal sample needs to continue bit for bit: positions (N, 3) Å (unwrapped),
    velocities (N, 3) Å/ps, the cell (3, 3) Å (rows), the lattice sites (N, 3) Å of the same cell, the
    random stream (key, counter: two integers) and the MD steps so far."""

    positions_A: np.ndarray
    velocities_A_ps: np.ndarray
    cell_A: np.ndarray
    sites_A: np.ndarray
    rng_key: int
    rng_counter: int
    steps: int

    def copy(self) -> "ThermalState":
        return ThermalState(self.positions_A.copy(), self.velocities_A_ps.copy(), self.cell_A.copy(),
                            self.sites_A.copy(), int(self.rng_key), int(self.rng_counter), int(self.steps))


@dataclass(frozen=True)
class ThermalAverage:
    """A window's result: the time-averaged eq. 9 stress (3, 3) GPa (tension positive, kinetic term
    included) and its block-averaging error, the mean kinetic temperature (K) and potential energy
    (eV/atom) with their errors, the blocks and their length (steps), τ_int of the stress (fs), the
    neighbour builds and the record (M, RECORD_COLUMNS)."""

    stress_GPa: np.ndarray
    stress_error_GPa: np.ndarray
    temperature_K: float
    temperature_error_K: float
    energy_eV_per_atom: float
    energy_error_eV_per_atom: float
    blocks: int
    block_steps: int
    tau_int_fs: float
    blocks_reliable: bool
    neighbor_builds: int
    record: np.ndarray


def voigt_to_tensor(v) -> np.ndarray:
    """(…, 6) Voigt (xx yy zz yz xz xy) to (…, 3, 3)."""
    v = np.asarray(v, float)
    t = np.empty(v.shape[:-1] + (3, 3))
    for c, (a, b) in enumerate(((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))):
        t[..., a, b] = t[..., b, a] = v[..., c]
    return t


def stream_key(seed: int, sample_id: int) -> int:
    """The 64-bit key of sample `sample_id`'s random stream under `seed` (numpy SeedSequence)."""
    return int(np.random.SeedSequence([int(seed), int(sample_id)]).generate_state(1, np.uint64)[0])


class ThermalSample:
    """One periodic atomic sample at temperature: BAOAB Langevin MD windows and their averaged stress."""

    def __init__(self, params: TersoffParams, state: ThermalState, settings: ThermalSettings):
        n = len(state.positions_A)
        if n < MIN_THERMAL_ATOMS:
            raise InputError(f"thermal sample of {n} atoms refused: at least {MIN_THERMAL_ATOMS} (dem.sample.cells "
                             f">= 2); an 8-atom (cells = 1) periodic cell holds only 4 phonon wavevectors (Γ and the "
                             "three X points), so its thermal fluctuations and their stress are not the crystal's")
        self.params = params
        self.settings = settings
        self.state = state.copy()
        self._p = params.as_array()
        self.mass_amu = MASS_SI_AMU
        self.k = 32

    @classmethod
    def new(cls, params: TersoffParams, frac, cell_A, settings: ThermalSettings, *, seed: int, sample_id: int):
        """A sample at lattice sites frac (N, 3) @ cell_A, Maxwell velocities at settings.temperature_K from its
        own stream (zero total momentum)."""
        frac = np.asarray(frac, float)
        cell_A = np.ascontiguousarray(cell_A, float)
        sites = np.ascontiguousarray(frac @ cell_A)
        vel = np.empty_like(sites)
        key = stream_key(seed, sample_id)
        counter = int(normals(np.uint64(key), np.uint64(0), vel))
        vel -= vel.mean(axis=0)
        vel *= math.sqrt(KB_EV_PER_K * settings.temperature_K * FORCE_PER_MASS_TO_A_PER_PS2 / MASS_SI_AMU)
        state = ThermalState(sites.copy(), vel, cell_A.copy(), sites, key, counter, 0)
        return cls(params, state, settings)

    def deform(self, cell_A) -> None:
        """Eq. 7 at a new macro step: the cell becomes `cell_A` (rows = D·Q·B's columns); positions and sites
        follow affinely (the deformation increment), the peculiar velocities are kept."""
        cell_A = np.ascontiguousarray(cell_A, float)
        inc = np.linalg.solve(self.state.cell_A, cell_A)  # old⁻¹·new
        self.state.positions_A = np.ascontiguousarray(self.state.positions_A @ inc)
        self.state.sites_A = np.ascontiguousarray(self.state.sites_A @ inc)
        self.state.cell_A = cell_A.copy()

    def _window(self, n_steps: int, record_every: int) -> tuple[np.ndarray, int]:
        st = self.state
        s = self.settings
        rows = n_steps // record_every
        while True:
            pos = st.positions_A.copy()
            vel = st.velocities_A_ps.copy()
            n = len(pos)
            count = np.zeros(n, dtype=np.int64)
            nbr_j = np.zeros((n, self.k), dtype=np.int64)
            nbr_shift = np.zeros((n, self.k, 3), dtype=np.int64)
            rec = np.zeros((max(rows, 1), len(RECORD_COLUMNS)))
            counter, builds = baoab_window(pos, vel, st.cell_A, st.sites_A, self._p, s.skin_A, self.mass_amu,
                                           KB_EV_PER_K * s.temperature_K, s.dt_fs * PS_PER_FS,
                                           s.damping_fs * PS_PER_FS, np.uint64(st.rng_key),
                                           np.uint64(st.rng_counter), n_steps, record_every, count, nbr_j,
                                           nbr_shift, rec)
            if builds >= 0:
                break
            self.k *= 2
        st.positions_A, st.velocities_A_ps = pos, vel
        st.rng_counter = int(counter)
        st.steps += n_steps
        return rec[:rows], builds

    def run(self, *, warn: bool = True) -> ThermalAverage:
        """One window: equilibration_steps (discarded), then production_steps averaged (eq. 9); `warn`: log
        a window whose blocks are too few or too short for a reliable error bar (a batch logs them at once)."""
        s = self.settings
        builds = 0
        if s.equilibration_steps:
            _, b = self._window(s.equilibration_steps, s.equilibration_steps)
            builds += b
        rec, b = self._window(s.production_steps, s.record_every)
        return average_window(rec, s, len(self.state.positions_A), builds + b, warn=warn)


def average_window(rec, s: ThermalSettings, n_atoms: int, builds: int, *, warn: bool) -> ThermalAverage:
    """The `ThermalAverage` of a production window's record `rec` (M, RECORD_COLUMNS) under settings `s`."""
    stress = block_average(rec[:, :6], max_blocks=s.max_blocks)
    other = block_average(rec[:, 6:8], max_blocks=s.max_blocks)
    if warn and not stress.blocks_reliable:
        log.warning("thermal sample: %d blocks of %d records for a stress autocorrelation time of %.1f records: "
                    "the error bar is unreliable (want >= 8 blocks of >= 10 tau_int: a longer window)",
                    stress.blocks, stress.block_length, stress.tau_int)
    n = n_atoms
    return ThermalAverage(
        stress_GPa=voigt_to_tensor(stress.mean), stress_error_GPa=voigt_to_tensor(stress.error),
        temperature_K=float(other.mean[0]), temperature_error_K=float(other.error[0]),
        energy_eV_per_atom=float(other.mean[1]) / n, energy_error_eV_per_atom=float(other.error[1]) / n,
        blocks=stress.blocks, block_steps=stress.block_length * s.record_every,
        tau_int_fs=stress.tau_int * s.record_every * s.dt_fs, blocks_reliable=stress.blocks_reliable,
        neighbor_builds=builds, record=rec)
