"""Triangle meshes as plain numpy arrays, and the primitive shapes scenes are built from.

Every triangle carries a material id (see :mod:`materials`), so a ray hit tells what it hit.
Kept in numpy (not open3d) so building a scene is cheap, deterministic and easy to transform.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from dynbench.datasets.simulator import detmath
from dynbench.datasets.simulator.materials import material_id


@dataclass
class Mesh:
    vertices: np.ndarray  # (V, 3) float64
    triangles: np.ndarray  # (T, 3) int64, outward (counter-clockwise) winding
    materials: np.ndarray  # (T,) int16

    @property
    def num_triangles(self) -> int:
        return len(self.triangles)

    def transformed(self, t: np.ndarray) -> "Mesh":
        return Mesh(detmath.apply(t, self.vertices), self.triangles, self.materials)


def merge(meshes: list[Mesh]) -> Mesh:
    if not meshes:
        return Mesh(np.empty((0, 3)), np.empty((0, 3), np.int64), np.empty(0, np.int16))
    offsets = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return Mesh(
        np.concatenate([m.vertices for m in meshes]),
        np.concatenate([m.triangles + o for m, o in zip(meshes, offsets)]),
        np.concatenate([m.materials for m in meshes]).astype(np.int16),
    )


_BOX_FACES = np.array(
    [[0, 2, 1], [0, 3, 2], [4, 5, 6], [4, 6, 7], [0, 1, 5], [0, 5, 4],
     [1, 2, 6], [1, 6, 5], [2, 3, 7], [2, 7, 6], [3, 0, 4], [3, 4, 7]]
)


def box(center, size, yaw: float = 0.0, material: str = "building") -> Mesh:
    """An axis-aligned box (turned by ``yaw`` about z) with centre and (length, width, height)."""
    hx, hy, hz = np.asarray(size, dtype=np.float64) / 2
    corners = np.array(
        [[-hx, -hy, -hz], [hx, -hy, -hz], [hx, hy, -hz], [-hx, hy, -hz],
         [-hx, -hy, hz], [hx, -hy, hz], [hx, hy, hz], [-hx, hy, hz]]
    )
    s, c = (float(x) for x in detmath.sincos(yaw))
    rot = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])
    verts = detmath.matmul(corners, rot.T) + np.asarray(center, dtype=np.float64)
    return Mesh(verts, _BOX_FACES.copy(), np.full(12, material_id(material), np.int16))


def cylinder(base, radius: float, height: float, segments: int = 10, material: str = "pole") -> Mesh:
    """A closed upright cylinder standing on ``base``."""
    s, c = detmath.sincos(np.linspace(0, 2 * detmath.PI, segments, endpoint=False))
    ring = np.stack([radius * c, radius * s, np.zeros(segments)], axis=1)
    base = np.asarray(base, dtype=np.float64)
    verts = np.concatenate([ring + base, ring + base + [0, 0, height], [base, base + [0, 0, height]]])
    tris = []
    for i in range(segments):
        j = (i + 1) % segments
        tris += [[i, j, segments + j], [i, segments + j, segments + i]]
        tris += [[2 * segments, j, i], [2 * segments + 1, segments + i, segments + j]]
    tris = np.array(tris)
    return Mesh(verts, tris, np.full(len(tris), material_id(material), np.int16))


def _icosphere(subdivisions: int) -> tuple[np.ndarray, np.ndarray]:
    p = (1 + np.sqrt(5.0)) / 2
    v = np.array(
        [[-1, p, 0], [1, p, 0], [-1, -p, 0], [1, -p, 0], [0, -1, p], [0, 1, p],
         [0, -1, -p], [0, 1, -p], [p, 0, -1], [p, 0, 1], [-p, 0, -1], [-p, 0, 1]], dtype=np.float64
    )
    f = [[0, 11, 5], [0, 5, 1], [0, 1, 7], [0, 7, 10], [0, 10, 11], [1, 5, 9], [5, 11, 4],
         [11, 10, 2], [10, 7, 6], [7, 1, 8], [3, 9, 4], [3, 4, 2], [3, 2, 6], [3, 6, 8],
         [3, 8, 9], [4, 9, 5], [2, 4, 11], [6, 2, 10], [8, 6, 7], [9, 8, 1]]
    verts = list(v / detmath.norm(v)[:, None])
    for _ in range(subdivisions):
        cache: dict[tuple[int, int], int] = {}

        def mid(a: int, b: int) -> int:
            key = (min(a, b), max(a, b))
            if key not in cache:
                m = (verts[a] + verts[b]) / 2
                verts.append(m / detmath.norm(m))
                cache[key] = len(verts) - 1
            return cache[key]

        f = [t for a, b, c in f for t in ([a, mid(a, b), mid(c, a)], [b, mid(b, c), mid(a, b)],
                                          [c, mid(c, a), mid(b, c)], [mid(a, b), mid(b, c), mid(c, a)])]
    return np.array(verts), np.array(f)


_SPHERE = _icosphere(1)


def ellipsoid(center, radii, material: str = "vegetation") -> Mesh:
    v, f = _SPHERE
    verts = v * np.asarray(radii, dtype=np.float64) + np.asarray(center, dtype=np.float64)
    return Mesh(verts, f.copy(), np.full(len(f), material_id(material), np.int16))


def heightfield(
    x_range: tuple[float, float],
    y_range: tuple[float, float],
    cell: float,
    height: Callable[[np.ndarray, np.ndarray], np.ndarray],
    material_of: Callable[[np.ndarray, np.ndarray], np.ndarray],
) -> Mesh:
    """A ground surface ``z = height(x, y)`` on a regular grid; ``material_of`` per cell centre."""
    xs = np.arange(x_range[0], x_range[1] + cell / 2, cell)
    ys = np.arange(y_range[0], y_range[1] + cell / 2, cell)
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    verts = np.stack([gx.ravel(), gy.ravel(), height(gx.ravel(), gy.ravel())], axis=1)
    nx, ny = len(xs), len(ys)
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    v00 = (i * ny + j).ravel()
    v10, v01, v11 = v00 + ny, v00 + 1, v00 + ny + 1
    tris = np.concatenate([np.stack([v00, v10, v11], 1), np.stack([v00, v11, v01], 1)])
    cx = (xs[i] + cell / 2).ravel()
    cy = (ys[j] + cell / 2).ravel()
    mats = np.asarray(material_of(cx, cy), dtype=np.int16)
    return Mesh(verts, tris, np.concatenate([mats, mats]))
