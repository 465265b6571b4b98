"""Casting a sweep's rays against the scene: Embree finds candidates, float64 decides the hit.

open3d's ``RaycastingScene`` (Embree) intersects in float32 with ISA-specific kernels (SSE, AVX2,
AVX-512 store and traverse triangles differently) on as many threads as it likes, so its ``t_hit``
and, for a ray within a few float32 ulps of an edge or of a second surface at the same depth, even
*which* triangle it reports differ between machines. Its answer is therefore never used directly:

1. Every triangle is handed to Embree grown by :data:`MARGIN` beyond each edge (each one its own
   geometry, see :class:`_Triangles`), and Embree lists
   *every* crossing along each ray (``list_intersections``). A ray that meets a true triangle meets
   its grown copy by at least the margin, far beyond float32 error, so the list holds every
   triangle the ray truly meets, on any CPU (plus a few near misses, which step 2 drops).
2. Each candidate is intersected again in float64 with the true triangle (Moller-Trumbore in
   elementwise ``+ - * /`` only, inclusive edges), and the nearest wins; ties go to the lower
   primitive index, and between the static scene and the actors to the static scene.

The result is a function of the float64 geometry alone: the same bits on every CPU and thread count.
The static mesh is handed to Embree once per sequence; the actors (a few thousand triangles) get a
fresh scene per sweep at their pose at that instant.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import open3d as o3d

from dynbench.datasets.simulator import detmath
from dynbench.datasets.simulator.meshes import Mesh, merge

NO_ACTOR = -1
#: How far (metres) each triangle is grown for Embree: float32 error on coordinates of a few hundred
#: metres is a few 1e-5 m, so 5 mm can never let a true hit slip through.
MARGIN = 0.005
#: Threads Embree lists with (0: all cores). The result does not depend on it; the tests vary it.
THREADS = int(os.environ.get("DYNBENCH_SIM_THREADS", "0"))


class _Triangles:
    """A mesh's triangles in float64 (for the exact test) and grown in float32 (for Embree)."""

    def __init__(self, mesh: Mesh):
        v = np.asarray(mesh.vertices, dtype=np.float64)[mesh.triangles]  # (T, 3, 3)
        self.v0 = v[:, 0]
        self.e1 = v[:, 1] - v[:, 0]
        self.e2 = v[:, 2] - v[:, 0]
        n = detmath.cross3(self.e1, self.e2)
        length = detmath.norm(n)
        self.normal = n / np.where(length > 0, length, 1.0)[:, None]
        # One Embree geometry per triangle: open3d's listing skips a hit on the same geometry at
        # the same float32 distance as the previous one, which would drop a true triangle behind
        # its grown coplanar neighbour; with a geometry each, the geometry id is the triangle index.
        self.scene = o3d.t.geometry.RaycastingScene()
        one = o3d.core.Tensor(np.array([[0, 1, 2]], dtype=np.uint32))
        for tri in _grow(v, MARGIN).astype(np.float32):
            self.scene.add_triangles(o3d.core.Tensor(tri), one)

    def __len__(self) -> int:
        return len(self.v0)

    def nearest(self, origin: np.ndarray, directions: np.ndarray, rays32: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Per ray: the float64 distance to the nearest true hit (inf: none) and its triangle (-1)."""
        n = len(directions)
        t_best = np.full(n, np.inf)
        prim_best = np.full(n, -1, np.int64)
        if not len(self):
            return t_best, prim_best
        ans = self.scene.list_intersections(o3d.core.Tensor(rays32), nthreads=THREADS)
        splits = ans["ray_splits"].numpy().astype(np.int64)
        prim = ans["geometry_ids"].numpy().astype(np.int64)
        ray = np.repeat(np.arange(n, dtype=np.int64), np.diff(splits))
        t = _intersect(origin, directions[ray], self.v0[prim], self.e1[prim], self.e2[prim])
        hit = np.isfinite(t)
        ray, prim, t = ray[hit], prim[hit], t[hit]
        # Embree's listing order depends on its traversal; sort so the choice does not.
        order = np.lexsort((prim, t, ray))
        ray, prim, t = ray[order], prim[order], t[order]
        first = np.ones(len(ray), bool)
        first[1:] = ray[1:] != ray[:-1]
        t_best[ray[first]] = t[first]
        prim_best[ray[first]] = prim[first]
        return t_best, prim_best


def _grow(v: np.ndarray, margin: float) -> np.ndarray:
    """Each triangle scaled about its incentre so that every edge moves out by ``margin``."""
    a = detmath.norm(v[:, 2] - v[:, 1])
    b = detmath.norm(v[:, 0] - v[:, 2])
    c = detmath.norm(v[:, 1] - v[:, 0])
    perimeter = a + b + c
    safe = np.where(perimeter > 0, perimeter, 1.0)
    incentre = (v[:, 0] * a[:, None] + v[:, 1] * b[:, None] + v[:, 2] * c[:, None]) / safe[:, None]
    s = (b + c - a) * (c + a - b) * (a + b - c) / safe  # = 4 * inradius^2 (Heron)
    inradius = np.sqrt(np.maximum(s, 0.0)) / 2.0
    # A degenerate sliver has no inside to grow from; it is left as is (rays cannot hit it anyway).
    scale = np.where(inradius > 0, 1.0 + margin / np.where(inradius > 0, inradius, 1.0), 1.0)
    return incentre[:, None, :] + (v - incentre[:, None, :]) * scale[:, None, None]


def _intersect(origin: np.ndarray, d: np.ndarray, v0: np.ndarray, e1: np.ndarray, e2: np.ndarray) -> np.ndarray:
    """Moller-Trumbore in float64, edges inclusive: the distance along ``d`` (inf: no hit)."""
    p = detmath.cross3(d, e2)
    det = detmath.dot3(e1, p)
    ok = det != 0.0
    inv = 1.0 / np.where(ok, det, 1.0)
    s = origin - v0
    u = detmath.dot3(s, p) * inv
    q = detmath.cross3(s, e1)
    w = detmath.dot3(d, q) * inv
    t = detmath.dot3(e2, q) * inv
    hit = ok & (u >= 0.0) & (w >= 0.0) & (u + w <= 1.0) & (t > 0.0)
    return np.where(hit, t, np.inf)


@dataclass
class Hits:
    """The nearest surface along each ray (``range`` is inf where nothing was hit)."""

    range: np.ndarray  # (N,) metres along the unit ray
    material: np.ndarray  # (N,) int16 material id, -1 on a miss
    actor: np.ndarray  # (N,) int32 actor index into the scene's actor list, -1 for static
    normal: np.ndarray  # (N, 3) surface normal (unoriented)


class SceneCaster:
    def __init__(self, static: Mesh):
        self._static = _Triangles(static)
        self._static_materials = static.materials

    def cast(self, origin: np.ndarray, directions: np.ndarray, actor_meshes: list[Mesh]) -> Hits:
        origin = np.asarray(origin, dtype=np.float64)
        directions = np.asarray(directions, dtype=np.float64)
        rays = np.empty((len(directions), 6), np.float32)
        rays[:, :3] = origin
        rays[:, 3:] = directions
        rng, prim_s = self._static.nearest(origin, directions, rays)
        hit = prim_s >= 0
        material = np.where(hit, self._static_materials[np.maximum(prim_s, 0)], -1).astype(np.int16)
        actor = np.full(len(rays), NO_ACTOR, np.int32)
        normal = np.where(hit[:, None], self._static.normal[np.maximum(prim_s, 0)], 0.0)
        if actor_meshes:
            merged = merge(actor_meshes)
            owner = np.repeat(np.arange(len(actor_meshes), dtype=np.int32), [m.num_triangles for m in actor_meshes])
            tris = _Triangles(merged)
            t_a, prim_a = tris.nearest(origin, directions, rays)
            nearer = t_a < rng  # a tie stays with the static scene
            rng = np.where(nearer, t_a, rng)
            material[nearer] = merged.materials[prim_a[nearer]]
            actor[nearer] = owner[prim_a[nearer]]
            normal[nearer] = tris.normal[prim_a[nearer]]
        return Hits(rng, material, actor, normal)
