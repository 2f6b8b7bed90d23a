"""First-order response of a sample's inner coordinates to strain: the warm start's prediction.

Diamond has two atoms per primitive cell: under shear the sublattices shift against each other
(the internal strain, Kleinman's ζ), so the affine map of the last relaxed positions to a new cell
is wrong to first order in the strain increment. With the internal-strain tensor Γ (N, 3, 6),
the fractional positions of a sample move by ΔP = Γ : ΔE' before its relaxation starts, ΔE' the
change of its Green–Lagrange strain in the lattice frame (E' = Qᵀ·½(DᵀD − I)·Q, rotation
invariant, so a rigid rotation predicts nothing). The relaxation then only has to remove what
is of second order. Φ (N, 3, 6) is the force (eV/Å, lattice frame) that a strain induces on the
affinely mapped relaxed lattice: |Φ : E'| sets the relative convergence criterion.

Atoms sit at P_g = D·Q·B·P (eq. 7) and D·Q = Q·(Qᵀ·D·Q): a rotated sample is the unrotated one
deformed by Qᵀ·D·Q, with the same fractional positions. So one unrotated sample gives Γ and Φ for
every sample of a batch: computed here from ± symmetric strains of amplitude h, relaxed far below
any working tolerance, on the CPU engine (both back ends use the same numbers).
"""

from __future__ import annotations

import numpy as np

VOIGT = ((0, 0), (1, 1), (2, 2), (1, 2), (0, 2), (0, 1))
"""Component c of a strain vector: E_km with (k, m) = VOIGT[c] (shear components once, E_km = E_mk)."""

_CACHE: dict = {}


def green_lagrange_lattice(deformations, rotations) -> np.ndarray:
    """Green–Lagrange strains (S, 3, 3) in the lattice frames: Qᵀ·½(DᵀD − I)·Q."""
    d = np.asarray(deformations, float)
    e = 0.5 * (np.einsum("ski,skj->sij", d, d) - np.eye(3))
    return np.einsum("ski,skl,slj->sij", rotations, e, rotations)


def voigt(strain) -> np.ndarray:
    """(…, 6) components E_km, (k, m) in VOIGT order, of symmetric strains (…, 3, 3)."""
    strain = np.asarray(strain, float)
    return np.stack([strain[..., k, m] for k, m in VOIGT], axis=-1)


def strain_response(params, n_cells: int, a_A: float, h: float = 1e-4, fmax_eV_A: float = 1e-10) -> tuple:
    """(Γ, Φ), each (N, 3, 6): dP/dE' of the relaxed fractional positions and dF/dE' (eV/Å) of the forces
    on the affinely mapped perfect lattice, by central differences at E' = ±h (strain components in
    VOIGT order; D = I ± h·(e_k e_mᵀ + e_m e_kᵀ)/(1 + δ_km) gives E' = ±h·E_c + O(h²), and the O(h²)
    term cancels in the difference). Cached per (parameters, n_cells, a_A)."""
    key = (tuple(params.as_array()), int(n_cells), float(a_A), h, fmax_eV_A)
    if key not in _CACHE:
        _CACHE[key] = _compute(params, int(n_cells), float(a_A), h, fmax_eV_A)
    gamma, phi = _CACHE[key]
    return gamma.copy(), phi.copy()


def _compute(params, n_cells, a_A, h, fmax_eV_A):
    from msdem.sample.engine import SampleBatch
    from msdem.tersoff.kernel import TersoffNumba

    batch = SampleBatch(params, np.eye(3)[None], n_cells=n_cells, a_A=a_A, fmax_eV_A=fmax_eV_A, max_steps=200000,
                        predict=False, fmax_rel=None)
    frac0 = batch.save_positions()[0]
    calc = TersoffNumba(params)
    n = batch.n_atoms
    gamma = np.zeros((n, 3, 6))
    phi = np.zeros((n, 3, 6))
    for c, (k, m) in enumerate(VOIGT):
        e = np.zeros((3, 3))
        e[k, m] = e[m, k] = h
        sides = []
        for sign in (1.0, -1.0):
            d = np.eye(3) + sign * e
            batch.restore_warm_start({"frac": frac0[None], "strain_ref": np.zeros((1, 3, 3))})
            out = batch.relax(d[None])
            if not out["converged"][0]:
                raise RuntimeError(f"strain response: the sample did not relax below {fmax_eV_A} eV/Å")
            cell = batch.cells(d[None])[0]
            _, forces, _ = calc.compute(frac0 @ cell, cell)
            sides.append((batch.save_positions()[0], forces))
        # E'_c = ±h exactly to first order; the pair (k, m) counts once (E_km = E_mk = h)
        gamma[:, :, c] = (sides[0][0] - sides[1][0]) / (2 * h)
        phi[:, :, c] = (sides[0][1] - sides[1][1]) / (2 * h)
    return gamma, phi
