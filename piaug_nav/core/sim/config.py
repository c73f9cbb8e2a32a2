"""Simulator configuration: every parameter, its default and where the default comes from.

Sources are marked [SRC] (a public spec or TARTANDRIVE.md), [LAB] (fitted or used by the
TartanDrive group on the real Viking), [ASSUMED] (our engineering estimate; no source gives
it). The defaults were fixed before any method was compared on simulated data and are never
tuned to make one look better (DESIGN.md "Honesty of the simulator"). ``docs/simulator.md``
explains the model. The root is ``SimConfig``; ``params/sim.yaml`` (node ``sim_node``) names
what a user changes and every run's metadata YAML (all values) is a valid parameter file.
"""

import dataclasses
import math
from typing import Tuple

from piaug_nav.core.rig import CameraConfig, LidarConfig

SURFACES = ('grass', 'dirt', 'mud', 'gravel')  # surface ids 0..3 in this order


@dataclasses.dataclass(frozen=True)
class VehicleParams:
    """Yamaha Viking-like truth model (single track, Pacejka tyres, 3-D terrain)."""

    mass: float = 850.0  # kg: ~700 kg curb [SRC spec sheets, approx.] + kit, driver [ASSUMED]
    wheelbase: float = 2.1  # m [SRC 84 in quoted by a 2014 review; another says 1.88 m]
    cg_to_rear: float = 0.945  # m: 45 % of the load on the front axle [ASSUMED]
    cg_height: float = 0.6  # m [ASSUMED] (0.30 m ground clearance [SRC], seats, engine)
    track: float = 1.3  # m: 1.57 m overall width minus one tyre width [ASSUMED]
    yaw_inertia: float = 850.0  # kg m^2: uniform 3.1 x 1.57 m box [ASSUMED]
    wheel_radius: float = 0.3175  # m: 25 in tyres (25x8-12 front, 25x10-12 rear) [SRC]
    # Tyres: simplified Pacejka magic formula per axle, D = mu Fz, B = k / (C mu).
    cornering_stiffness_front: float = 5.5  # 1/rad per unit load [ASSUMED, low-pressure ATV]
    cornering_stiffness_rear: float = 7.0  # 1/rad: wider rear tyres -> understeer [ASSUMED]
    pacejka_c: float = 1.4  # shape factor, typical lateral value [SRC Pacejka 2012]
    pacejka_e: float = 0.0  # curvature factor [ASSUMED]
    slip_min_speed: float = 1.0  # m/s: slip-angle denominator floor at low speed [ASSUMED]
    # Driveline: CVT engine as a power limit with a traction-side force cap.
    max_power: float = 20000.0  # W at the wheels: 686 cc single, ~30 kW crank [ASSUMED]
    max_drive_force: float = 5000.0  # N at low speed, ~0.6 g: traction-limited 4WD [ASSUMED]
    front_drive_split: float = 0.5  # 4WD engaged [ASSUMED]
    engine_brake: float = 100.0  # N s/m: engine drag ~ speed; ~ the lab's K_b * mass [LAB]
    max_brake_force: float = 6000.0  # N, the human's brake pedal (no by-wire brake) [ASSUMED]
    front_brake_split: float = 0.6  # [ASSUMED, typical brake bias]
    throttle_engage: float = 0.1  # CVT engagement dead band of the pedal [ASSUMED]
    drag_area: float = 2.0  # m^2: Cd ~0.8 x 2.5 m^2 frontal area, open cab [ASSUMED]
    air_density: float = 1.2  # kg/m^3 [SRC ISA near sea level]
    rolling_sign_speed: float = 0.2  # m/s: smooth sign of the rolling resistance [ASSUMED]
    pitch_lag: float = 0.1  # s: load transfer follows the body's pitch response [ASSUMED]
    # Actuators (drive-by-wire).
    throttle_delay: float = 0.5  # s [LAB mppi_throttle_delay 0.5 s]
    throttle_lag: float = 0.2  # s: Dynamixel pedal servo plus engine response [ASSUMED]
    steer_gain: float = -0.52  # rad per unit steer command [LAB, sign per conventions.md]
    max_steer: float = 0.52  # rad: 415 Talon units = 30 deg [LAB]
    steer_rate: float = 0.4  # rad/s: slew limit [LAB 0.3-0.45 rad/s]
    steer_lag: float = 0.25  # s: servo time constant [ASSUMED]

    def __post_init__(self) -> None:
        if not 0.0 < self.cg_to_rear < self.wheelbase:
            raise ValueError('cg_to_rear must lie inside the wheelbase')
        positive = ('mass', 'wheelbase', 'track', 'yaw_inertia', 'wheel_radius', 'max_power',
                    'max_drive_force', 'steer_rate', 'steer_lag', 'throttle_lag', 'pitch_lag',
                    'cornering_stiffness_front', 'cornering_stiffness_rear', 'pacejka_c')
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(f'{name} must be positive')
        if self.throttle_delay < 0 or not 0 <= self.front_drive_split <= 1:
            raise ValueError('throttle_delay >= 0 and front_drive_split in [0, 1] required')


