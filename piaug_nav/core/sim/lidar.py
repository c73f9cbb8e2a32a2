"""A spinning 32-beam lidar (Velodyne UltraPuck-like) with motion during the sweep.

Beams are evenly spread over the rig's vertical field of view (ring 0 = lowest). The head
spins clockwise seen from above (as a Velodyne does), starting behind the vehicle; column c
fires at ``stamp + c * period / azimuth_steps`` from the sensor pose at that instant (the
vehicle moves up to ~0.7 m during one sweep at 7 m/s, as on the real vehicle), so the cloud
is not motion-compensated, like a raw driver cloud. Points are in the lidar frame at their
firing time (axes of the vehicle frame; mount in ``rig.LidarConfig``); ``time`` is seconds
since the stamp. Range noise is Gaussian; returns drop out at random, beyond range, below
the minimum range and more often at grazing incidence.
"""

import numpy as np

from piaug_nav.core.rig import LidarConfig
from piaug_nav.core.sim import raycast
from piaug_nav.core.sim.config import LidarSimConfig
from piaug_nav.core.sim.kinematics import PoseTrack
from piaug_nav.core.sim.messages import LidarScan, VELODYNE_DTYPE
from piaug_nav.core.sim.sensors import period_ns
from piaug_nav.core.sim.world import World

# Reflectivity (0..1) of obstacle parts; the ground's comes from WorldConfig.reflectivity.
REFLECTIVITY = {raycast.TRUNK: 0.3, raycast.CANOPY: 0.5, raycast.STONE: 0.45}


class Lidar:
    """Ray-cast lidar sweeps; see the module docstring."""

    needs_forces = False

    def __init__(self, config: LidarSimConfig, rig: LidarConfig, world: World) -> None:
        self.config, self.rig, self.world, self.topic = config, rig, world, config.topic
        self.period_ns = period_ns(rig.rate_hz)
        self.elevation = np.radians(np.linspace(rig.vertical_min_deg, rig.vertical_max_deg,
                                                rig.beams))
        steps = config.azimuth_steps
        self.azimuth = np.pi - 2 * np.pi * np.arange(steps) / steps  # clockwise from behind
        self.offsets_ns = (np.arange(steps) * (self.period_ns / steps)).astype(np.int64)
        c, s = np.cos(self.azimuth), np.sin(self.azimuth)
        self.forward_l = np.stack([c, s, np.zeros(steps)], axis=1)  # (F, 3) lidar frame
        ce, se = np.cos(self.elevation), np.sin(self.elevation)
        self.dirs_l = np.stack([ce[None] * c[:, None], ce[None] * s[:, None],
                                np.broadcast_to(se, (steps, rig.beams))], axis=-1)
        reflect = np.zeros(5)
        for kind, value in REFLECTIVITY.items():
            reflect[kind] = value
        self.reflect = reflect

    def sweep(self, stamp_ns: int, track: PoseTrack, rng: np.random.Generator) -> LidarScan:
        """Return the sweep that started at ``stamp_ns`` (the track must cover its period)."""
        cfg, rig = self.config, self.rig
        positions, rotations = track.interpolate(stamp_ns + self.offsets_ns)
        mount = np.array([rig.x, rig.y, rig.z])
        origins = positions + rotations @ mount
        forward = np.einsum('fij,fj->fi', rotations, self.forward_l)
        up = rotations[:, :, 2]
        hits = raycast.cast(self.world, raycast.Fans(origins, forward, up,
                                                     np.tan(self.elevation)), rig.max_range)
        rng_noise = rng.standard_normal(hits.distance.shape)
        keep_draw = rng.random(hits.distance.shape)
        distance = hits.distance + cfg.range_noise * rng_noise
        incidence = np.abs(np.einsum('frc,frc->fr', hits.direction, hits.normal))
        keep = np.isfinite(hits.distance) & (distance >= cfg.min_range)
        keep &= distance <= rig.max_range
        keep &= keep_draw >= cfg.dropout + 0.3 * (incidence < 0.05)
        reflect = self.reflect[hits.kind]
        ground = hits.kind == raycast.GROUND
        if ground.any():
            surf = self.world.surface_at(hits.point[ground][:, :2])
            reflect[ground] = np.asarray(self.world.config.reflectivity)[surf]
        intensity = 255.0 * reflect * (0.3 + 0.7 * incidence)
        intensity += cfg.intensity_noise * rng.standard_normal(intensity.shape)
        cols, beams = np.nonzero(keep)  # column-major: the firing order
        points = np.empty(len(cols), VELODYNE_DTYPE)
        xyz = self.dirs_l[cols, beams] * distance[cols, beams, None]
        points['x'], points['y'], points['z'] = xyz[:, 0], xyz[:, 1], xyz[:, 2]
        points['intensity'] = np.clip(intensity[cols, beams], 0.0, 255.0)
        points['ring'] = beams
        points['time'] = self.offsets_ns[cols] * 1e-9
        return LidarScan(points, cfg.frame_id)
