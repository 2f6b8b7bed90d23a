"""Nonlinear elasticity of diamond crystals for a Tersoff set: third-order constants, B′, uniaxial strain.

Exact path, on the 2-atom primitive cell in JAX (the same energy as `msdem.properties`, eq. 12):
W(η, u) is the energy per reference volume at Lagrangian strain η (Voigt, engineering shears:
η = [[v1, v6/2, v5/2], [v6/2, v2, v4/2], [v5/2, v4/2, v3]], F the upper-triangular factor of
I + 2η) with the second sublattice shifted by u (reference Cartesian Å). The relaxed energy is
W(η) = min_u W(η, u). At the zero-stress reference (η = 0, u = 0: ∂W/∂η = ∂W/∂u = 0) its
derivatives up to third order are those of W along the first-order relaxation path u = Γ·η,
Γ = −W_uu⁻¹ W_uη (the terms in d²u/dη² multiply ∂W/∂u or W_uη + W_uu Γ, both zero), so
    C_ij  = ∂²W(v, Γ v)/∂v_i ∂v_j,      C_ijk = ∂³W(v, Γ v)/∂v_i ∂v_j ∂v_k   (Brugger, relaxed),
exact to rounding (forward-mode AD, no differences). With Γ = 0 they are the unrelaxed constants.
B′ = dB/dP at P = 0 comes from the equation of state E(V) of the cubic crystal,
B′ = −1 − V E‴/E″, and equals −(C111 + 6 C112 + 2 C123)/(9B) (a test checks the identity).
β₁₀₀ = −(3 C11 + C111)/C11 is the nonlinearity of a [100] longitudinal wave: positive where
compressive waves steepen into shocks.

Uniaxial strain along a unit vector n: F = I + ε n⊗n in the cube frame, the sublattice shift
relaxed (Newton on the exact Hessian in u), σ_nn the normal Cauchy stress (tension positive), which
for uniaxial strain equals the first Piola–Kirchhoff P_nn (the stress of ρ0 ü = ∂P/∂X).

The LAMMPS reference (`msdem.lammps_runner`, tests/properties/test_nonlinear.py) differentiates relaxed
second Piola–Kirchhoff stresses of an 8-atom cell numerically.
"""

from __future__ import annotations

import functools

import numpy as np

from msdem.crystal import PRIM_CELL, PRIM_SITES
from msdem.tersoff.params import TersoffParams
from msdem.units import EV_PER_A3_TO_GPA

#: the six independent third-order constants of a cubic crystal, as Voigt index triples (1-based)
TOEC_KEYS = {"C111": (1, 1, 1), "C112": (1, 1, 2), "C123": (1, 2, 3), "C144": (1, 4, 4), "C155": (1, 5, 5),
             "C456": (4, 5, 6)}
#: the uniaxial-strain directions of the nonlinear references (cube frame, normalized where used)
DIRECTIONS = {"100": (1.0, 0.0, 0.0), "110": (1.0, 1.0, 0.0), "111": (1.0, 1.0, 1.0)}
#: the strain range the topology of `PrimitiveCellModel` stays exact for (|ε| and |v_i| up to this)
MAX_STRAIN = 0.15


def strain_tensor(v, xp=np):
    """Symmetric Lagrangian strain (3, 3) of the Voigt vector v (v4..v6 engineering shears)."""
    return xp.array([[v[0], 0.5 * v[5], 0.5 * v[4]], [0.5 * v[5], v[1], 0.5 * v[3]],
                     [0.5 * v[4], 0.5 * v[3], v[2]]])


def stretch_of_strain(eta, xp=np):
    """Upper-triangular F with FᵀF = I + 2η (a Cholesky factor written out: smooth at η = 0 to every order)."""
    c = xp.eye(3) + 2.0 * eta
    f11 = xp.sqrt(c[0, 0])
    f12 = c[0, 1] / f11
    f13 = c[0, 2] / f11
    f22 = xp.sqrt(c[1, 1] - f12 * f12)
    f23 = (c[1, 2] - f12 * f13) / f22
    f33 = xp.sqrt(c[2, 2] - f13 * f13 - f23 * f23)
    z = 0.0 * f11
    return xp.array([[f11, f12, f13], [z, f22, f23], [z, z, f33]])


def cell_energy_eV(p, a0_A, topology, f, u):
    """Energy (eV) of the 2-atom cell of lattice constant a0 deformed by F (3, 3), the second site shifted
    by u (reference Å); p the 14 LAMMPS-order numbers, topology (nbr_j, shift, mask) of `cell_topology`."""
    import jax.numpy as jnp

    from msdem.tersoff.jax_energy import tersoff_energy

    sites = a0_A * jnp.asarray(PRIM_SITES)
    sites = sites.at[1].add(u)
    cell = (a0_A * jnp.asarray(PRIM_CELL)) @ f.T
    nbr_j, shift, mask = topology
    return tersoff_energy(p, sites @ f.T, cell, nbr_j, shift, mask)


def density_eV_A3(p, a0_A, topology, v, u):
    """W(η(v), u): energy per reference volume (eV/Å³) at the Voigt Lagrangian strain v."""
    import jax.numpy as jnp

    f = stretch_of_strain(strain_tensor(v, jnp), jnp)
    return cell_energy_eV(p, a0_A, topology, f, u) / (a0_A**3 / 4.0)


