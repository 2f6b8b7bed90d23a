"""Properties of diamond crystals for a Tersoff set: a0, Ec, B, C′, C11, C12, C44⁰, C44 (eq. 13–16).

Exact path (default): one JAX Hessian of the energy per atom in the deformation parameters
z = (x, δ, γ, u) of the 2-atom primitive cell at lattice constant a:
    F(z) = (1 + x) · diag(1 + δ, 1/(1 + δ), 1) · (I + γ e_x⊗e_y),  u = shift of the second sublattice;
    B   = (E_xx − 2 E_x) / (9 Ω)        (= Ω d²E/dΩ², hydrostatic)
    C′  = E_δδ / (4 Ω)                  (volume-conserving orthorhombic strain)
    C44⁰ = E_γγ / Ω                     (eq. 14–15, no internal relaxation)
    C44 = (E_γγ − E_γu E_uu⁻¹ E_uγ) / Ω (internal relaxation: Schur complement over u)
    C11 = B + 4C′/3,  C12 = B − 2C′/3,  dE/da = E_x / a.
Ω is the volume per atom. At a = a0 (zero stress) these are the usual elastic constants; at
another a (the fit's a*) they are the second derivatives of the paper's deformations there.

Reference path (`finite_difference_properties`): the paper's central differences (eq. 16) of
any energy callable (numba kernel, LAMMPS), with relaxation at each strain for C44.

`equilibrium_lattice_constant` (the one a0 search) uses the numba kernel only: importing this
module does not import JAX (the exact path imports it when first used).
"""

from __future__ import annotations

import functools

import numpy as np

from msdem.crystal import PRIM_CELL, PRIM_SITES, ortho_strain, shear_strain
from msdem.errors import InputError
from msdem.tersoff.params import TersoffParams
from msdem.units import EV_PER_A3_TO_GPA

PROPERTY_KEYS = ("a0", "Ec", "B", "C_prime", "C11", "C12", "C44_0", "C44")
ELASTIC_KEYS = ("B", "C_prime", "C11", "C12", "C44_0", "C44")


def deformation(x, delta, gamma):
    """F(x, δ, γ) as in the module docstring (works on numpy or JAX scalars)."""
    import jax.numpy as jnp

    return (1.0 + x) * ortho_strain(delta, jnp) @ shear_strain(gamma, jnp)


class DiamondModel:
    """Differentiable energy of the 2-atom diamond cell with a neighbour topology valid for
    lattice constants a >= a_min_A and strains of a few per cent."""

    def __init__(self, cutoff_A: float, a_min_A: float):
        from msdem.tersoff.jax_energy import padded_topology  # (enables JAX float64 before any jnp array)
        from msdem.tersoff.kernel import NeighborList

        self.a_min_A = a_min_A
        nl = NeighborList(cutoff_A * 1.15, skin_A=0.2)
        nl.update(a_min_A * PRIM_SITES, a_min_A * PRIM_CELL, (True, True, True))
        self.topology = padded_topology(nl)
        import jax

        self.jit_property_vector = jax.jit(self.property_vector)

    def energy_per_atom(self, p, a, z):
        """E/atom (eV) at lattice constant a for deformation parameters z = (x, δ, γ, u1, u2, u3)."""
        import jax.numpy as jnp

        from msdem.tersoff.jax_energy import tersoff_energy

        f = deformation(z[0], z[1], z[2])
        sites = a * jnp.asarray(PRIM_SITES)
        sites = sites.at[1].add(z[3:6])
        pos = sites @ f.T
        cell = (a * jnp.asarray(PRIM_CELL)) @ f.T
        nbr_j, shift, mask = self.topology
        return tersoff_energy(p, pos, cell, nbr_j, shift, mask) / 2.0

    def property_vector(self, p, a):
        """JAX array (Ec, dE/da, B, C′, C11, C12, C44⁰, C44): eV, eV/Å, GPa. Differentiable in p and a."""
        import jax
        import jax.numpy as jnp

        z0 = jnp.zeros(6)
        e = lambda z: self.energy_per_atom(p, a, z)  # noqa: E731
        ec = e(z0)
        grad = jax.grad(e)(z0)
        hess = jax.hessian(e)(z0)
        omega = a**3 / 8.0
        bulk = (hess[0, 0] - 2.0 * grad[0]) / (9.0 * omega)
        cp = hess[1, 1] / (4.0 * omega)
        c44_0 = hess[2, 2] / omega
        h_gu = hess[2, 3:6]
        h_uu = hess[3:6, 3:6]
        c44 = (hess[2, 2] - h_gu @ jnp.linalg.solve(h_uu, h_gu)) / omega
        gpa = EV_PER_A3_TO_GPA
        return jnp.stack(
            [ec, grad[0] / a, bulk * gpa, cp * gpa, (bulk + 4 * cp / 3) * gpa, (bulk - 2 * cp / 3) * gpa,
             c44_0 * gpa, c44 * gpa]
        )


