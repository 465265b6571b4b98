"""Street scenes: a KITTI-like residential street, a highway and an Argoverse-like city block.

Coordinates: the ego vehicle drives along +x on the right-hand lane (y < 0) starting at x = 0;
the road is centred on y = 0. Every random choice comes from ``rng``, so a seed fixes the scene.
"""

from __future__ import annotations

import numpy as np

from dynbench.datasets.simulator import detmath, meshes, street
from dynbench.datasets.simulator.actors import BUS, CAR, CYCLIST, PEDESTRIAN, TRUCK, VAN, make_actor
from dynbench.datasets.simulator.scene import Scene
from dynbench.datasets.simulator.trajectories import Path, straight


def gentle_ground(x, y):
    """Road level with the small undulations of a real street (a few cm)."""
    return 0.04 * detmath.sin(np.asarray(x, dtype=np.float64) / 23.0) + 0.03 * detmath.cos(np.asarray(y, dtype=np.float64) / 17.0 + np.asarray(x, dtype=np.float64) / 41.0)


class _Ids:
    def __init__(self) -> None:
        self.n = 0

    def __call__(self) -> int:
        self.n += 1
        return self.n - 1


def kitti_urban(rng: np.random.Generator) -> Scene:
    """A residential street (KITTI 00-like): houses, parked cars, trees, poles, light traffic."""
    h = gentle_ground
    parts = [street.ground((-80, 240), (-70, 70), h, 5.5, 9.0)]
    parts += street.curb_strips((-80, 240), 5.5, 9.0, h)
    for side in (-1, 1):
        parts += street.buildings(rng, (-70, 230), side, 10.5, h)
        parts += street.tree_row(rng, (-60 + 4 * side, 225), side * 7.2, 11.0, h)
        parts += street.pole_row(rng, (-55 + 15 * side, 225), side * 6.0, 32.0, h)
        parts += street.parked_cars(rng, (-60, 215), side * 4.5, h, fill=0.55)
    ids = _Ids()
    actors = [
        # A car ahead in the ego lane at the ego's speed: still in the sensor frame, a ghost
        # trail in the map (the classic KITTI case).
        make_actor(ids(), CAR, straight(rng.uniform(45, 55), -1.75, 400, 8.0)),
    ]
    # Oncoming traffic: one car, and a van far down the street near the end.
    actors.append(make_actor(ids(), CAR, straight(rng.uniform(150, 200), 1.75, -200, rng.uniform(8.5, 11.0), start_time=rng.uniform(0, 2))))
    actors.append(make_actor(ids(), VAN, straight(rng.uniform(280, 300), 1.75, -200, rng.uniform(8.5, 10.0), start_time=rng.uniform(0, 2))))
    actors.append(make_actor(ids(), CYCLIST, straight(rng.uniform(80, 100), 2.9, -100, rng.uniform(4.0, 5.5))))
    for k in range(3):  # pedestrians on the pavement
        side = -1 if k % 2 == 0 else 1
        x0 = rng.uniform(10, 90)
        sign = 1 if rng.random() < 0.5 else -1
        actors.append(make_actor(ids(), PEDESTRIAN, straight(x0, side * rng.uniform(7.8, 8.5), x0 + sign * 60, rng.uniform(1.1, 1.5))))
    # Someone waits at the kerb, then crosses behind the ego vehicle (still, then moving).
    cx = rng.uniform(18, 24)
    actors.append(make_actor(ids(), PEDESTRIAN, Path(((cx, -7.5), (cx, 7.5), (cx + 30, 7.8)), 1.3, start_time=5.0)))
    ego = straight(0.0, -1.75, 300.0, 8.0)
    return Scene(meshes.merge(parts), actors, h, ego, "residential street")


#: Cross-fall of a motorway carriageway in the straight (German RAA: 2.5 %, KITTI drives in
#: Karlsruhe): each carriageway falls away from the central strip so that rain runs off.
HIGHWAY_CROSS_FALL = 0.025