class PrimitiveCellModel:
    """One Tersoff set's 2-atom diamond cell at its zero-stress a0, with a neighbour topology exact for
    strains up to MAX_STRAIN: the arguments of `cell_energy_eV` and `density_eV_A3`."""

    def __init__(self, params: TersoffParams, a0_A: float):
        import jax.numpy as jnp

        from msdem.tersoff.jax_energy import padded_topology  # (enables JAX float64 first)
        from msdem.tersoff.kernel import NeighborList

        self.a0_A = float(a0_A)
        self.volume_A3 = self.a0_A**3 / 4.0
        nl = NeighborList(params.cutoff / (1.0 - MAX_STRAIN), skin_A=0.0)
        nl.update(self.a0_A * PRIM_SITES, self.a0_A * PRIM_CELL, (True, True, True))
        self.topology = tuple(jnp.asarray(x) for x in padded_topology(nl))
        self.p = jnp.asarray(params.as_array())

    @property
    def args(self) -> tuple:
        """(p, a0_A, topology): the leading arguments of the pure energy functions."""
        return self.p, self.a0_A, self.topology


@functools.lru_cache(maxsize=8)
def _model(params: TersoffParams) -> PrimitiveCellModel:
    from msdem.properties import equilibrium_lattice_constant

    return PrimitiveCellModel(params, equilibrium_lattice_constant(params))


def cubic_third_order_voigt(c111, c112, c123, c144, c155, c456) -> np.ndarray:
    """(6, 6, 6) Voigt array C_ijk of a cubic crystal in its cube axes from its six constants."""
    c3 = np.zeros((6, 6, 6))

    def put(value, *triples):
        for t in triples:
            for i, j, k in {(t[0], t[1], t[2]), (t[0], t[2], t[1]), (t[1], t[0], t[2]), (t[1], t[2], t[0]),
                            (t[2], t[0], t[1]), (t[2], t[1], t[0])}:
                c3[i - 1, j - 1, k - 1] = value

    put(c111, (1, 1, 1), (2, 2, 2), (3, 3, 3))
    put(c112, (1, 1, 2), (1, 1, 3), (2, 2, 1), (2, 2, 3), (3, 3, 1), (3, 3, 2))
    put(c123, (1, 2, 3))
    put(c144, (1, 4, 4), (2, 5, 5), (3, 6, 6))
    put(c155, (1, 5, 5), (1, 6, 6), (2, 4, 4), (2, 6, 6), (3, 4, 4), (3, 5, 5))
    put(c456, (4, 5, 6))
    return c3


@functools.lru_cache(maxsize=1)
def _derivatives():
    """Jitted directional derivatives of W along the relaxation path u = Γ v (second and third) and of
    W(η, u) in the 9 variables (v, u) (second): compiled once per topology width."""
    import jax

    def jvp(fn, x, a):
        return jax.jvp(fn, (x,), (a,))[1]

    def path(args, gamma, v):
        return density_eV_A3(*args, v, gamma @ v)

    def d2_path(args, gamma, a, b):
        return jvp(lambda y: jvp(lambda x: path(args, gamma, x), y, a), 0.0 * a, b)

    def d3_path(args, gamma, a, b, c):
        return jvp(lambda z: jvp(lambda y: jvp(lambda x: path(args, gamma, x), y, a), z, b), 0.0 * a, c)

    def d2_full(args, a, b):
        w = lambda x: density_eV_A3(*args, x[:6], x[6:])  # noqa: E731
        return jvp(lambda y: jvp(w, y, a), 0.0 * a, b)

    return jax.jit(d2_path), jax.jit(d3_path), jax.jit(d2_full)


def elastic_constants(params: TersoffParams, *, relaxed: bool) -> dict:
    """Second- and third-order elastic constants (GPa) at the zero-stress a0, exact (forward-mode AD).

    Returns {"a0": Å, C11, C12, C44, the six keys of TOEC_KEYS, "C2": (6, 6) and "C3": (6, 6, 6) Voigt
    arrays (cubic symmetry)}; `relaxed` minimizes over the sublattice shift (the physical constants)."""
    import jax.numpy as jnp

    model = _model(params)
    d2_path, d3_path, d2_full = _derivatives()
    eye9 = jnp.eye(9)
    if relaxed:  # Γ = −W_uu⁻¹ W_uη from the 9 × 9 Hessian at the reference
        h = np.array([[float(d2_full(model.args, eye9[i], eye9[j])) for j in range(9)] for i in range(9)])
        gamma = -np.linalg.solve(h[6:, 6:], h[6:, :6])
    else:
        gamma = np.zeros((3, 6))
    g = jnp.asarray(gamma)
    e6 = jnp.eye(6)
    second = lambda i, j: float(d2_path(model.args, g, e6[i], e6[j])) * EV_PER_A3_TO_GPA  # noqa: E731
    out = {"a0": model.a0_A, "C11": second(0, 0), "C12": second(0, 1), "C44": second(3, 3)}
    for key, (i, j, k) in TOEC_KEYS.items():
        out[key] = float(d3_path(model.args, g, e6[i - 1], e6[j - 1], e6[k - 1])) * EV_PER_A3_TO_GPA
    c2 = np.zeros((6, 6))
    c2[:3, :3] = out["C12"]
    c2[[0, 1, 2], [0, 1, 2]] = out["C11"]
    c2[[3, 4, 5], [3, 4, 5]] = out["C44"]
    out["C2"] = c2
    out["C3"] = cubic_third_order_voigt(*(out[k] for k in TOEC_KEYS))
    return out


