"""Export a simulated sequence as an Argoverse-2-style sensor log (for converter tests).

Layout, as an AV2 sensor-dataset log folder::

    sensors/lidar/<timestamp_ns>.feather        one sweep of the whole rig, in the ego-vehicle
                                                frame: x y z (float16, as published), intensity
                                                (uint8), laser_number (uint8: 0-31 up_lidar,
                                                32-63 down_lidar), offset_ns (uint32)
    city_SE3_egovehicle.feather                 timestamp_ns, qw qx qy qz, tx_m ty_m tz_m
    calibration/egovehicle_SE3_sensor.feather   sensor_name, qw qx qy qz, tx_m ty_m tz_m
    annotations.feather                         timestamp_ns, track_uuid, category, length_m,
                                                width_m, height_m, qw qx qy qz, tx_m ty_m tz_m
                                                (cuboid centre in the ego frame),
                                                num_interior_pts

Every actor with at least one return in a sweep gets a cuboid; track uuids are derived from the
preset, seed and actor id (uuid5), so they are stable. Parked cars are static scenery here and
are not annotated.
"""

from __future__ import annotations

import uuid
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.feather as feather

from dynbench.datasets.simulator import detmath
from dynbench.datasets.simulator.atomic import atomic_folder
from dynbench.datasets.simulator.generate import Simulation

_TRACK_NAMESPACE = uuid.UUID("6f1c1d3e-52a4-4e55-9a4b-0d1d2c1e5a71")
SWEEP_PERIOD_NS = 100_000_000


def _ns(t: float) -> int:
    return int(round(t * 1e9))


def _pose_columns(mats: list[np.ndarray]) -> dict[str, pa.Array]:
    vecs = np.array([detmath.pose_vector(m) for m in mats]).reshape(-1, 7)
    names = ("tx_m", "ty_m", "tz_m", "qw", "qx", "qy", "qz")
    return {n: pa.array(vecs[:, i], pa.float64()) for i, n in enumerate(names)}


def _write(table: dict[str, pa.Array], path: Path) -> None:
    feather.write_feather(pa.table(table), path, compression="uncompressed")


def export_av2(sim: Simulation, out_dir: str | Path, overwrite: bool = False) -> Path:
    seq = sim.sequence
    offsets = seq.frame_offsets()
    rig = list(sim.preset.rig)
    laser_base = {m.name: 32 * i for i, m in enumerate(rig)}
    with atomic_folder(out_dir, overwrite) as tmp:
        (tmp / "sensors" / "lidar").mkdir(parents=True)
        (tmp / "calibration").mkdir()
        ego_rows: dict[int, np.ndarray] = {}
        ann: dict[str, list] = {k: [] for k in ("timestamp_ns", "track_uuid", "category", "length_m", "width_m",
                                                "height_m", "qw", "qx", "qy", "qz", "tx_m", "ty_m", "tz_m", "num_interior_pts")}
        by_id = {a.actor_id: a for a in sim.scene.actors}
        for sweep in np.unique(sim.sweep):
            frames = np.flatnonzero(sim.sweep == sweep)
            ts = _ns(float(seq.timestamps[frames[0]]))
            # The ego pose the log reports: the first sensor's reported pose, back through its mount.
            city_from_ego = detmath.matmul(detmath.pose_matrix(seq.poses[frames[0]]), detmath.invert(sim.mounts[frames[0]].vehicle_from_sensor))
            ego_from_city = detmath.invert(city_from_ego)
            ego_rows[ts] = city_from_ego
            cols = {k: [] for k in ("x", "y", "z", "intensity", "laser_number", "offset_ns")}
            actor_counts: dict[int, int] = {}
            for f in frames:
                fr = seq.frames[f]
                world = np.stack([fr["x"], fr["y"], fr["z"]], axis=1)
                ego = detmath.apply(ego_from_city, world)
                local = detmath.apply(detmath.invert(detmath.pose_matrix(seq.poses[f])), world)
                azimuth = np.mod(detmath.atan2(local[:, 1], local[:, 0]), 2 * detmath.PI)
                cols["x"].append(ego[:, 0]), cols["y"].append(ego[:, 1]), cols["z"].append(ego[:, 2])
                cols["intensity"].append(np.round(fr["intensity"] * 255).astype(np.uint8))
                cols["laser_number"].append((sim.beams[f] + laser_base[sim.mounts[f].name]).astype(np.uint8))
                cols["offset_ns"].append((azimuth / (2 * detmath.PI) * SWEEP_PERIOD_NS).astype(np.uint32))
                ids, counts = np.unique(seq.point_annotations["actor_id"][offsets[f]:offsets[f + 1]], return_counts=True)
                for i, c in zip(ids, counts):
                    if i >= 0:
                        actor_counts[int(i)] = actor_counts.get(int(i), 0) + int(c)
            table = {k: np.concatenate(v) for k, v in cols.items()}
            _write({
                "x": pa.array(table["x"].astype(np.float16)), "y": pa.array(table["y"].astype(np.float16)),
                "z": pa.array(table["z"].astype(np.float16)), "intensity": pa.array(table["intensity"]),
                "laser_number": pa.array(table["laser_number"]), "offset_ns": pa.array(table["offset_ns"]),
            }, tmp / "sensors" / "lidar" / f"{ts}.feather")
            t = float(sim.times[sweep])
            for aid in sorted(actor_counts):
                actor = by_id[aid]
                length, width, height = actor.kind.size
                centre = detmath.matmul(actor.world_from_body(t, sim.scene.ground_height), detmath.matrix(np.eye(3), (0, 0, height / 2)))
                ego_from_obj = detmath.matmul(ego_from_city, centre)
                v = detmath.pose_vector(ego_from_obj)
                for k, val in zip(("tx_m", "ty_m", "tz_m", "qw", "qx", "qy", "qz"), v):
                    ann[k].append(float(val))
                ann["timestamp_ns"].append(ts)
                ann["track_uuid"].append(str(uuid.uuid5(_TRACK_NAMESPACE, f"{sim.preset.name}/{seq.metadata['seed']}/{aid}")))
                ann["category"].append(actor.kind.av2_category)
                ann["length_m"].append(length), ann["width_m"].append(width), ann["height_m"].append(height)
                ann["num_interior_pts"].append(actor_counts[aid])
        stamps = sorted(ego_rows)
        _write({"timestamp_ns": pa.array(stamps, pa.int64()), **_reorder(_pose_columns([ego_rows[s] for s in stamps]))},
               tmp / "city_SE3_egovehicle.feather")
        _write({"sensor_name": pa.array([m.name for m in rig], pa.string()),
                **_reorder(_pose_columns([m.vehicle_from_sensor for m in rig]))},
               tmp / "calibration" / "egovehicle_SE3_sensor.feather")
        types = {"timestamp_ns": pa.int64(), "track_uuid": pa.string(), "category": pa.string(), "num_interior_pts": pa.int64()}
        _write({k: pa.array(v, types.get(k, pa.float64())) for k, v in ann.items()}, tmp / "annotations.feather")
    return Path(out_dir)


def _reorder(cols: dict[str, pa.Array]) -> dict[str, pa.Array]:
    # AV2's own column order: the rotation first, then the translation.
    return {k: cols[k] for k in ("qw", "qx", "qy", "qz", "tx_m", "ty_m", "tz_m")}
