"""Discrete elements tied at their faces (the paper's steps 1–8).

Per macro step: element deformation D_e from the vertex positions (eq. 5); the element's
stress from its material law (the atomic sample, eq. 6–10, or a linear law as a test double);
face forces f = S·n shared equally among the face's three vertices (eq. 11); velocity Verlet for
the vertices (eq. 4) with lumped masses (a quarter of each element's mass per vertex).

Sign: with n the outward area normal of a face, the element pushes its vertex k of that face
with −S·n/3 (a stretched element, S > 0, pulls its vertices inward). Summing the three faces that
meet at a vertex gives +S·n_opp/3, n_opp the outward normal of the face opposite it; this is
what `forces` uses. Units: SI (m, s, kg, N, Pa).

Distributed runs (`comm` from msdem.dem.parallel): the element arrays (D, stress, the law's
samples) cover this rank's own elements only; vertex forces and the global sums are reduced
over the ranks, and every rank advances all vertices identically.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from msdem.dem.law import MaterialLaw
from msdem.dem.mesh import TetMesh, tet_volumes

# vertex a of a tetrahedron and the other three (the face opposite a)
_OPP = np.array([[1, 2, 3], [0, 3, 2], [0, 1, 3], [0, 2, 1]])


class DivergenceError(RuntimeError):
    """The macro dynamics blew up (non-finite values or unbounded energy growth)."""


class LinearElasticLaw:
    """Test double for the atomic sample (a `MaterialLaw`): σ = C:ε, ε = sym(D) − I (small strain),
    energy ½ε:C:ε. C (3, 3, 3, 3) Pa for every element, or (E, 3, 3, 3, 3) one per element."""

    def __init__(self, stiffness_pa, density_kg_m3: float):
        self.c = np.asarray(stiffness_pa, float)
        self.density_kg_m3 = float(density_kg_m3)
        self.n_elements = None if self.c.ndim == 4 else len(self.c)

    @classmethod
    def isotropic(cls, young_pa: float, poisson: float, density_kg_m3: float) -> "LinearElasticLaw":
        lam = young_pa * poisson / ((1 + poisson) * (1 - 2 * poisson))
        mu = young_pa / (2 * (1 + poisson))
        d = np.eye(3)
        c = lam * np.einsum("ij,kl->ijkl", d, d) + mu * (np.einsum("ik,jl->ijkl", d, d) + np.einsum("il,jk->ijkl", d, d))
        return cls(c, density_kg_m3)

    def stress(self, deformation, active=None) -> np.ndarray:
        eps = 0.5 * (deformation + np.transpose(deformation, (0, 2, 1))) - np.eye(3)
        if self.c.ndim == 4:
            return np.einsum("ijkl,ekl->eij", self.c, eps)
        return np.einsum("eijkl,ekl->eij", self.c, eps)

    def energy_density(self, deformation) -> np.ndarray:
        eps = 0.5 * (deformation + np.transpose(deformation, (0, 2, 1))) - np.eye(3)
        return 0.5 * np.einsum("eij,eij->e", self.stress(deformation), eps)

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass

    def max_wave_speed(self) -> float:
        return max_wave_speed(self.c if self.c.ndim == 4 else self.c.max(axis=0), self.density_kg_m3)


def max_wave_speed(c, density_kg_m3: float, n_dirs: int = 400, seed: int = 0) -> float:
    """Largest eigenvalue of the acoustic tensor C_ijkl n_j n_l / ρ over directions, square-rooted."""
    rng = np.random.default_rng(seed)
    dirs = rng.normal(size=(n_dirs, 3))
    dirs = np.concatenate([dirs / np.linalg.norm(dirs, axis=1, keepdims=True), np.eye(3),
                           np.array([[1, 1, 1], [1, 1, 0], [1, 0, 1], [0, 1, 1]]) / np.sqrt([[3], [2], [2], [2]])])
    gamma = np.einsum("ijkl,nj,nl->nik", c, dirs, dirs)
    return float(np.sqrt(np.max(np.linalg.eigvalsh(gamma)) / density_kg_m3))


@dataclass
class DEMState:
    nodes: np.ndarray  # (N, 3) m
    velocities: np.ndarray  # (N, 3) m/s
    period: np.ndarray  # (3,) m
    time_s: float = 0.0
    step: int = 0
    forces: np.ndarray | None = None  # (N, 3) N
    stress: np.ndarray | None = None  # (E_own, 3, 3) Pa
    deformation: np.ndarray | None = None  # (E_own, 3, 3) deformation gradients of the last evaluation


class DEM:
    """Vertex dynamics of a tetrahedral mesh with a per-element material law."""

    def __init__(self, mesh: TetMesh, law: MaterialLaw, dt_safety: float = 0.5, check_cfl: bool = True,
                 energy_limit_J: float | None = None, comm=None):
        from msdem.dem.parallel import SerialComm

        if not 0 < dt_safety < (1 if check_cfl else 10):
            raise ValueError(f"dt_safety = {dt_safety} must lie in (0, 1): a fraction of the CFL limit")
        self.energy_limit_J = energy_limit_J  # DivergenceError when kinetic + strain energy exceeds it
        self.mesh = mesh
        self.law = law
        self.comm = comm or SerialComm()
        if self.comm.size > mesh.n_elements:
            raise ValueError(f"{self.comm.size} MPI ranks for {mesh.n_elements} elements: every rank needs one")
        self.owned = self.comm.owned(mesh.n_elements)  # this rank's element indices (all of them when serial)
        n_law = law.n_elements
        if n_law is not None and n_law != len(self.owned):
            raise ValueError(f"rank {self.comm.rank}: the material law has {n_law} samples for "
                             f"{len(self.owned)} own elements")
        self._tets = mesh.tets[self.owned]
        self._shifts = mesh.shifts[self.owned]
        ref = mesh.vertex_positions()
        edges = np.transpose(ref[:, 1:] - ref[:, :1], (0, 2, 1))  # columns r_i* − r_0*
        self.volume0_all = np.linalg.det(edges) / 6.0
        self.ref_edges_inv = np.linalg.inv(edges[self.owned])
        self.volume0 = self.volume0_all[self.owned]
        self.density = law.density_kg_m3
        mass = np.zeros(len(mesh.nodes))  # lumped masses of all vertices (every rank holds them all)
        np.add.at(mass, mesh.tets.ravel(), np.repeat(self.density * self.volume0_all / 4.0, 4))
        self.mass = mass
        self.dt_cfl = self.critical_time_step()
        self.dt = dt_safety * self.dt_cfl

    def critical_time_step(self) -> float:
        """CFL estimate: the smallest element altitude over the largest wave speed."""
        v = self.mesh.vertex_positions()
        a = v[:, _OPP[:, 1]] - v[:, _OPP[:, 0]]
        b = v[:, _OPP[:, 2]] - v[:, _OPP[:, 0]]
        areas = 0.5 * np.linalg.norm(np.cross(a, b), axis=-1)
        altitude = 3.0 * self.volume0_all / areas.max(axis=1)
        return float(altitude.min() / self.law.max_wave_speed())

    def _vertices(self, nodes, period) -> np.ndarray:
        """(E_own, 4, 3) vertex positions of this rank's elements."""
        return nodes[self._tets] + self._shifts * period

    def deformation(self, nodes, period) -> np.ndarray:
        """eq. 5: D_e = [r1−r0 | r2−r0 | r3−r0] · [r1*−r0* | r2*−r0* | r3*−r0*]⁻¹ (own elements)."""
        v = self._vertices(nodes, period)
        edges = np.transpose(v[:, 1:] - v[:, :1], (0, 2, 1))
        return edges @ self.ref_edges_inv

    def forces(self, nodes, period, stress) -> np.ndarray:
        """eq. 11: vertex forces S·n_opp/3 (n_opp the outward area normal opposite the vertex),
        summed over the own elements and then over the ranks; stress: (E_own, 3, 3)."""
        v = self._vertices(nodes, period)
        p0, p1, p2 = v[:, _OPP[:, 0]], v[:, _OPP[:, 1]], v[:, _OPP[:, 2]]
        n = 0.5 * np.cross(p1 - p0, p2 - p0)  # (E, 4, 3), oriented away from the vertex
        f = np.einsum("eij,eaj->eai", stress, n) / 3.0
        out = np.zeros_like(nodes)
        for k in range(3):
            out[:, k] = np.bincount(self._tets.ravel(), weights=f[:, :, k].ravel(), minlength=len(nodes))
        return self.comm.sum(out)

    def evaluate(self, state: DEMState, active=None) -> None:
        d = self.deformation(state.nodes, state.period)
        det = np.linalg.det(d)
        e = self._first_bad_element(~(det > 0))
        if e is not None:  # every rank stops here, naming the same element
            raise DivergenceError(f"step {state.step}: element {e} is inverted or collapsed; "
                                  f"time step {self.dt:.3g} s, CFL estimate {self.dt_cfl:.3g} s")
        state.stress = self.law.stress(d, active)
        state.forces = self.forces(state.nodes, state.period, state.stress)
        state.deformation = d

    def initial_state(self) -> DEMState:
        s = DEMState(self.mesh.nodes.copy(), np.zeros_like(self.mesh.nodes), self.mesh.period.copy())
        self.evaluate(s)
        return s

    def kinetic_energy(self, state: DEMState) -> float:
        return 0.5 * float(np.sum(self.mass[:, None] * state.velocities**2))

    def strain_energy(self, state: DEMState) -> float:
        local = np.sum(self.law.energy_density(state.deformation) * self.volume0)
        return float(self.comm.sum(np.array([local]))[0])

    def volume(self, state: DEMState) -> float:
        return float(np.sum(self.mesh.volumes(state.nodes, state.period)))

    def mean_stress(self, state: DEMState) -> np.ndarray:
        """Volume-averaged stress over all elements (a sum over the ranks)."""
        vol = tet_volumes(self._vertices(state.nodes, state.period))
        parts = self.comm.sum(np.concatenate([np.einsum("e,eij->ij", vol, state.stress).ravel(), [vol.sum()]]))
        return parts[:9].reshape(3, 3) / parts[9]

    def verlet_step(self, state: DEMState, fixed=None, prescribed=None, damping: float = 0.0,
                    period_rate=None, active=None) -> None:
        """eq. 4. fixed: node mask (v = 0); prescribed: (node mask, velocity (3,)) imposed;
        damping: fraction of the velocity removed per step; period_rate: d(period)/dt (m/s)."""
        dt = self.dt
        acc = state.forces / self.mass[:, None]
        v_half = state.velocities + 0.5 * dt * acc
        if prescribed is not None:
            mask, vel = prescribed
            v_half[mask] = vel
        if fixed is not None:
            v_half[fixed] = 0.0
        state.nodes = state.nodes + dt * v_half
        if period_rate is not None:
            state.period = state.period + dt * np.asarray(period_rate)
        self.evaluate(state, active)
        v = v_half + 0.5 * dt * state.forces / self.mass[:, None]
        if prescribed is not None:
            v[prescribed[0]] = prescribed[1]
        if fixed is not None:
            v[fixed] = 0.0
        if damping:
            v *= 1.0 - damping
        state.velocities = v
        state.time_s += dt
        state.step += 1
        self._check(state)
        if self.comm.size > 1 and state.step % self.CONSISTENCY_EVERY == 0:
            self._check_ranks_agree(state)

    CONSISTENCY_EVERY = 100  # macro steps between checks that all ranks hold the same vertices

    def _check_ranks_agree(self, state: DEMState) -> None:
        """Every rank advances all vertices from the same summed forces; if an MPI library ever gave
        the ranks different sums their histories would part silently: compare a digest."""
        import hashlib

        digest = hashlib.sha1(state.nodes.tobytes() + state.velocities.tobytes()).hexdigest()
        if not self.comm.agree(digest):
            raise DivergenceError(f"step {state.step}: the MPI ranks hold different vertex states "
                                  "(the force Allreduce did not give every rank the same sums)")

    def _first_bad_element(self, bad_own) -> int | None:
        """The lowest global index among the flagged own elements of all ranks (a reduction: every
        rank gets the same answer), None when no rank flags one."""
        bad = np.flatnonzero(bad_own)
        first = self.comm.min(int(self.owned[bad[0]]) if bad.size else self.mesh.n_elements)
        return first if first < self.mesh.n_elements else None

    def _check(self, state: DEMState) -> None:
        """Stop with a diagnostic naming the element or node and the step, never silent NaNs."""
        e = self._first_bad_element(~np.all(np.isfinite(state.stress), axis=(1, 2)))
        if e is not None:  # every rank raises, naming the same (global) element
            raise DivergenceError(f"step {state.step}: element {e} has a non-finite stress "
                                  f"(time step {self.dt:.3g} s, CFL estimate {self.dt_cfl:.3g} s)")
        if not np.all(np.isfinite(state.velocities)):
            i = int(np.flatnonzero(~np.all(np.isfinite(state.velocities), axis=1))[0])
            raise DivergenceError(f"step {state.step}: node {i} has a non-finite velocity "
                                  f"(time step {self.dt:.3g} s, CFL estimate {self.dt_cfl:.3g} s)")
        if self.energy_limit_J is not None:
            total = self.kinetic_energy(state) + self.strain_energy(state)
            if total > self.energy_limit_J:
                i = int(np.argmax(np.sum(state.velocities**2, axis=1)))
                raise DivergenceError(
                    f"step {state.step}: energy {total:.3g} J exceeds the limit {self.energy_limit_J:.3g} J "
                    f"(fastest node {i}); the time step {self.dt:.3g} s is {self.dt / self.dt_cfl:.2f} x the CFL "
                    "estimate: energy growth means an unstable step")