# -- fast path: differences of the exact numba stress (the fit's held-out score; no JAX compile) --------

class _PrimitiveCellEngine:
    """The numba energy, forces and virial of the 2-atom cell near its reference (|strain| well below
    the 0.3 Å skin's reach): one neighbour list, built at the reference with a skin, serves every state."""

    def __init__(self, params: TersoffParams, a0_A: float, skin_A: float = 0.3):
        from msdem.tersoff.kernel import NeighborList

        self._p = params.as_array()
        self.nl = NeighborList(params.cutoff, skin_A)
        self.nl.update(a0_A * PRIM_SITES, a0_A * PRIM_CELL, (True, True, True))

    def compute(self, positions, cell):
        from msdem.tersoff.kernel import energy_forces_virial

        pos = np.ascontiguousarray(positions, dtype=float)
        forces, virial = np.empty_like(pos), np.empty((3, 3))
        nl = self.nl
        e = energy_forces_virial(pos, np.ascontiguousarray(cell, dtype=float), nl.count, nl.nbr_j, nl.nbr_shift,
                                 self._p, forces, virial)
        return e, forces, virial


def _strain_state(engine, a0_A: float, v, u) -> tuple[np.ndarray, np.ndarray]:
    """(∂W/∂v (6,), ∂W/∂u (3,)) of the 2-atom cell at Voigt strain v, second site shifted by u (reference
    Å), W the energy per reference volume (eV/Å³): the second Piola–Kirchhoff stress S = F⁻¹ τ F⁻ᵀ / V0
    (τ the numba virial) in Voigt order, and Fᵀ ∂E/∂x₂ / V0."""
    f = stretch_of_strain(strain_tensor(np.asarray(v, float)))
    sites = a0_A * PRIM_SITES.copy()
    sites[1] += u
    _, forces, virial = engine.compute(sites @ f.T, (a0_A * PRIM_CELL) @ f.T)
    v0 = a0_A**3 / 4.0
    finv = np.linalg.inv(f)
    s = finv @ virial @ finv.T / v0
    return (np.array([s[0, 0], s[1, 1], s[2, 2], s[1, 2], s[0, 2], s[0, 1]]), -(f.T @ forces[1]) / v0)


def relaxation_path(engine, a0_A: float, shift_step_A: float = 1e-5) -> np.ndarray:
    """Γ (3, 6) of the first-order relaxation u = Γ v, −W_uu⁻¹ W_uv, by central differences of the
    exact ∂W/∂u (step `shift_step_A` Å in u, the same number in strain)."""
    h = shift_step_A
    w_uu = np.empty((3, 3))
    w_uv = np.empty((3, 6))
    zero6, zero3 = np.zeros(6), np.zeros(3)
    for k in range(3):
        du = h * np.eye(3)[k]
        w_uu[:, k] = (_strain_state(engine, a0_A, zero6, du)[1] - _strain_state(engine, a0_A, zero6, -du)[1]) / (2 * h)
    for j in range(6):
        dv = h * np.eye(6)[j]
        w_uv[:, j] = (_strain_state(engine, a0_A, dv, zero3)[1] - _strain_state(engine, a0_A, -dv, zero3)[1]) / (2 * h)
    return -np.linalg.solve(0.5 * (w_uu + w_uu.T), w_uv)


_FAST_KEYS = ("C11", "C12", "C44", "C111", "C112", "C123", "C144", "C155", "C456")


def elastic_constants_fast(params: TersoffParams, a0_A: float, *, strain_step: float = 2e-4,
                           relaxed: bool = True, shift_step_A: float = 1e-5) -> dict:
    """C11, C12, C44 and the six relaxed third-order constants (GPa) of the set at lattice constant a0_A
    (its zero-stress one: on the exact-fit family, the target a*), by central differences of the exact
    numba stress along the relaxation path: g(v) = dW(v, Γ v)/dv = S + Γᵀ ∂W/∂u, C_ij = ∂g_i/∂v_j and
    C_ijk = ∂²g_i/∂v_j∂v_k (the same constants as `elastic_constants(relaxed=True)`, which the tests
    hold this to; `relaxed=False`: Γ = 0, the unrelaxed constants). Γ (3, 6) = −W_uu⁻¹ W_uv of the
    first-order relaxation u = Γ v, by central differences of the exact ∂W/∂u (step `shift_step_A` Å in
    u, the same number in strain). W is the energy per reference volume of the 2-atom cell, S = F⁻¹ τ F⁻ᵀ
    / V0 its second Piola–Kirchhoff stress (τ the numba virial), ∂W/∂u = Fᵀ ∂E/∂x₂ / V0. B′ = −(C111 +
    6 C112 + 2 C123)/(9B) (zero pressure) and β₁₀₀ with them. The step's truncation error is O(h²):
    2e-4 GPa at the default 2e-4 on the paper's set (measured against the exact path). 33 stress
    evaluations of a 2-atom cell on one neighbour list (built at the reference with a 0.3 Å skin, which
    |strain| ≤ 1e-3 stays well inside), all in one compiled call."""
    from msdem.tersoff.kernel import NeighborList

    sites, cell = a0_A * PRIM_SITES, a0_A * PRIM_CELL
    nl = NeighborList(params.cutoff, 0.3)
    nl.update(sites, cell, (True, True, True))
    from msdem.nonlinear_kernels import constants

    c = constants(params.as_array(), float(a0_A), np.ascontiguousarray(sites, float),
                         np.ascontiguousarray(cell, float), nl.count, nl.nbr_j, nl.nbr_shift, float(strain_step),
                         float(shift_step_A), bool(relaxed))
    out = {k: float(x) * EV_PER_A3_TO_GPA for k, x in zip(_FAST_KEYS, c)}
    bulk = (out["C11"] + 2.0 * out["C12"]) / 3.0
    out["B_prime"] = -(out["C111"] + 6.0 * out["C112"] + 2.0 * out["C123"]) / (9.0 * bulk)
    out["beta_100"] = beta_100(out["C11"], out["C111"])
    return out


