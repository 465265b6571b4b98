"""A scene: static geometry, moving actors, the bare ground surface and the ego vehicle's path."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dynbench.datasets.simulator import detmath
from dynbench.datasets.simulator.actors import Actor
from dynbench.datasets.simulator.meshes import Mesh
from dynbench.datasets.simulator.trajectories import Height, Path


@dataclass
class Scene:
    static: Mesh  # everything that never moves, parked cars included
    actors: list[Actor]  # everything that moves at some time
    ground_height: Height  # z of the bare ground (road level) at (x, y)
    ego_path: Path
    description: str = ""

    def ego_pose(self, t: float) -> np.ndarray:
        """World-from-vehicle 4x4 at time ``t``: on the ground, pitched and rolled with its slope."""
        x, y, yaw = self.ego_path.planar_pose(t)
        h = self.ground_height
        s, c = (float(v) for v in detmath.sincos(yaw))
        d = 1.5
        xs = np.array([x, x + d * c, x - d * c, x - d * s, x + d * s])
        ys = np.array([y, y + d * s, y - d * s, y + d * c, y - d * c])
        z = h(xs, ys)
        pitch = -float(detmath.atan2(z[1] - z[2], 2 * d))
        roll = float(detmath.atan2(z[4] - z[3], 2 * d))
        return detmath.matrix(detmath.rotation_zyx(yaw, pitch, roll), (x, y, z[0]))

    def actor_meshes_at(self, t: float) -> list[Mesh]:
        return [a.mesh_at(t, self.ground_height) for a in self.actors]
