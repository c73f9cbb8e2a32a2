"""The FPV camera: a pinhole with the rig's MultiSense intrinsics, ray cast per pixel.

Each image column is one fan (the column's rays lie in a plane through the optical centre
that contains the image's y axis), so the terrain is found by the same profile search as the
lidar's, and obstacles by analytic tests; the nearest hit is drawn (depth ordering). Colour:
ground albedo (surface colour with texture) or the obstacle part's colour, Lambert-shaded by
a fixed sun, blended into haze with distance; misses show a sky gradient.
"""

import numpy as np

from piaug_nav.core.rig import CameraConfig
from piaug_nav.core.sim import raycast
from piaug_nav.core.sim.config import CameraSimConfig
from piaug_nav.core.sim.kinematics import Snapshot
from piaug_nav.core.sim.messages import CameraImage
from piaug_nav.core.sim.sensors import period_ns
from piaug_nav.core.sim.world import World

ALBEDO = {raycast.TRUNK: (92, 68, 48), raycast.CANOPY: (46, 92, 38),
          raycast.STONE: (126, 122, 116)}
HORIZON, ZENITH = np.array([205.0, 215.0, 228.0]), np.array([105.0, 145.0, 205.0])


class Camera:
    """Renders rgb8 images of the world from the vehicle's pose."""

    needs_forces = False

    def __init__(self, config: CameraSimConfig, rig: CameraConfig, world: World) -> None:
        self.config, self.rig, self.world, self.topic = config, rig, world, config.topic
        self.period_ns = period_ns(config.rate_hz)
        width, height = rig.size
        k = rig.intrinsics()
        x0 = (np.arange(width) - k[0, 2]) / k[0, 0]
        yv = (np.arange(height) - k[1, 2]) / k[1, 1]
        norm = np.hypot(x0, 1.0)
        # Optical frame: a = (x0, 0, 1)/|.|, up k = (0, -1, 0); ray (x0, yv, 1) = a + tau k.
        self.forward_o = np.stack([x0 / norm, np.zeros(width), 1.0 / norm], axis=1)
        self.tau = -yv[None, :] / norm[:, None]  # (W, H)
        self.rot_vo = rig.rotation_vehicle_from_optical()
        self.mount = rig.position()
        self.intrinsics = k
        self.sun = np.array([np.cos(config.sun_elevation) * np.cos(config.sun_azimuth),
                             np.cos(config.sun_elevation) * np.sin(config.sun_azimuth),
                             np.sin(config.sun_elevation)])
        albedo = np.zeros((5, 3))
        for kind, rgb in ALBEDO.items():
            albedo[kind] = rgb
        self.albedo = albedo

    def render(self, snap: Snapshot, rng: np.random.Generator) -> CameraImage:
        """Return the image seen from ``snap``."""
        cfg = self.config
        rot = snap.rotation @ self.rot_vo  # optical -> world
        origin = snap.position + snap.rotation @ self.mount
        width = len(self.forward_o)
        fans = raycast.Fans(np.tile(origin, (width, 1)), self.forward_o @ rot.T,
                            np.tile(-rot[:, 1], (width, 1)), self.tau)
        hits = raycast.cast(self.world, fans, cfg.max_range)
        color = self.albedo[hits.kind]
        ground = hits.kind == raycast.GROUND
        if ground.any():
            color[ground] = self.world.color_at(hits.point[ground][:, :2])
        color = color.astype(np.float32)
        if (hits.kind >= raycast.TRUNK).any():
            tint = 0.85 + 0.3 * ((hits.index * 0.6180339887) % 1.0)  # per-obstacle variation
            color = np.where((hits.kind >= raycast.TRUNK)[..., None], color * tint[..., None],
                             color)
        light = 0.45 + 0.75 * np.clip(hits.normal @ self.sun, 0.0, 1.0).astype(np.float32)
        up = np.clip(hits.direction[..., 2], 0.0, 1.0)[..., None]
        sky = HORIZON + (ZENITH - HORIZON) * np.sqrt(up)
        haze = np.exp(-hits.distance / cfg.fog_distance).astype(np.float32)[..., None]
        shaded = color * (light[..., None] * haze) + sky.astype(np.float32) * (1.0 - haze)
        image = shaded + cfg.pixel_noise * rng.standard_normal(shaded.shape, dtype=np.float32)
        image = np.clip(image, 0, 255).astype(np.uint8).transpose(1, 0, 2)  # (H, W, 3)
        return CameraImage(np.ascontiguousarray(image), cfg.frame_id, self.intrinsics)