def uniaxial_strain_stress_fast(params: TersoffParams, a0_A: float, direction, strains, *,
                                fmax_eV_A: float = 1e-9, shift_step_A: float = 1e-5) -> np.ndarray:
    """σ_nn (GPa, tension positive) under uniaxial strain F = I + ε n⊗n about the cubic crystal of lattice
    constant a0_A (its zero-stress one: on the exact-fit family, the target a*), the sublattice shift
    relaxed: `uniaxial_strain_stress` on the numba kernel (Newton on the exact ∂E/∂u, its Hessian by
    central differences of step `shift_step_A` Å), all strains in one compiled call, for the fit's
    held-out score. The neighbour list is built at the reference with a skin of max|ε| (R + D) + 0.3 Å,
    which no pair inside the cutoff at any of the strains can lie beyond."""
    from msdem.nonlinear_kernels import uniaxial_curve
    from msdem.tersoff.kernel import NeighborList

    eps = np.ascontiguousarray(np.asarray(strains, float).ravel())
    if eps.size and np.max(np.abs(eps)) > MAX_STRAIN:
        raise ValueError(f"uniaxial strain {eps[np.argmax(np.abs(eps))]} is beyond the range ±{MAX_STRAIN}")
    n = np.asarray(direction, float)
    n = np.ascontiguousarray(n / np.linalg.norm(n))
    sites, cell = a0_A * PRIM_SITES, a0_A * PRIM_CELL
    reach = float(np.max(np.abs(eps), initial=0.0))
    nl = NeighborList(params.cutoff, reach / (1.0 - reach) * params.cutoff + 0.3)
    nl.update(sites, cell, (True, True, True))
    out = np.empty(eps.size)
    worst = uniaxial_curve(params.as_array(), float(a0_A), np.ascontiguousarray(sites, float),
                           np.ascontiguousarray(cell, float), nl.count, nl.nbr_j, nl.nbr_shift, n, eps,
                           float(shift_step_A), float(fmax_eV_A), 50, out)
    if worst >= fmax_eV_A:
        raise RuntimeError(f"uniaxial strain along {direction}: the sublattice did not relax below {fmax_eV_A} eV/Å "
                           f"in 50 Newton steps (force {worst:.3g} eV/Å)")
    return out * EV_PER_A3_TO_GPA


@functools.lru_cache(maxsize=8)
def _relaxation_path_of(params: TersoffParams, a0_A: float) -> np.ndarray:
    """Γ (3, 6) of `relaxation_path` for one set and lattice constant (cached: a law asks for it every round)."""
    return np.ascontiguousarray(relaxation_path(_PrimitiveCellEngine(params, a0_A), a0_A))


@functools.lru_cache(maxsize=32)
def _primitive_neighbors(params: TersoffParams, a0_A: float, skin_A: float):
    """The 2-atom primitive cell (sites, cell, count, nbr_j, nbr_shift) of lattice constant a0_A with its
    neighbour list at the reference, skin `skin_A` (cached: the shared coupling asks for it every round)."""
    from msdem.tersoff.kernel import NeighborList

    sites, cell = a0_A * PRIM_SITES, a0_A * PRIM_CELL
    nl = NeighborList(params.cutoff, skin_A)
    nl.update(sites, cell, (True, True, True))
    return (np.ascontiguousarray(sites, float), np.ascontiguousarray(cell, float), nl.count.copy(), nl.nbr_j.copy(),
            nl.nbr_shift.copy())


TANGENT_SKIN_STEP_A = 0.25
"""The primitive-cell tangent's neighbour-list skin is rounded up to a multiple of this (a few cached lists)."""


