"""Moving actors: their body shapes, classes in the exported label sets, and their paths.

A body is built in its own frame (x forward, z up, origin on the ground at the footprint's
centre), so its annotated cuboid is exact. An actor is dynamic ground truth for the whole
sequence when its path moves at any time during it, even in frames where it stands still.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynbench.datasets.simulator import detmath, meshes
from dynbench.datasets.simulator.meshes import Mesh
from dynbench.datasets.simulator.trajectories import Height, Path


@dataclass(frozen=True)
class ActorKind:
    name: str
    size: tuple[float, float, float]  # cuboid length, width, height
    semantic_kitti_static: int
    semantic_kitti_moving: int
    av2_category: str


CAR = ActorKind("car", (4.5, 1.8, 1.5), 10, 252, "REGULAR_VEHICLE")
VAN = ActorKind("van", (5.2, 2.0, 2.1), 20, 259, "REGULAR_VEHICLE")
TRUCK = ActorKind("truck", (12.0, 2.5, 3.9), 18, 258, "TRUCK")
BUS = ActorKind("bus", (12.0, 2.55, 3.2), 13, 257, "BUS")
CYCLIST = ActorKind("cyclist", (1.8, 0.6, 1.75), 31, 253, "BICYCLIST")
PEDESTRIAN = ActorKind("pedestrian", (0.5, 0.6, 1.75), 30, 254, "PEDESTRIAN")


def _vehicle_body(length: float, width: float, height: float, cabin: bool, material: str) -> Mesh:
    # A lower body on four wheels, plus a narrower cabin for cars (rays pass under the body and
    # between the wheels, as they do on real cars).
    lower_top = 0.95 if cabin else height
    parts = [meshes.box((0, 0, (0.3 + lower_top) / 2), (length, width, lower_top - 0.3), material=material)]
    wheel_x = length / 2 - 0.8
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(meshes.box((sx * wheel_x, sy * (width / 2 - 0.15), 0.3), (0.6, 0.3, 0.6), material=material))
    if cabin:
        parts.append(meshes.box((-0.2, 0, (lower_top + height) / 2), (0.55 * length, 0.9 * width, height - lower_top), material=material))
    return meshes.merge(parts)


def _truck_body(length: float, width: float, height: float) -> Mesh:
    cab_len = 2.4
    return meshes.merge(
        [
            meshes.box((length / 2 - cab_len / 2, 0, 0.4 + 2.8 / 2), (cab_len, width, 2.8), material="vehicle"),
            meshes.box((-(cab_len + 0.2) / 2, 0, 1.1 + (height - 1.1) / 2), (length - cab_len - 0.2, width, height - 1.1), material="vehicle"),
            *[meshes.box((x, sy * (width / 2 - 0.2), 0.5), (1.0, 0.4, 1.0), material="vehicle")
              for x in (length / 2 - 1.2, -length / 2 + 1.5, -length / 2 + 2.7) for sy in (-1, 1)],
        ]
    )


def _person_body(height: float) -> Mesh:
    leg = 0.47 * height
    return meshes.merge(
        [
            meshes.box((0, -0.1, leg / 2), (0.18, 0.14, leg), material="person"),
            meshes.box((0, 0.1, leg / 2), (0.18, 0.14, leg), material="person"),
            meshes.box((0, 0, leg + 0.19 * height), (0.26, 0.46, 0.38 * height), material="person"),
            meshes.box((0, 0, height - 0.075 * height), (0.2, 0.18, 0.15 * height), material="person"),
        ]
    )


def _cyclist_body() -> Mesh:
    return meshes.merge(
        [
            meshes.box((0.55, 0, 0.35), (0.7, 0.06, 0.7), material="bicycle"),
            meshes.box((-0.55, 0, 0.35), (0.7, 0.06, 0.7), material="bicycle"),
            meshes.box((0, 0, 0.75), (1.1, 0.08, 0.12), material="bicycle"),
            meshes.box((-0.05, 0, 1.2), (0.35, 0.42, 0.6), material="person"),
            meshes.box((0.05, 0, 1.63), (0.2, 0.18, 0.24), material="person"),
        ]
    )


def body_mesh(kind: ActorKind) -> Mesh:
    length, width, height = kind.size
    if kind is TRUCK:
        return _truck_body(length, width, height)
    if kind is BUS:
        return _vehicle_body(length, width, height, cabin=False, material="vehicle")
    if kind is PEDESTRIAN:
        return _person_body(height)
    if kind is CYCLIST:
        return _cyclist_body()
    return _vehicle_body(length, width, height, cabin=kind is CAR, material="vehicle")


@dataclass(frozen=True)
class Actor:
    actor_id: int
    kind: ActorKind
    path: Path
    body: Mesh

    def world_from_body(self, t: float, height: Height) -> np.ndarray:
        x, y, yaw = self.path.planar_pose(t)
        z = float(height(np.array([x]), np.array([y]))[0])
        return detmath.matrix(detmath.rotation_zyx(yaw), (x, y, z))

    def mesh_at(self, t: float, height: Height) -> Mesh:
        return self.body.transformed(self.world_from_body(t, height))


def make_actor(actor_id: int, kind: ActorKind, path: Path) -> Actor:
    return Actor(actor_id, kind, path, body_mesh(kind))