def kitti_highway(rng: np.random.Generator) -> Scene:
    """A highway: three lanes each way, guard rails, little structure, long ground that falls
    2.5 % from a flat 4 m central strip to 14 m out (the roof profile of a real motorway)."""
    def h(x, y):
        across = np.clip(np.abs(np.asarray(y, dtype=np.float64)), 2.0, 14.0) - 2.0
        return 0.02 * detmath.sin(np.asarray(x, dtype=np.float64) / 60.0) - HIGHWAY_CROSS_FALL * across

    # The profile's two bends (|y| = 2 and 14 m) lie on grid lines of the 4 m ground mesh, so the
    # mesh is the height field itself across the road.
    parts = [street.ground((-160, 560), (-90, 90), h, 11.5, 13.0, cell=4.0)]
    for side in (-1, 1):
        for x0 in range(-150, 550, 50):  # guard rail segments, on the ground they stand on
            z = float(h(np.array([x0 + 25.0]), np.array([side * 12.3]))[0])
            parts.append(meshes.box((x0 + 25, side * 12.3, z + 0.55), (50.0, 0.15, 0.5), material="fence"))
            for xp in range(x0, x0 + 50, 4):
                parts.append(meshes.box((xp, side * 12.3, z + 0.25), (0.12, 0.12, 0.6), material="fence"))
        parts += street.pole_row(rng, (-140 + 30 * side, 540), side * 13.5, 60.0, h)
        for _ in range(10):  # scattered trees and a few distant buildings
            x = rng.uniform(-140, 540)
            y = side * rng.uniform(22, 60)
            parts += street.tree(rng, x, y, float(h(np.array([x]), np.array([y]))[0]))
        parts += street.buildings(rng, (-100, 540), side, 55.0, h, gap_chance=0.8)
    ids = _Ids()
    actors = [make_actor(ids(), TRUCK, straight(rng.uniform(80, 90), -8.75, 1000, 21.0))]
    for lane, speed_rng in ((-1.75, (27, 31)), (-8.75, (23, 26))):
        for k in range(2):
            actors.append(make_actor(ids(), CAR, straight(rng.uniform(-60, 80) + k * 90, lane, 1500, rng.uniform(*speed_rng))))
    for lane in (1.75, 5.25, 8.75):
        for k in range(2):
            actors.append(make_actor(ids(), CAR if rng.random() < 0.8 else VAN,
                                     straight(rng.uniform(350, 550), lane, -900, rng.uniform(25, 32), start_time=k * 6.0 + rng.uniform(0, 3))))
    ego = straight(0.0, -5.25, 1000.0, 25.0)
    return Scene(meshes.merge(parts), actors, h, ego, "highway")


def av2_city(rng: np.random.Generator) -> Scene:
    """A dense city block with an intersection, many pedestrians, poles and trees, a bus and a truck."""
    h = gentle_ground
    xc = 45.0  # the cross street's centre line
    parts = [street.ground((-90, 170), (-110, 110), h, 7.0, 11.0, cross_street_x=xc)]
    gap = [(xc - 11.0, xc + 11.0)]
    parts += street.curb_strips((-90, 170), 7.0, 11.0, h, gaps=gap)
    for side in (-1, 1):
        # the cross street's pavements
        for y0, y1 in ((-110, -11.0), (11.0, 110)):
            cy = (y0 + y1) / 2
            parts.append(meshes.box((xc + side * 9.0, cy, -0.025), (4.0, y1 - y0, 0.35), material="sidewalk"))
        parts += street.buildings(rng, (-85, 165), side, 12.0, h, floors=(4, 10), gap_chance=0.1, keep_clear=[(xc - 14, xc + 14)])
        parts += street.tree_row(rng, (-80, 160), side * 9.8, 9.0, h, skip=0.3)
        parts += street.pole_row(rng, (-80 + 6 * side, 160), side * 7.6, 18.0, h)
        parts += street.parked_cars(rng, (-70, xc - 14), side * 6.0, h, fill=0.4)
        parts += street.parked_cars(rng, (xc + 14, 150), side * 6.0, h, fill=0.4)
        for y in np.arange(16, 100, 9.0):  # trees and poles along the cross street
            parts += street.tree(rng, xc + side * 9.8, side * y, float(h(np.array([xc]), np.array([y]))[0]))
    ids = _Ids()
    actors = [
        make_actor(ids(), BUS, straight(rng.uniform(160, 190), 5.25, -200, rng.uniform(6.0, 8.0))),
        make_actor(ids(), TRUCK, Path(((xc + 3.5, -30.0), (xc + 3.5, 200.0)), 9.0)),
        make_actor(ids(), CAR, straight(rng.uniform(20, 26), -1.75, 400, 5.0)),
        make_actor(ids(), CAR, straight(rng.uniform(130, 160), 1.75, -200, rng.uniform(7, 9), start_time=3.0)),
        make_actor(ids(), CAR, Path(((xc - 3.5, 90.0), (xc - 3.5, -200.0)), 8.0, start_time=8.0)),
    ]
    for k in range(2):
        actors.append(make_actor(ids(), CYCLIST, straight(rng.uniform(-30, 10), -5.8, 300, rng.uniform(4.5, 6.0), start_time=k * 3.0)))
    for k in range(12):  # pedestrians on every pavement, some crossing at the corners
        if k < 7:
            side = -1 if k % 2 == 0 else 1
            x0 = rng.uniform(-20, 110)
            sign = 1 if rng.random() < 0.5 else -1
            path = straight(x0, side * rng.uniform(8.3, 10.5), x0 + sign * 40, rng.uniform(1.0, 1.6))
        elif k < 10:
            sx = -1 if k % 2 == 0 else 1
            y0 = rng.uniform(14, 60) * (1 if rng.random() < 0.5 else -1)
            path = Path(((xc + sx * 9.0, y0), (xc + sx * 9.0, -y0)), rng.uniform(1.1, 1.5))
        else:  # crossing the main street on the far crosswalk
            path = Path(((xc + 12.5, -9.0 * (1 if k == 10 else -1)), (xc + 12.5, 9.0 * (1 if k == 10 else -1)), (xc + 40, 9.5 * (1 if k == 10 else -1))), 1.3, start_time=rng.uniform(0, 4))
        actors.append(make_actor(ids(), PEDESTRIAN, path))
    ego = straight(0.0, -1.75, 300.0, 5.0)
    return Scene(meshes.merge(parts), actors, h, ego, "city intersection")