def relaxed_tangent_mandel(params: TersoffParams, a0_A: float, strains_mandel, *, strain_step: float = 1e-5,
                           shift_step_A: float = 1e-5, fmax_eV_A: float = 1e-10, tangent: bool = True,
                           shift: bool = False, evals: bool = False):
    """(K (k, 6, 6) in Pa, S (k, 6) in Pa), Mandel: the relaxed tangent dS/dE and the relaxed second
    Piola–Kirchhoff stress of the diamond crystal at each Green–Lagrange strain E (Mandel 6-vectors, the
    cube frame of the crystal of lattice constant a0_A), on the 2-atom primitive cell: the sublattice shift
    relaxed by quasi-Newton (BFGS) steps from the first-order path, then K = W_EE − W_Eu W_uu⁻¹ W_uE (central
    differences of the exact numba ∂W/∂E and ∂W/∂u: 18 cell evaluations). On the homogeneous (Cauchy–Born)
    branch this is the tangent of any n-cell sample relaxed at that strain: the exact tangents of the shared
    coupling's stored states (msdem.dem.coupling). The neighbour list is built at the reference with a skin
    that covers the largest stretch (cached). With `shift` also the relaxed sublattice shift u (k, 3), Å in the
    reference cube frame (the second site of PRIM_SITES at a0·PRIM_SITES[1] + u before the deformation);
    `tangent=False` skips K (returned as None); with `evals` last the cell evaluations (k,) each strain used."""
    from msdem.elasticity import from_mandel as from_mandel_strain
    from msdem.nonlinear_kernels import relaxed_tangents

    x = np.atleast_2d(np.asarray(strains_mandel, float))
    r2 = np.sqrt(2.0)
    voigt = np.ascontiguousarray(np.column_stack([x[:, :3], r2 * x[:, 3:]]))  # engineering shears 2E_ij
    lam = np.linalg.eigvalsh(np.eye(3) + 2.0 * from_mandel_strain(x)) if len(x) else np.ones((1, 3))
    stretch_min = float(np.sqrt(np.min(lam)))
    if stretch_min <= 0.5:
        raise ValueError(f"strain too large for the primitive-cell tangent (smallest stretch {stretch_min:.3g})")
    need = params.cutoff * (1.0 / stretch_min - 1.0) + 0.3
    skin = TANGENT_SKIN_STEP_A * np.ceil(need / TANGENT_SKIN_STEP_A)
    sites, cell, count, nbr_j, nbr_shift = _primitive_neighbors(params, float(a0_A), float(skin))
    k = len(voigt)
    kv, sv, uv, force = np.empty((k, 6, 6)), np.empty((k, 6)), np.empty((k, 3)), np.empty(k)
    n_evals = np.empty(k, dtype=np.int64)
    gamma = _relaxation_path_of(params, float(a0_A))  # the relaxation's start u = Γ v
    relaxed_tangents(params.as_array(), float(a0_A), sites, cell, count, nbr_j, nbr_shift, voigt, gamma,
                     float(strain_step), float(shift_step_A), float(fmax_eV_A), 200, bool(tangent), kv, sv, uv, force,
                     n_evals)
    if np.any(force >= fmax_eV_A):
        raise RuntimeError(f"primitive-cell tangent: the sublattice did not relax below {fmax_eV_A} eV/Å "
                           f"(force {np.max(force):.3g} eV/Å)")
    ds = np.array([1.0, 1.0, 1.0, r2, r2, r2])
    pa = EV_PER_A3_TO_GPA * 1e9
    out = (ds[None, :, None] * kv * ds[None, None, :] * pa if tangent else None, sv * ds * pa)
    if shift:
        out = (*out, uv)
    return (*out, n_evals) if evals else out


def uniaxial_modulus(c11_gpa: float, c12_gpa: float, c44_gpa: float, direction) -> float:
    """n_i n_j n_k n_l C_ijkl (GPa) of a cubic crystal: the slope dσ_nn/dε at ε = 0 of uniaxial strain along n
    (C11 along [100], (C11 + C12 + 2 C44)/2 along [110], (C11 + 2 C12 + 4 C44)/3 along [111])."""
    n = np.asarray(direction, float)
    n = n / np.linalg.norm(n)
    s4 = float(np.sum(n**4))
    return c11_gpa * s4 + (c12_gpa + 2.0 * c44_gpa) * (1.0 - s4)


def bulk_modulus_derivative(params: TersoffParams) -> dict:
    """B (GPa) and B′ = dB/dP at zero pressure from the exact E(V) of the cubic crystal."""
    import jax
    import jax.numpy as jnp

    model = _model(params)
    v0 = model.volume_A3

    def energy(vol):
        return cell_energy_eV(*model.args, (vol / v0) ** (1.0 / 3.0) * jnp.eye(3), jnp.zeros(3))

    d2 = float(jax.jit(jax.grad(jax.grad(energy)))(v0))
    d3 = float(jax.jit(jax.grad(jax.grad(jax.grad(energy))))(v0))
    return {"B": v0 * d2 * EV_PER_A3_TO_GPA, "B_prime": -1.0 - v0 * d3 / d2}


def beta_100(c11_gpa: float, c111_gpa: float) -> float:
    """Nonlinearity parameter of a [100] longitudinal wave, −(3 C11 + C111)/C11 (> 0: shocks form)."""
    return -(3.0 * c11_gpa + c111_gpa) / c11_gpa


def nonlinear_properties(params: TersoffParams) -> dict:
    """The relaxed third-order constants, C11, C12, C44, B, B′ and β₁₀₀ of one set (GPa), JSON-ready."""
    c = elastic_constants(params, relaxed=True)
    out = {k: c[k] for k in ("a0", "C11", "C12", "C44", *TOEC_KEYS)}
    out.update(bulk_modulus_derivative(params))
    out["beta_100"] = beta_100(c["C11"], c["C111"])
    return out


@functools.lru_cache(maxsize=1)
def _uniaxial_derivatives():
    """Jitted ∂E/∂u, ∂²E/∂u² and ∂E/∂F of `cell_energy_eV`."""
    import jax

    return (jax.jit(jax.grad(cell_energy_eV, argnums=4)), jax.jit(jax.hessian(cell_energy_eV, argnums=4)),
            jax.jit(jax.grad(cell_energy_eV, argnums=3)))


