"""Street furniture: the reusable pieces layouts are assembled from (seeded, deterministic)."""

from __future__ import annotations

import numpy as np

from dynbench.datasets.simulator import detmath, meshes
from dynbench.datasets.simulator.materials import material_id
from dynbench.datasets.simulator.meshes import Mesh
from dynbench.datasets.simulator.trajectories import Height


def ground(x_range, y_range, height: Height, road_half_width: float, sidewalk_outer: float,
           cell: float = 2.0, cross_street_x: float | None = None) -> Mesh:
    """The ground height field: road in the middle (and on an optional cross street), pavement
    to ``sidewalk_outer``, terrain beyond."""

    def material_of(x: np.ndarray, y: np.ndarray) -> np.ndarray:
        ay = np.abs(y)
        road = ay < road_half_width
        pave = (ay >= road_half_width) & (ay < sidewalk_outer)
        if cross_street_x is not None:
            ax = np.abs(x - cross_street_x)
            road |= ax < road_half_width
            pave |= (ax >= road_half_width) & (ax < sidewalk_outer) & ~road
        out = np.full(x.shape, material_id("terrain"), np.int16)
        out[pave] = material_id("sidewalk")
        out[road] = material_id("road")
        return out

    return meshes.heightfield(x_range, y_range, cell, height, material_of)


def curb_strips(x_range, y_inner: float, y_outer: float, height: Height, gaps=()) -> list[Mesh]:
    """Raised pavement (0.15 m) on both sides of the road, interrupted at ``gaps`` (x0, x1)."""
    pieces, x0 = [], x_range[0]
    cuts = sorted(gaps) + [(x_range[1], x_range[1])]
    for a, b in cuts:
        if a > x0:
            cx = (x0 + a) / 2
            for side in (-1, 1):
                cy = side * (y_inner + y_outer) / 2
                z = float(height(np.array([cx]), np.array([cy]))[0])
                pieces.append(meshes.box((cx, cy, z + 0.075 - 0.1), (a - x0, y_outer - y_inner, 0.35), material="sidewalk"))
        x0 = b
    return pieces


def buildings(rng: np.random.Generator, x_range, side: int, setback: float, height: Height,
              depth=(10.0, 18.0), floors=(2, 5), gap_chance: float = 0.25, keep_clear=()) -> list[Mesh]:
    """A row of houses along one side of the street, with random widths, heights and gaps."""
    out, x = [], x_range[0]
    while x < x_range[1]:
        width = rng.uniform(8.0, 20.0)
        clear = any(a - width < x < b for a, b in keep_clear)
        if rng.random() > gap_chance and not clear:
            d = rng.uniform(*depth)
            h = 3.0 * rng.integers(floors[0], floors[1] + 1) + rng.uniform(0.0, 1.5)
            back = setback + rng.uniform(0.0, 3.0)
            cx, cy = x + width / 2, side * (back + d / 2)
            z = float(height(np.array([cx]), np.array([cy]))[0])
            out.append(meshes.box((cx, cy, z + h / 2 - 0.5), (width - 1.0, d, h + 1.0), material="building"))
        x += width + rng.uniform(1.0, 6.0)
    return out


def tree(rng: np.random.Generator, x: float, y: float, z: float, canopy_bottom: float | None = None) -> list[Mesh]:
    """A trunk and a canopy of a few overlapping blobs (gaps between them let some rays through)."""
    bottom = canopy_bottom if canopy_bottom is not None else rng.uniform(2.5, 3.5)
    radius = rng.uniform(2.0, 3.2)
    parts = [meshes.cylinder((x, y, z - 0.2), rng.uniform(0.15, 0.25), bottom + 1.0, 8, "trunk")]
    for _ in range(3):
        dx, dy = rng.uniform(-0.6, 0.6, 2) * radius
        r = radius * rng.uniform(0.6, 0.85)
        parts.append(meshes.ellipsoid((x + dx, y + dy, z + bottom + r * 0.7), (r, r, r * 0.7), "vegetation"))
    return parts


def tree_row(rng, x_range, y: float, spacing: float, height: Height, skip: float = 0.2, **kw) -> list[Mesh]:
    out = []
    for x in np.arange(x_range[0], x_range[1], spacing):
        if rng.random() < skip:
            continue
        x = x + rng.uniform(-1.5, 1.5)
        out += tree(rng, x, y, float(height(np.array([x]), np.array([y]))[0]), **kw)
    return out


def pole_row(rng, x_range, y: float, spacing: float, height: Height) -> list[Mesh]:
    """Street lights: a thin mast with an arm over the road."""
    out = []
    for x in np.arange(x_range[0], x_range[1], spacing):
        x = x + rng.uniform(-2.0, 2.0)
        z = float(height(np.array([x]), np.array([y]))[0])
        mast = rng.uniform(6.0, 8.0)
        out.append(meshes.cylinder((x, y, z - 0.2), 0.12, mast + 0.2, 8, "pole"))
        out.append(meshes.box((x, y - np.sign(y) * 0.8, z + mast - 0.1), (0.2, 1.6, 0.15), material="pole"))
    return out


def parked_cars(rng, x_range, y: float, height: Height, fill: float = 0.6, keep_clear=()) -> list[Mesh]:
    """Cars parked along the kerb: static geometry (they never move in the sequence)."""
    from dynbench.datasets.simulator.actors import CAR, VAN, body_mesh

    out, x = [], x_range[0]
    while x < x_range[1]:
        kind = VAN if rng.random() < 0.2 else CAR
        length = kind.size[0]
        clear = any(a - length < x < b for a, b in keep_clear)
        if rng.random() < fill and not clear:
            cx = x + length / 2
            z = float(height(np.array([cx]), np.array([y]))[0])
            yaw = rng.uniform(-0.04, 0.04) + (detmath.PI if rng.random() < 0.5 else 0.0)
            body = body_mesh(kind).transformed(detmath.matrix(detmath.rotation_zyx(yaw), (cx, y, z)))
            body.materials = np.full(body.num_triangles, material_id("parked_car"), np.int16)
            out.append(body)
        x += length + rng.uniform(0.8, 3.0)
    return out


def wall(x0, y0, x1, y1, height_m: float, z: float = 0.0, thickness: float = 0.3, material: str = "structure") -> Mesh:
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    length = float(detmath.hypot(x1 - x0, y1 - y0))
    return meshes.box((cx, cy, z + height_m / 2 - 0.2), (length, thickness, height_m + 0.4), float(detmath.atan2(y1 - y0, x1 - x0)), material)
