"""Tetrahedral meshes: a box of cubes split into 6 tetrahedra each, meshio import, periodic
identification of opposite faces, checks for inverted or degenerate elements."""

from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from msdem.errors import InputError

# Kuhn split of the unit cube: one tetrahedron per permutation of the axes, all sharing the
# diagonal 000-111, so neighbouring cubes split the same way and faces conform.
_CUBE_TETS = []
for perm in itertools.permutations(range(3)):
    corner = np.zeros(3, dtype=int)
    tet = [tuple(corner)]
    for ax in perm:
        corner = corner.copy()
        corner[ax] = 1
        tet.append(tuple(corner))
    _CUBE_TETS.append(tet)


@dataclass
class TetMesh:
    """nodes (N, 3) m; tets (E, 4) node indices; shifts (E, 4, 3) integer period shifts of each
    element vertex (a vertex sits at nodes[tets] + shifts * period); period (3,) m per periodic
    direction (0 where not periodic)."""

    nodes: np.ndarray
    tets: np.ndarray
    shifts: np.ndarray
    period: np.ndarray
    periodic: tuple = (False, False, False)

    @property
    def n_elements(self) -> int:
        return len(self.tets)

    def vertex_positions(self, nodes=None, period=None) -> np.ndarray:
        """(E, 4, 3) element vertex positions."""
        nodes = self.nodes if nodes is None else nodes
        period = self.period if period is None else period
        return nodes[self.tets] + self.shifts * period

    def volumes(self, nodes=None, period=None) -> np.ndarray:
        return tet_volumes(self.vertex_positions(nodes, period))

    def check(self, where: str = "mesh") -> "TetMesh":
        vol = self.volumes()
        scale = np.max(np.ptp(self.nodes, axis=0)) ** 3 if len(self.nodes) else 1.0
        bad = np.flatnonzero(~(np.abs(vol) > 1e-12 * scale / max(self.n_elements, 1)))
        if bad.size:
            raise InputError(f"{where}: element {bad[0]} is degenerate (volume {vol[bad[0]]:.3g})")
        inv = np.flatnonzero(vol < 0)
        if inv.size:
            raise InputError(f"{where}: element {inv[0]} is inverted (negative volume {vol[inv[0]]:.3g})")
        return self


def tet_volumes(vertices) -> np.ndarray:
    """Signed volumes of tetrahedra from their (E, 4, 3) vertex positions."""
    e = vertices[:, 1:] - vertices[:, :1]
    return np.linalg.det(np.transpose(e, (0, 2, 1))) / 6.0


def box_mesh(n_cells, size_m, periodic=(False, False, False)) -> TetMesh:
    """nx x ny x nz cubes (size_m the box edge lengths), 6 tetrahedra each; opposite faces
    identified along the periodic directions."""
    n = np.asarray(n_cells, dtype=int)
    size = np.asarray(size_m, dtype=float)
    h = size / n
    nn = n + 1 - np.asarray(periodic, dtype=int)  # nodes per direction after identification
    idx = np.arange(np.prod(nn)).reshape(nn)
    grid = np.stack(np.meshgrid(*[np.arange(k) for k in nn], indexing="ij"), -1).reshape(-1, 3)
    nodes = grid * h
    tets, shifts = [], []
    for c in itertools.product(*[range(k) for k in n]):
        for tet in _CUBE_TETS:
            t, s = [], []
            for corner in tet:
                g = np.array(c) + np.array(corner)
                sh = np.zeros(3, dtype=int)
                for ax in range(3):
                    if periodic[ax] and g[ax] == n[ax]:
                        g[ax] = 0
                        sh[ax] = 1
                t.append(idx[tuple(g)])
                s.append(sh)
            tets.append(t)
            shifts.append(s)
    period = np.where(periodic, size, 0.0)
    mesh = TetMesh(nodes, np.array(tets), np.array(shifts), period, tuple(bool(p) for p in periodic))
    vol = mesh.volumes()
    flip = vol < 0
    mesh.tets[flip] = mesh.tets[flip][:, [0, 2, 1, 3]]
    mesh.shifts[flip] = mesh.shifts[flip][:, [0, 2, 1, 3]]
    return mesh.check("box mesh")


def load_mesh(path) -> TetMesh:
    """A tetrahedral mesh from any format meshio reads (non-periodic); checked element by element."""
    import meshio
    from pathlib import Path

    if not Path(path).is_file():
        raise InputError(f"{path}: mesh file not found")
    try:
        m = meshio.read(path)
    except FileNotFoundError:
        raise InputError(f"{path}: mesh file not found") from None
    except Exception as exc:  # meshio raises many kinds
        raise InputError(f"{path}: cannot read mesh ({exc})") from None
    tets = [c.data for c in m.cells if c.type == "tetra"]
    if not tets:
        raise InputError(f"{path}: no tetra cells (found {[c.type for c in m.cells]})")
    tets = np.concatenate(tets).astype(int)
    mesh = TetMesh(np.asarray(m.points, float)[:, :3], tets, np.zeros((len(tets), 4, 3), dtype=int), np.zeros(3))
    return mesh.check(str(path))


def voronoi_grains(mesh: TetMesh, elements_per_grain: float, seed: int) -> np.ndarray:
    """Grain index (E,) of every element: seeded Voronoi cells of round(E / elements_per_grain)
    uniformly random sites in the mesh's bounding box (`grains_from_sites`)."""
    if not elements_per_grain >= 1:
        raise InputError(f"elements_per_grain = {elements_per_grain}: expected a number >= 1")
    n_grains = max(1, int(round(mesh.n_elements / float(elements_per_grain))))
    lo = mesh.nodes.min(axis=0)
    extent = np.where(mesh.period > 0, mesh.period, np.ptp(mesh.nodes, axis=0))
    return grains_from_sites(mesh, lo + np.random.default_rng(seed).random((n_grains, 3)) * extent)


def grains_from_sites(mesh: TetMesh, sites_m) -> np.ndarray:
    """Grain index (E,) of every element: the Voronoi site nearest its centroid (minimum-image
    distance along periodic directions). Grains are renumbered 0..G−1 in order of first appearance,
    so sites whose Voronoi cell holds no centroid leave no gaps."""
    centroids = mesh.vertex_positions().mean(axis=1)
    d = centroids[:, None, :] - np.asarray(sites_m, float)[None, :, :]
    periodic = mesh.period > 0
    d[..., periodic] -= np.round(d[..., periodic] / mesh.period[periodic]) * mesh.period[periodic]
    nearest = np.argmin(np.einsum("egk,egk->eg", d, d), axis=1)
    used, first, index = np.unique(nearest, return_index=True, return_inverse=True)
    rank = np.empty(len(used), dtype=int)
    rank[np.argsort(first)] = np.arange(len(used))
    return rank[index]