def uniaxial_strain_stress(params: TersoffParams, direction, strains, *, relax: bool = True,
                           fmax_eV_A: float = 1e-10) -> np.ndarray:
    """σ_nn (GPa, tension positive) under uniaxial strain F = I + ε n⊗n for each ε of `strains`
    (|ε| <= MAX_STRAIN), n the unit vector along `direction` (cube frame); with `relax` the sublattice
    shift is relaxed by Newton steps on the exact gradient and Hessian until its force is below fmax."""
    import jax.numpy as jnp

    model = _model(params)
    n = np.asarray(direction, float)
    n = n / np.linalg.norm(n)
    nn = np.outer(n, n)
    grad_u, hess_u, grad_f = _uniaxial_derivatives()
    args = model.args
    out = []
    for eps in np.asarray(strains, float).ravel():
        if abs(eps) > MAX_STRAIN:
            raise ValueError(f"uniaxial strain {eps} is beyond the model's range ±{MAX_STRAIN}")
        f = jnp.asarray(np.eye(3) + eps * nn)
        u = np.zeros(3)
        if relax:
            for _ in range(50):
                g = np.asarray(grad_u(*args, f, jnp.asarray(u)))
                # the force on the shifted site is −F⁻ᵀ g; g itself is what Newton zeroes
                if np.max(np.abs(np.linalg.solve(np.asarray(f).T, g))) < fmax_eV_A:
                    break
                u = u - np.linalg.solve(np.asarray(hess_u(*args, f, jnp.asarray(u))), g)
            else:
                raise RuntimeError(f"uniaxial strain {eps}: the sublattice did not relax below {fmax_eV_A} eV/Å")
        dedf = np.asarray(grad_f(*args, f, jnp.asarray(u)))  # ∂E/∂F = V0 P
        jac = np.linalg.det(np.asarray(f))
        sigma = dedf @ np.asarray(f).T / (model.volume_A3 * jac)
        out.append(float(n @ sigma @ n) * EV_PER_A3_TO_GPA)
    return np.array(out)


def third_order_uniaxial_stress(c2_gpa, c3_gpa, direction, strains) -> np.ndarray:
    """σ_nn (GPa) of the third-order model under uniaxial strain ε along n: the second Piola–Kirchhoff
    stress S = C2 η + ½ C3 η η of η = (ε + ε²/2) n⊗n, mapped to σ_nn = n·F S Fᵀ·n / J."""
    n = np.asarray(direction, float)
    n = n / np.linalg.norm(n)
    out = []
    for eps in np.asarray(strains, float).ravel():
        eta = (eps + 0.5 * eps * eps) * np.outer(n, n)
        v = np.array([eta[0, 0], eta[1, 1], eta[2, 2], 2 * eta[1, 2], 2 * eta[0, 2], 2 * eta[0, 1]])
        s = np.asarray(c2_gpa) @ v + 0.5 * np.einsum("ijk,j,k->i", c3_gpa, v, v)
        s_t = strain_tensor(s * np.array([1, 1, 1, 2, 2, 2]))  # Voigt stress -> tensor
        f = np.eye(3) + eps * np.outer(n, n)
        out.append(float(n @ (f @ s_t @ f.T) @ n) / (1.0 + eps))
    return np.array(out)


def third_order_uniaxial_stress_100(c2_gpa, c3_gpa, strains) -> tuple[np.ndarray, np.ndarray]:
    """(σ_xx GPa, lateral strain) of the third-order model under [100] uniaxial *stress* (y, z free, as the
    crystal-tension scenes and LAMMPS `fix box/relax y z` are): F = diag(1 + ε, 1 + t, 1 + t), t solved by
    Newton from S_yy = 0 of S = C2 η + ½ C3 η η (cube axes, Voigt; no shear, so no internal relaxation),
    σ_xx = F_xx² S_xx / J."""
    c2, c3 = np.asarray(c2_gpa, float), np.asarray(c3_gpa, float)
    sig, lateral = [], []
    for eps in np.asarray(strains, float).ravel():
        e1 = eps + 0.5 * eps * eps
        et = -c2[0, 1] / (c2[1, 1] + c2[1, 2]) * e1  # the linear guess
        for _ in range(50):
            v = np.array([e1, et, et, 0.0, 0.0, 0.0])
            s2 = c2[1] @ v + 0.5 * v @ c3[1] @ v
            dv = np.array([0.0, 1.0, 1.0, 0.0, 0.0, 0.0])
            ds2 = c2[1] @ dv + v @ c3[1] @ dv
            step = s2 / ds2
            et -= step
            if abs(step) < 1e-14:
                break
        else:
            raise RuntimeError(f"[100] uniaxial stress at strain {eps}: the lateral strain did not converge")
        v = np.array([e1, et, et, 0.0, 0.0, 0.0])
        s1 = c2[0] @ v + 0.5 * v @ c3[0] @ v
        f1, ft = np.sqrt(1.0 + 2.0 * e1), np.sqrt(1.0 + 2.0 * et)
        sig.append(f1 * f1 * s1 / (f1 * ft * ft))
        lateral.append(ft - 1.0)
    return np.array(sig), np.array(lateral)