@functools.lru_cache(maxsize=16)
def _cached_model(cutoff_A: float, a_min_A: float) -> DiamondModel:
    return DiamondModel(cutoff_A, a_min_A)


def model_for(cutoff_A: float, a_A: float) -> DiamondModel:
    """A (cached, compiled once) DiamondModel valid for lattice constants down to about 0.96 a."""
    a_min = np.floor(a_A * 0.97 / 0.05) * 0.05
    return _cached_model(float(cutoff_A), float(a_min))


def equilibrium_lattice_constant(params: TersoffParams, a_lo_A: float = 3.5, a_hi_A: float = 8.0) -> float:
    """Equilibrium lattice constant a0 (Å) of cubic diamond for `params`, from the numba kernel.

    The energy per atom of the 2-atom primitive cell is scanned on a grid; the minimum is then
    polished as the root of dE/da = tr(W)/a (W the kernel's virial), exact to ~1e-12 Å, without a
    JAX compile. Raises InputError when the scan has no interior, bound minimum.
    """
    from scipy.optimize import brentq, minimize_scalar

    from msdem.tersoff.kernel import TersoffNumba

    engine = TersoffNumba(params)

    def energy(a):
        return engine.compute(a * PRIM_SITES, a * PRIM_CELL)[0] / 2.0

    def dE_da(a):
        return float(np.trace(engine.compute(a * PRIM_SITES, a * PRIM_CELL)[2])) / (2.0 * a)

    grid = np.linspace(a_lo_A, a_hi_A, 91)
    energies = np.array([energy(a) for a in grid])
    k = int(np.nanargmin(energies)) if np.any(np.isfinite(energies)) else 0
    if k in (0, len(grid) - 1) or not np.isfinite(energies[k]) or energies[k] >= 0.0:
        raise InputError(f"no bound diamond energy minimum between {a_lo_A} and {a_hi_A} Å for this parameter set")
    lo, hi = grid[k - 1], grid[k + 1]
    if dE_da(lo) < 0.0 < dE_da(hi):
        return float(brentq(dE_da, lo, hi, xtol=1e-13, rtol=1e-15))
    return float(minimize_scalar(energy, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10}).x)


def diamond_properties(params: TersoffParams, a_A: float | None = None) -> dict:
    """The properties of `msdem properties` as a dict (keys PROPERTY_KEYS): Å, eV/atom, GPa.

    Elastic constants are evaluated at `a_A` if given, else at the equilibrium a0.
    """
    a0 = equilibrium_lattice_constant(params)
    a = a0 if a_A is None else float(a_A)
    model = model_for(params.cutoff, min(a0, a))
    import jax.numpy as jnp

    v = np.asarray(model.jit_property_vector(jnp.asarray(params.as_array()), a))
    out = {"a0": a0, "Ec": float(v[0])}
    out.update({k: float(x) for k, x in zip(ELASTIC_KEYS, v[2:])})
    out["dE_da"] = float(v[1])
    return out


def properties_record(props: dict, potential, a_eval_A: float | None = None) -> dict:
    """The JSON of `msdem properties --output` (and of results/properties/best.json): PROPERTY_KEYS
    of `props`, the lattice constant they were evaluated at (a0 unless given) and the potential file."""
    return {**{k: float(props[k]) for k in PROPERTY_KEYS}, "a_eval": float(a_eval_A or props["a0"]),
            "potential": str(potential)}