@dataclasses.dataclass(frozen=True)
class WorldConfig:
    """Procedural terrain, surface patches and obstacles (seeded)."""

    seed: int = -1  # -1 = the run's seed
    size: float = 300.0  # m, square, centred on the origin
    resolution: float = 0.25  # m between height nodes
    max_slope: float = 0.3  # rad, 99.5th percentile of the hill slopes (before bumps)
    hill_wavelength: Tuple[float, float] = (40.0, 120.0)  # m, band of the hills
    hilly_fraction: float = 0.55  # share of the area with hills (the rest is flat)
    flat_radius: float = 40.0  # m around the origin kept flat (figure-8 course, start)
    roughness: float = 0.02  # m, std of the small bumps (0.5-3 m wavelength)
    # Surfaces in SURFACES order: grass, dirt, mud, gravel.
    surface_share: Tuple[float, ...] = (0.45, 0.3, 0.1, 0.15)
    # Coefficient of adhesion and of rolling resistance: within the ranges tabulated for
    # off-road soils by J. Y. Wong, Theory of Ground Vehicles (values chosen there) [ASSUMED].
    friction: Tuple[float, ...] = (0.55, 0.7, 0.35, 0.6)
    rolling_resistance: Tuple[float, ...] = (0.07, 0.05, 0.15, 0.035)
    colors: Tuple[int, ...] = (70, 112, 45, 122, 96, 66, 74, 58, 44, 140, 134, 124)  # RGB x 4
    reflectivity: Tuple[float, ...] = (0.35, 0.25, 0.1, 0.3)  # lidar intensity / 255
    patch_wavelength: float = 40.0  # m, typical surface patch size
    trees_per_hectare: float = 10.0
    tree_cluster_share: float = 0.7  # share of trees that grow in groves
    rocks_per_hectare: float = 6.0
    clear_radius: float = 30.0  # m around the origin without obstacles
    min_spacing: float = 3.0  # m between obstacle centres

    def __post_init__(self) -> None:
        if self.size <= 0 or self.resolution <= 0 or self.size / self.resolution < 16:
            raise ValueError('world size must be at least 16 cells of a positive resolution')
        if self.size / self.resolution > 4096:
            raise ValueError('world larger than 4096 x 4096 height nodes')
        for name in ('surface_share', 'friction', 'rolling_resistance', 'reflectivity'):
            if len(getattr(self, name)) != len(SURFACES):
                raise ValueError(f'{name} needs one value per surface {SURFACES}')
        if len(self.colors) != 3 * len(SURFACES):
            raise ValueError('colors needs R, G, B per surface')
        if not 0 <= self.max_slope < 0.8 or not 0 <= self.hilly_fraction <= 1:
            raise ValueError('max_slope in [0, 0.8) and hilly_fraction in [0, 1] required')


@dataclasses.dataclass(frozen=True)
class LidarSimConfig:
    """Velodyne-like lidar model; beams, FOV, rate and mount are in ``rig.LidarConfig``."""

    enabled: bool = True
    topic: str = '/velodyne_1/velodyne_points'
    frame_id: str = 'velodyne_1'
    azimuth_steps: int = 1800  # 0.2 deg at 10 Hz (VLP-32C) [SRC]
    min_range: float = 1.0  # m
    range_noise: float = 0.02  # m std (VLP-32C: +-3 cm accuracy) [SRC]
    dropout: float = 0.02  # probability that a return is lost [ASSUMED]
    intensity_noise: float = 5.0  # std, intensity units (0..255) [ASSUMED]


@dataclasses.dataclass(frozen=True)
class CameraSimConfig:
    """FPV camera model; intrinsics and mount are in ``rig.CameraConfig``."""

    enabled: bool = True
    topic: str = '/multisense/left/image_rect_color'
    frame_id: str = 'multisense/left_camera_optical_frame'
    rate_hz: float = 10.0  # TD1 bags carry ~10 Hz (README says 20 Hz) [SRC TARTANDRIVE.md]
    max_range: float = 150.0  # m
    fog_distance: float = 250.0  # m, exponential haze [ASSUMED]
    sun_azimuth: float = 0.8  # rad
    sun_elevation: float = 0.9  # rad
    pixel_noise: float = 2.0  # std, grey levels [ASSUMED]


@dataclasses.dataclass(frozen=True)
class OdomSimConfig:
    """GPS/INS odometry (NovAtel-like) reporting the vehicle origin."""

    enabled: bool = True
    topic: str = '/odometry/filtered_odom'
    frame_id: str = 'odom'
    child_frame_id: str = 'vehicle'
    rate_hz: float = 50.0  # [SRC TartanDrive README]
    heading_offset: float = 0.0  # rad; TartanDrive bags need pi/2 (conventions.md)
    position_noise: float = 0.02  # m, white [ASSUMED, RTK-grade]
    position_drift: float = 0.05  # m, std of a Gauss-Markov drift [ASSUMED]
    drift_time: float = 30.0  # s, correlation time of the drift [ASSUMED]
    attitude_noise: float = 0.003  # rad [ASSUMED]
    velocity_noise: float = 0.03  # m/s [ASSUMED]
    rate_noise: float = 0.005  # rad/s [ASSUMED]