def load_dft_record(path) -> dict:
    """The relaxed third-order constants and B′ of a DFT nonlinear record (config/reference/
    silicon_nonlinear_pyscf.json, `msdem nonlinear-references`): {"constants_GPa", "second_order_GPa" (C11, C12,
    C44 of the same differences), "B_prime" (None where the record has no equation of state yet), "source",
    "k_converged", "curves" ({direction: {strain, sigma_nn_GPa, k_uncertainty_GPa}} of the uniaxial-strain curves
    the record has; `_record_curve`)}."""
    import json

    from msdem.errors import InputError

    try:
        data = json.loads(open(path).read())
        toec = data["toec"]["values_GPa"]
        out = {"constants_GPa": {k: float(toec[k]) for k in TOEC_KEYS},
               "second_order_GPa": {k: float(v) for k, v in data["toec"]["second_order_GPa"].items()},
               "B_prime": float(data["B_prime"]["value"]) if "B_prime" in data else None,
               "k_converged": bool(data["k_converged"]),
               "curves": {d: _record_curve(data[f"uniaxial_{d}"]) for d in DIRECTIONS if f"uniaxial_{d}" in data},
               "source": (f"PySCF {data['settings']['xc']}, {data['settings']['basis']}, {data['settings']['pseudo']}, "
                          f"k-mesh {'x'.join(map(str, data['settings']['kmesh']))} ({path}), static lattice")}
    except OSError as exc:
        raise InputError(f"{path}: cannot read the DFT nonlinear record ({exc})") from exc
    except (ValueError, KeyError, TypeError) as exc:
        raise InputError(f"{path}: not a DFT nonlinear record (toec.values_GPa C111..C456, settings, k_converged "
                         f"expected; {exc!r})") from exc
    return out


def _record_curve(c: dict) -> dict:
    """One uniaxial curve of a DFT record: the main mesh's strains and σ_nn, and per check strain its k
    uncertainty, |the finer mesh's change| where the record has that strain on the finer mesh, else |the coarser
    mesh's change| (the error of the coarser mesh, an upper estimate of the main mesh's); strains the record marks
    `asymmetric_strains` (their stress breaks the strained crystal's symmetry: msdem.targets.nonlinear_dft) are left
    out and named."""
    unc = {float(e): abs(float(v)) for e, v in c.get("k_change_GPa", {}).items()}
    unc.update({float(e): abs(float(v)) for e, v in c.get("k_change_fine_GPa", {}).items()})
    bad = {float(e) for e in c.get("asymmetric_strains", [])}  # broken-symmetry SCFs: not scored
    pts = [(float(e), float(x)) for e, x in zip(c["main"]["strain"], c["main"]["sigma_nn_GPa"]) if float(e) not in bad]
    return {"strain": [e for e, _ in pts], "sigma_nn_GPa": [x for _, x in pts], "k_uncertainty_GPa": unc,
            "asymmetric_strains": sorted(bad)}


def dft_record_path(path, data: dict | None = None):
    """The DFT record a nonlinear reference YAML names (`dft_record`, relative to the YAML's folder), or None."""
    from pathlib import Path

    import yaml

    name = (yaml.safe_load(open(path)) if data is None else data).get("dft_record")
    return None if not name else str(Path(path).parent / name)


