"""Diamond lattice, rotations and periodic cells; the primitive cell and the strains of the elastic
constants (the one home of both: properties, the PySCF targets and the stability checks use them)."""

from __future__ import annotations

import numpy as np

#: fractional positions of the 8 atoms of the cubic diamond cell
DIAMOND_BASIS = np.array(
    [
        [0.0, 0.0, 0.0], [0.0, 0.5, 0.5], [0.5, 0.0, 0.5], [0.5, 0.5, 0.0],
        [0.25, 0.25, 0.25], [0.25, 0.75, 0.75], [0.75, 0.25, 0.75], [0.75, 0.75, 0.25],
    ]
)

#: primitive fcc cell (rows, for a = 1) and the two diamond sites in it (Cartesian, for a = 1)
PRIM_CELL = 0.5 * np.array([[0.0, 1.0, 1.0], [1.0, 0.0, 1.0], [1.0, 1.0, 0.0]])
PRIM_SITES = np.array([[0.0, 0.0, 0.0], [0.25, 0.25, 0.25]])
#: e_x⊗e_y, the direction of the shear of C44⁰ and C44
E_XY = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])


def ortho_strain(delta, xp=np):
    """F = diag(1 + δ, 1/(1 + δ), 1), the volume-conserving strain of C′ (xp: numpy or jax.numpy)."""
    return xp.diag(xp.array([1.0 + delta, 1.0 / (1.0 + delta), 1.0]))


def shear_strain(gamma, xp=np):
    """F = I + γ e_x⊗e_y, the shear of C44⁰ and C44 (eq. 14; xp: numpy or jax.numpy)."""
    return xp.eye(3) + gamma * xp.asarray(E_XY)


def diamond_fractional(n: int) -> np.ndarray:
    """Fractional positions (N, 3), N = 8 n^3, of an n x n x n block of cubic diamond cells."""
    grid = np.stack(np.meshgrid(np.arange(n), np.arange(n), np.arange(n), indexing="ij"), -1).reshape(-1, 3)
    return ((grid[:, None, :] + DIAMOND_BASIS[None, :, :]) / n).reshape(-1, 3)


def diamond_cell(a_A: float, n: int = 1, deformation=None, rotation=None):
    """Positions (N, 3) in Å and cell (3, 3, rows are lattice vectors) of n^3 diamond cells.

    The cell is D·Q·B of the paper's eq. 7 with B = n a I: `rotation` Q applied first, then
    `deformation` D (both 3x3, acting on column vectors).
    """
    basis = n * a_A * np.eye(3)  # columns are basis vectors
    m = basis
    if rotation is not None:
        m = np.asarray(rotation, float) @ m
    if deformation is not None:
        m = np.asarray(deformation, float) @ m
    frac = diamond_fractional(n)
    positions = frac @ m.T
    return positions, m.T.copy()  # cell rows = lattice vectors


def random_rotation(rng: np.random.Generator) -> np.ndarray:
    """Uniform random rotation on SO(3) (from a normalized Gaussian quaternion)."""
    q = rng.normal(size=4)
    return quaternion_to_matrix(q / np.linalg.norm(q))


def random_rotations(n: int, seed: int) -> np.ndarray:
    """(n, 3, 3) lattice rotations of n grains, drawn in order from one seeded stream (so any subset
    of elements, e.g. one MPI rank's, gets the same rotations as in the serial run)."""
    rng = np.random.default_rng(seed)
    return np.array([random_rotation(rng) for _ in range(n)]).reshape(n, 3, 3)


def quaternion_to_matrix(q) -> np.ndarray:
    """Rotation matrix of a unit quaternion (w, x, y, z), scalar first."""
    w, x, y, z = np.asarray(q, float) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )
