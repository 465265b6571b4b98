"""Focused scenes for the failure cases of the seed paper's Fig. 2 and Fig. 3."""

from __future__ import annotations

import numpy as np

from dynbench.datasets.simulator import detmath, meshes, street
from dynbench.datasets.simulator.actors import BUS, CAR, CYCLIST, PEDESTRIAN, TRUCK, make_actor
from dynbench.datasets.simulator.layout_streets import gentle_ground
from dynbench.datasets.simulator.scene import Scene
from dynbench.datasets.simulator.trajectories import Path, straight


def sloped_ground(rng: np.random.Generator) -> Scene:
    """Fig. 2a/2b: a road that climbs a hill onto a long plateau, so the upper beams meet the
    far ground at grazing angles; plus the usual share of returns below the ground."""
    rise = rng.uniform(4.0, 6.0)

    def h(x, y):
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        ramp = np.clip((x - 30.0) / 60.0, 0.0, 1.0)
        ramp = ramp * ramp * (3 - 2 * ramp)  # smooth start and end of the slope
        return rise * ramp + 0.02 * np.abs(y) + 0.05 * detmath.sin(y / 9.0)

    parts = [street.ground((-60, 330), (-90, 90), h, 4.0, 6.0, cell=2.0)]
    for side in (-1, 1):
        parts += street.pole_row(rng, (-40 + 20 * side, 300), side * 6.5, 35.0, h)
        parts += street.buildings(rng, (-50, 25), side, 12.0, h, gap_chance=0.5)
        for _ in range(6):
            x, y = rng.uniform(100, 300), side * rng.uniform(15, 70)
            parts += street.tree(rng, x, y, float(h(np.array([x]), np.array([y]))[0]))
    actors = [
        make_actor(0, CAR, straight(rng.uniform(25, 35), -1.75, 600, 6.0)),
        make_actor(1, CAR, straight(rng.uniform(160, 220), 1.75, -200, 11.0, start_time=rng.uniform(0, 3))),
        make_actor(2, PEDESTRIAN, straight(rng.uniform(5, 20), 5.0, 80, 1.3)),
    ]
    ego = straight(0.0, -1.75, 200.0, 4.0)
    return Scene(meshes.merge(parts), actors, h, ego, "hill onto a plateau")


def open_sky(rng: np.random.Generator) -> Scene:
    """Fig. 2c: moving objects with nothing behind them; rays through them end in the sky (or
    past the sensor's range), so no later ray ever passes through and clears them."""
    h = gentle_ground
    parts = [street.ground((-60, 160), (-60, 60), h, 4.0, 6.0, cell=2.0)]
    parts += street.pole_row(rng, (-40, 150), -6.5, 40.0, h)
    actors = [
        make_actor(0, BUS, straight(rng.uniform(70, 90), 1.75, -200, rng.uniform(5, 7))),
        make_actor(1, CAR, straight(rng.uniform(15, 22), -1.75, 400, 3.0)),
        make_actor(2, CYCLIST, straight(rng.uniform(-30, -10), 3.0, 300, 5.0)),
    ]
    for k in range(4):
        x0, y0 = rng.uniform(5, 50), rng.uniform(8, 20) * (1 if k % 2 else -1)
        actors.append(make_actor(3 + k, PEDESTRIAN, Path(((x0, y0), (x0 + rng.uniform(-15, 15), y0 + rng.uniform(-4, 4))), 1.2)))
    ego = straight(0.0, -1.75, 200.0, 2.5)
    return Scene(meshes.merge(parts), actors, h, ego, "open field")


def tree_pedestrians(rng: np.random.Generator) -> Scene:
    """Fig. 3a: pedestrians walking under low tree canopies, so a height cap that ignores the
    highest points of a cell misses them. The canopy starts at 1.9 m, just above the people
    (1.75 m): an HDL-64E at 1.73 m looks up at most 2 deg, so it sees a canopy's underside only
    from (bottom - 1.73 m) / tan 2 deg away, 4.9 m here; at 2.1 m that was 10.6 m, farther than
    the pavement is from the road, and the canopy never shared a bin with the people in a scan."""
    h = gentle_ground
    parts = [street.ground((-60, 160), (-60, 60), h, 4.0, 10.0, cell=2.0)]
    parts += street.curb_strips((-60, 160), 4.0, 10.0, h)
    for side in (-1, 1):
        parts += street.tree_row(rng, (-40, 150), side * 7.0, 7.0, h, skip=0.0, canopy_bottom=1.9)
        parts += street.buildings(rng, (-50, 150), side, 12.0, h)
    actors = []
    for k in range(8):
        side = -1 if k % 2 == 0 else 1
        x0 = rng.uniform(-5, 45)
        sign = 1 if rng.random() < 0.5 else -1
        actors.append(make_actor(k, PEDESTRIAN, straight(x0, side * rng.uniform(6.4, 7.6), x0 + sign * 40, rng.uniform(0.9, 1.4))))
    ego = straight(0.0, -1.75, 200.0, 3.0)
    return Scene(meshes.merge(parts), actors, h, ego, "tree-lined pavement")


def large_truck(rng: np.random.Generator) -> Scene:
    """Fig. 2c/3b: large trucks next to the ego vehicle, a wall on one side only, so only some
    truck hits are later cleared by hits on the wall; and taller than any height cap."""
    h = gentle_ground
    parts = [street.ground((-80, 200), (-60, 60), h, 7.5, 10.0, cell=2.0)]
    parts += street.curb_strips((-80, 200), 7.5, 10.0, h)
    parts.append(street.wall(-70, 11.0, 190, 11.0, 5.0, material="building"))
    parts += street.pole_row(rng, (-60, 190), -8.5, 30.0, h)
    actors = [
        make_actor(0, TRUCK, straight(rng.uniform(40, 50), 5.25, 500, 4.0)),
        make_actor(1, TRUCK, straight(rng.uniform(90, 130), 1.75, -300, rng.uniform(7, 9))),
        make_actor(2, CAR, straight(rng.uniform(20, 30), -1.75, 400, 6.0)),
    ]
    ego = straight(0.0, -1.75, 200.0, 6.0)
    return Scene(meshes.merge(parts), actors, h, ego, "trucks beside a wall")