@dataclasses.dataclass(frozen=True)
class ImuSimConfig:
    """IMU (specific force and angular rate) at the camera, axes of the vehicle frame."""

    enabled: bool = True
    topic: str = '/multisense/imu/imu_data'
    frame_id: str = 'multisense/imu'
    rate_hz: float = 200.0  # [SRC TartanDrive README]
    accel_noise: float = 0.05  # m/s^2 std [ASSUMED]
    gyro_noise: float = 0.003  # rad/s std [ASSUMED]
    accel_bias: float = 0.05  # m/s^2 std of the constant per-run bias [ASSUMED]
    gyro_bias: float = 0.002  # rad/s [ASSUMED]


@dataclasses.dataclass(frozen=True)
class SteerFeedbackConfig:
    """Talon SRX steering position feedback (Talon units, conventions.md)."""

    enabled: bool = True
    topic: str = '/ros_talon/current_position'
    rate_hz: float = 20.0  # [ASSUMED; TD1 bags are sparser, the lab interpolated]
    noise: float = 1.0  # Talon units std (1 unit = 1.26 mrad) [ASSUMED]


@dataclasses.dataclass(frozen=True)
class WheelRpmConfig:
    """Racepak wheel encoders (custom racepak/rp_wheel_encoders)."""

    enabled: bool = True
    topic: str = '/wheel_rpm'
    rate_hz: float = 50.0  # [SRC TartanDrive README]
    noise: float = 1.0  # rpm std [ASSUMED]
    longitudinal_stiffness: float = 10.0  # per unit slip, for the wheel-slip estimate


@dataclasses.dataclass(frozen=True)
class DriverConfig:
    """Human-like data-collection driver (pure pursuit, speed profile, OU noise)."""

    profile: str = 'balanced'  # low | balanced | figure8
    # origin: start at (0, 0), heading +x, in the flat disc of WorldConfig.flat_radius;
    # random: at a random clear pose outside it (course.random_start), so that a slow drive
    # meets the hills and surfaces of the whole world (figure8 always starts on its course)
    start: str = 'origin'
    throttle_noise: float = 0.04  # OU stationary std
    steer_noise: float = 0.06  # OU stationary std
    noise_time: float = 1.0  # s, OU correlation time
    speed_gain: float = 0.15  # throttle per m/s of speed error
    speed_integral: float = 0.05  # throttle per m of integrated speed error
    lookahead_time: float = 0.9  # s; lookahead distance = max(min, speed * time)
    lookahead_min: float = 4.0  # m
    obstacle_clearance: float = 3.0  # m from the path to an obstacle, plus 0.5 s x speed
    figure8_speed: float = 5.0  # m/s, the paper's figure-8 top speed

    def __post_init__(self) -> None:
        if self.profile not in ('low', 'balanced', 'figure8'):
            raise ValueError(f'unknown driver profile {self.profile!r} '
                             '(expected low, balanced or figure8)')
        if self.start not in ('origin', 'random'):
            raise ValueError(f'unknown driver start {self.start!r} (expected origin or random)')


@dataclasses.dataclass(frozen=True)
class SimConfig:
    """The whole simulator (node ``sim_node``; ``params/sim.yaml`` changes only the seed)."""

    seed: int = 0
    start_time: float = 1.7e9  # s, stamp of the first message (> 1000 s like real bags)
    integration_dt: float = 0.01  # s, RK4 step (100 Hz)
    control_rate_hz: float = 20.0  # /cmd rate and step() period
    vehicle: VehicleParams = VehicleParams()
    world: WorldConfig = WorldConfig()
    camera_rig: CameraConfig = CameraConfig()
    lidar_rig: LidarConfig = LidarConfig()
    lidar: LidarSimConfig = LidarSimConfig()
    camera: CameraSimConfig = CameraSimConfig()
    odom: OdomSimConfig = OdomSimConfig()
    imu: ImuSimConfig = ImuSimConfig()
    steer_feedback: SteerFeedbackConfig = SteerFeedbackConfig()
    wheel_rpm: WheelRpmConfig = WheelRpmConfig()
    driver: DriverConfig = DriverConfig()
    cmd_topic: str = '/cmd'

    def __post_init__(self) -> None:
        if not 0.001 <= self.integration_dt <= 0.02:
            raise ValueError('integration_dt must be in [0.001, 0.02] s (>= 50 Hz)')
        if not (math.isfinite(self.control_rate_hz) and self.control_rate_hz > 0):
            raise ValueError(f'control_rate_hz must be > 0, got {self.control_rate_hz}')
        if self.seed < 0:
            raise ValueError(f'seed must be >= 0, got {self.seed}')
        ticks = 1.0 / (self.control_rate_hz * self.integration_dt)
        if abs(ticks - round(ticks)) > 1e-6:
            raise ValueError('the control period must be a whole number of integration steps')

    @property
    def world_seed(self) -> int:
        """Seed of the world: ``world.seed`` unless it is -1, then the run's seed."""
        return self.seed if self.world.seed < 0 else self.world.seed