def finite_difference_properties(energy_per_atom, a_A: float, step: float = 1e-3) -> dict:
    """The paper's eq. 16: central differences of `energy_per_atom(F, relax)` (eV/atom) of the
    cubic diamond cell of lattice constant a, deformed by F; `relax` asks for internal relaxation.

    Returns Ec, B, C_prime, C11, C12, C44_0, C44 in eV and GPa (same definitions as the exact path).
    """
    h = step
    omega = a_A**3 / 8.0
    eye = np.eye(3)
    e0 = energy_per_atom(eye, False)

    def second(fn):
        return (fn(h) - 2.0 * e0 + fn(-h)) / h**2

    def first(fn):
        return (fn(h) - fn(-h)) / (2.0 * h)

    hydro = lambda x: energy_per_atom((1.0 + x) * eye, False)  # noqa: E731
    ortho = lambda d: energy_per_atom(ortho_strain(d), False)  # noqa: E731

    def shear(g, relax):
        return energy_per_atom(shear_strain(g), relax)

    bulk = (second(hydro) - 2.0 * first(hydro)) / (9.0 * omega)
    cp = second(ortho) / (4.0 * omega)
    c44_0 = second(lambda g: shear(g, False)) / omega
    c44 = second(lambda g: shear(g, True)) / omega
    gpa = EV_PER_A3_TO_GPA
    return {
        "Ec": e0, "B": bulk * gpa, "C_prime": cp * gpa, "C11": (bulk + 4 * cp / 3) * gpa,
        "C12": (bulk - 2 * cp / 3) * gpa, "C44_0": c44_0 * gpa, "C44": c44 * gpa,
    }


def relax_positions(energy_forces, positions, fmax_eV_A: float = 1e-10, max_iter: int = 2000,
                    max_shift_A: float | None = None) -> np.ndarray:
    """Minimize the energy over atom positions at fixed cell (L-BFGS, atom 0 held against drift).
    `max_shift_A`: an iterate that carries an atom farther than this from `positions` raises RuntimeError
    (the structure has left its start's basin; line-search trials are not iterates and may go farther)."""
    from scipy.optimize import minimize

    x0 = np.asarray(positions, float)

    def fun(flat):
        pos = x0.copy()
        pos[1:] = flat.reshape(-1, 3)
        e, f = energy_forces(pos)
        return e, -f[1:].ravel()

    def guard(xk):
        shift = float(np.sqrt(np.max(np.sum((xk.reshape(-1, 3) - x0[1:]) ** 2, axis=1))))
        if shift > max_shift_A:
            raise RuntimeError(f"relaxation left its start: an atom {shift:.3g} Å away (limit {max_shift_A:g} Å)")

    res = minimize(fun, x0[1:].ravel(), jac=True, method="L-BFGS-B", callback=guard if max_shift_A else None,
                   options={"maxiter": max_iter, "gtol": fmax_eV_A, "ftol": 1e-16, "maxcor": 30})
    out = x0.copy()
    out[1:] = res.x.reshape(-1, 3)
    return out


def richardson_properties(params: TersoffParams, a_A: float, step: float = 1e-3) -> dict:
    """Ec, B, C_prime, C11, C12, C44_0, C44 at lattice constant a_A by eq. 16 of the numba kernel (no JAX) at
    steps 2h and h, Richardson-extrapolated, (4 P(h) − P(2h))/3: the O(h²) truncation (1.5e-5 relative at h = 1e-3,
    measured on an exact fit) cancels; O(h⁴) and the round-off 4ε|E|/(h²E″) remain (up to 3e-9 relative on the
    paper's set against JAX's exact constants: tests/stability/test_stability.py)."""
    energy = numba_energy_per_atom(params, a_A)
    coarse = finite_difference_properties(energy, a_A, 2.0 * step)
    fine = finite_difference_properties(energy, a_A, step)
    return {k: (4.0 * fine[k] - coarse[k]) / 3.0 for k in fine}


def numba_energy_per_atom(params: TersoffParams, a_A: float):
    """energy_per_atom(F, relax) of the 8-atom cubic diamond cell with the numba kernel, for
    `finite_difference_properties`."""
    from msdem.crystal import diamond_cell
    from msdem.tersoff.kernel import TersoffNumba

    engine = TersoffNumba(params)

    def energy_per_atom(f, relax):
        pos, cell = diamond_cell(a_A, 1, deformation=f)
        if relax:
            pos = relax_positions(lambda x: engine.compute(x, cell)[:2], pos)
        return engine.compute(pos, cell)[0] / len(pos)

    return energy_per_atom