def load_nonlinear_reference(path) -> dict:
    """The scored entries of a nonlinear reference YAML (config/reference/silicon_nonlinear_experiment.yaml):
    {C111 … C456, B_prime: {value, weight, scale}} from its constants and its `score` block, plus
    "sign_tolerance_GPa" and "experiment" (the whole file) under keys starting with "_"; with the YAML's
    optional `dft_record` (a DFT nonlinear record's path, relative to the YAML's folder) also "dft"
    (`load_dft_record`), which the screen's sign rule uses beside experiment (the scored values stay the
    YAML's)."""
    import yaml

    from msdem.errors import InputError

    try:
        data = yaml.safe_load(open(path))
        exp, score = data["constants_GPa"], data["score"]
        out = {k: {"value": float(exp[k]), "weight": float(score["weight"]), "scale": float(score["scale_GPa"])}
               for k in TOEC_KEYS}
        out["B_prime"] = {"value": float(data["B_prime"]), "weight": float(score["B_prime"]["weight"]),
                          "scale": float(score["B_prime"]["scale"])}
        sign_tol = float(score["sign_tolerance_GPa"])
    except OSError as exc:
        raise InputError(f"{path}: cannot read the nonlinear reference ({exc})") from exc
    except (yaml.YAMLError, KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: not a nonlinear reference (constants_GPa C111..C456, B_prime and a score block "
                         f"with weight, scale_GPa, B_prime.scale/weight, sign_tolerance_GPa expected; {exc!r})") from exc
    if any(r["scale"] <= 0 or r["weight"] < 0 for r in out.values()):
        raise InputError(f"{path}: score scales must be > 0 and weights >= 0")
    ref = {"entries": out, "sign_tolerance_GPa": sign_tol, "experiment": data}
    if data.get("dft_record"):
        ref["dft"] = load_dft_record(dft_record_path(path, data))
    if score.get("curves"):
        if "dft" not in ref:
            raise InputError(f"{path}: score.curves needs a dft_record (the curves are the record's)")
        ref["curves_missing"] = _curve_entries(out, score["curves"], ref["dft"], path)
    return ref


def _curve_entries(out: dict, spec: dict, dft: dict, path) -> list[str]:
    """Add to `out` the uniaxial-curve entries of the score's `curves` block (directions, max_strain, scale_GPa,
    weight): per direction the record has, one entry per record strain with |ε| <= max_strain, keyed
    `curve_key(direction, ε)`, whose value is the record's nonlinear part σ_nn(ε) − M ε (M = `uniaxial_modulus`
    of the record's own C11, C12, C44: the targets hold the linear part, the curve scores the rest). Each point
    weighs weight/√n (a whole curve weighs as one entry of that weight); its scale is hypot(scale_GPa, the
    curve's largest k uncertainty within max_strain). Returns the directions the record lacks."""
    from msdem.errors import InputError

    try:
        directions = [str(d) for d in spec["directions"]]
        max_strain, scale, weight = float(spec["max_strain"]), float(spec["scale_GPa"]), float(spec["weight"])
    except (KeyError, TypeError, ValueError) as exc:
        raise InputError(f"{path}: score.curves: directions, max_strain, scale_GPa and weight expected ({exc!r})") from exc
    if unknown := set(directions) - set(DIRECTIONS):
        raise InputError(f"{path}: score.curves.directions: {sorted(unknown)}: expected among {sorted(DIRECTIONS)}")
    if scale <= 0 or weight < 0 or not 0 < max_strain <= MAX_STRAIN:
        raise InputError(f"{path}: score.curves: scale_GPa > 0, weight >= 0 and 0 < max_strain <= {MAX_STRAIN} expected")
    c2 = dft["second_order_GPa"]
    missing = []
    for d in directions:
        curve = dft["curves"].get(d)
        if curve is None:
            missing.append(d)
            continue
        m = uniaxial_modulus(c2["C11"], c2["C12"], c2["C44"], DIRECTIONS[d])
        pts = [(e, s) for e, s in zip(curve["strain"], curve["sigma_nn_GPa"]) if abs(e) <= max_strain + 1e-12]
        unc = max((u for e, u in curve["k_uncertainty_GPa"].items() if abs(e) <= max_strain + 1e-12), default=0.0)
        for e, s in pts:
            out[curve_key(d, e)] = {"value": s - m * e, "weight": float(weight / np.sqrt(len(pts))),
                                    "scale": float(np.hypot(scale, unc)), "direction": d, "strain": e,
                                    "k_uncertainty_GPa": unc}
    return missing


def curve_key(direction: str, strain: float) -> str:
    """The score's key of the nonlinear part of σ_nn at uniaxial strain `strain` along `direction`."""
    return f"sigma_nl_{direction}_{strain:+.4f}"


def nonlinear_values(params: TersoffParams, a0_A: float, keys) -> dict:
    """{key: value} of the scored nonlinear entries `keys` of a set at a0_A: the relaxed third-order constants
    and B′ (`elastic_constants_fast`), and the curve entries (`curve_key`: σ_nn(ε) − M ε of
    `uniaxial_strain_stress_fast`, M the set's own relaxed `uniaxial_modulus`)."""
    c = elastic_constants_fast(params, a0_A)
    out = {k: c[k] for k in keys if k in c}
    curves: dict = {}
    for k in keys:
        if k.startswith("sigma_nl_"):
            d, e = k[len("sigma_nl_"):].split("_")
            curves.setdefault(d, []).append((k, float(e)))
    for d, pts in curves.items():
        sig = uniaxial_strain_stress_fast(params, a0_A, DIRECTIONS[d], [e for _, e in pts])
        m = uniaxial_modulus(c["C11"], c["C12"], c["C44"], DIRECTIONS[d])
        out.update({k: float(s - m * e) for (k, e), s in zip(pts, sig)})
    if unknown := set(keys) - set(out):
        raise KeyError(f"no nonlinear property {sorted(unknown)}")
    return out


#: the verdict's words for a constant that contradicts both references (the screen rejects it)
BOTH_REFERENCES = "contradicts both DFT and experiment in sign"


def nonlinear_verdict(props: dict, reference: dict) -> list[str]:
    """Why a set's nonlinearity is rejected (empty: accepted): β₁₀₀ <= 0 (compressive [100] waves spread
    where silicon's steepen), or a third-order constant of the opposite sign to the reference's, farther
    from it than the reference's sign tolerance; with a DFT record beside experiment ("dft"), a constant
    that does so against both says BOTH_REFERENCES. `reference` as `load_nonlinear_reference` returns it."""
    reasons = []
    if not props["beta_100"] > 0.0:
        reasons.append(f"beta_100 = {props['beta_100']:.3g} <= 0: compressive [100] waves spread instead of steepening")
    tol = reference["sign_tolerance_GPa"]
    dft = (reference.get("dft") or {}).get("constants_GPa")

    def against(value, ref):
        return np.sign(value) != np.sign(ref) and abs(value - ref) > tol

    for k in TOEC_KEYS:
        ref = reference["entries"][k]["value"]
        if not against(props[k], ref):
            continue
        if dft is not None and against(props[k], dft[k]):
            reasons.append(f"{k} = {props[k]:.0f} GPa {BOTH_REFERENCES} (DFT {dft[k]:.0f}, experiment {ref:.0f} GPa; "
                           f"more than {tol:.0f} GPa from each)")
        else:
            reasons.append(f"{k} = {props[k]:.0f} GPa has the opposite sign to the reference {ref:.0f} GPa "
                           f"(more than {tol:.0f} GPa from it)")
    return reasons


def compare_with_experiment(props: dict, experiment: dict) -> dict:
    """RMS deviation (GPa) of the six third-order constants from the experimental ones, how many have
    experiment's sign, and β₁₀₀ of both (`experiment`: the YAML of config/reference/…nonlinear…)."""
    exp = experiment["constants_GPa"]
    dev = np.array([props[k] - exp[k] for k in TOEC_KEYS])
    return {"rms_GPa": float(np.sqrt(np.mean(dev**2))),
            "signs_agree": int(sum(np.sign(props[k]) == np.sign(exp[k]) for k in TOEC_KEYS)),
            "deviation_GPa": {k: float(d) for k, d in zip(TOEC_KEYS, dev)},
            "beta_100": props["beta_100"],
            "beta_100_experiment": beta_100(experiment["C11_GPa"], exp["C111"])}
