"""The plant as data: platform geometry, mover specification and tile layout.

All fields are SI (m, rad, kg, s). Each field's docstring names its source: "paper" is the 6D-Platform MagBot
paper (L. Bergmann, N. Greis, K. Neumann, "From Transportation to Manipulation: Transforming Magnetic Levitation
to Magnetic Robotics"), "XPlanar" is Beckhoff's public mover/tile data, "assumed" marks values that neither
publishes and that a user should set for their own machine (through the plant TOML, see :mod:`magbot6d.config`);
docs/conventions.md lists what comes from where.
Derived limits (the mover-distance range) are computed from the primary numbers, never typed in.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from magbot6d.errors import ConfigError

GEAR_RATIO_RANGE = (0.01, 1.0)
"""Plausible gear ratios s_a, s_b (platform deg per mover deg): the paper's are 0.119 and 0.131; below 0.01 a
tilt needs more than 25 mover turns, above 1 the platform would tilt faster than the mover turns."""

TILES_MAX = 100
"""Most tiles along x or y of a layout (a 100 x 100 layout of 240 mm tiles spans 24 m)."""

TILE_SIZE_RANGE = (0.05, 1.0)
"""Plausible tile edge length, m (XPlanar APS4322: 240 mm)."""


def _require_positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
            raise ConfigError(f"{owner}.{name} must be a positive finite number, got {value!r}")


@dataclass(frozen=True, slots=True)
class PlatformGeometry:
    """Geometry of the 6D-Platform MagBot (paper, Fig. "Kinematic with marked variables", Eq. 1-7)."""

    link_length: float = 0.156
    """k: length of each trapezoid link between its two hinges, m (paper)."""
    base_offset_x: float = 0.020
    """x_b: horizontal offset from the mover centre to the base hinge, m (paper)."""
    top_offset_x: float = 0.071
    """x_t: horizontal offset from the top hinge to the platform centre, m (paper)."""
    base_height: float = 0.0693
    """z_b: height of the base hinge above the mover's bottom face, m (paper)."""
    top_height: float = 0.0585
    """z_t: height of the platform's top surface above the top hinge, m (paper)."""
    gear_ratio_alpha: float = 0.119
    """s_a: platform alpha per mover-1 yaw relative to the platform, rad/rad (paper, IMU regression)."""
    gear_ratio_beta: float = 0.131
    """s_b: platform beta per mover-2 yaw relative to the platform, rad/rad (paper, IMU regression)."""
    z_min: float = 0.205
    """Lowest platform height (top surface above the tiles), m (paper, Table "Workspace and payload")."""
    z_max: float = 0.280
    """Highest platform height, m (paper)."""
    alpha_max: float = math.radians(14.0)
    """Largest platform |alpha| (rotation about x), rad (paper)."""
    beta_max: float = math.radians(14.0)
    """Largest platform |beta| (rotation about y), rad (paper)."""
    gamma_max: float = math.radians(360.0)
    """Largest platform |gamma| (rotation about z), rad (paper; needs full mover rotation)."""
    flight_height: float = 0.001
    """z_m: mover flight height the platform is operated at, m (paper: 1 mm in all experiments)."""
    mass: float = 1.09
    """Total mass of the MagBot without movers, kg (paper)."""
    parallelogram_offset: float = 0.015
    """Hinge offset along x between the two parallel links of one side, m (assumed; sets no kinematics)."""

    def __post_init__(self) -> None:
        _require_positive(
            "PlatformGeometry",
            link_length=self.link_length,
            base_offset_x=self.base_offset_x,
            top_offset_x=self.top_offset_x,
            base_height=self.base_height,
            top_height=self.top_height,
            gear_ratio_alpha=self.gear_ratio_alpha,
            gear_ratio_beta=self.gear_ratio_beta,
            z_min=self.z_min,
            z_max=self.z_max,
            alpha_max=self.alpha_max,
            beta_max=self.beta_max,
            gamma_max=self.gamma_max,
            flight_height=self.flight_height,
            mass=self.mass,
            parallelogram_offset=self.parallelogram_offset,
        )
        low, high = GEAR_RATIO_RANGE
        for name, ratio in (("gear_ratio_alpha", self.gear_ratio_alpha), ("gear_ratio_beta", self.gear_ratio_beta)):
            if not low <= ratio <= high:
                raise ConfigError(
                    f"PlatformGeometry.{name} = {ratio!r} is outside the plausible {low}-{high} (platform deg per "
                    "mover deg; the paper's MagBot: 0.119 and 0.131); calibrate it with `magbot6d calibrate gear-ratio`"
                )
        if self.z_min >= self.z_max:
            raise ConfigError(f"PlatformGeometry.z_min ({self.z_min} m) must be below z_max ({self.z_max} m)")
        for name, z in (("z_min", self.z_min), ("z_max", self.z_max)):
            rise = self.link_rise(z)
            if not 0.0 < rise < self.link_length:
                raise ConfigError(
                    f"PlatformGeometry.{name} = {z} m needs a link rise of {rise * 1e3:.1f} mm, outside "
                    f"(0, k = {self.link_length * 1e3:.1f} mm): the trapezoid cannot reach it; "
                    "check z_b, z_t, k and the flight height"
                )
        for name, tilt in (("alpha_max", self.alpha_max), ("beta_max", self.beta_max)):
            if tilt >= math.pi / 2:
                raise ConfigError(f"PlatformGeometry.{name} must be below 90 deg, got {math.degrees(tilt)} deg")

    def link_rise(self, z: float, flight_height: float | None = None) -> float:
        """Vertical rise of a link between its hinges at platform height ``z``, m."""
        z_m = self.flight_height if flight_height is None else flight_height
        return z - z_m - self.base_height - self.top_height

    def mover_distance(self, z: float, flight_height: float | None = None) -> float:
        """Distance d_m between the mover centres for platform height ``z`` (paper Eq. 1), m.

        No limit check: use :func:`magbot6d.kinematics.inverse_kinematics` for checked poses.
        """
        rise = self.link_rise(z, flight_height)
        return 2.0 * (self.base_offset_x + self.top_offset_x + math.sqrt(self.link_length**2 - rise**2))

    @property
    def mover_distance_min(self) -> float:
        """Smallest mover distance, reached at ``z_max``, m (derived)."""
        return self.mover_distance(self.z_max)

    @property
    def mover_distance_max(self) -> float:
        """Largest mover distance, reached at ``z_min``, m (derived)."""
        return self.mover_distance(self.z_min)

    @property
    def mover_yaw_offset_max(self) -> float:
        """Largest |mover yaw - platform gamma| any allowed tilt needs, rad (derived: tilt_max / s)."""
        return max(self.alpha_max / self.gear_ratio_alpha, self.beta_max / self.gear_ratio_beta)


@dataclass(frozen=True, slots=True)
class MoverSpec:
    """A planar-motor mover (default: Beckhoff APM4330, 155 mm x 155 mm x 12 mm)."""

    name: str = "APM4330"
    """Product name (XPlanar)."""
    size_x: float = 0.155
    """Footprint length along the mover's x axis, m (XPlanar)."""
    size_y: float = 0.155
    """Footprint length along the mover's y axis, m (XPlanar)."""
    height: float = 0.012
    """Thickness, m (XPlanar)."""
    mass: float = 1.26
    """Mass of the bare mover, kg (XPlanar, about 1.26 kg)."""
    flight_height_min: float = 0.001
    """Lowest flight height (mover bottom above the tiles), m (paper, Table "Workspace and payload")."""
    flight_height_max: float = 0.005
    """Highest flight height, m (paper)."""
    tilt_max: float = math.radians(5.0)
    """Largest mover alpha/beta, rad (paper)."""
    yaw_max_anywhere: float = math.radians(10.0)
    """Largest |yaw| away from full-rotation spots, rad (paper: +-10 deg everywhere)."""
    payload_max: float = 1.8
    """Largest payload at the lowest flight height, kg (paper; falls with height)."""
    payload_max_at_top: float = 0.6
    """Largest payload at ``flight_height_max``, kg (assumed: XPlanar publishes a falling curve, not numbers)."""
    velocity_max: float = 2.0
    """Largest x-y speed, m/s (paper)."""
    acceleration_max: float = 10.0
    """Largest x-y acceleration, m/s^2 (paper; the driver's default is 20 m/s^2)."""
    jerk_max: float = 200.0
    """Largest x-y jerk, m/s^3 (XPlanar driver default)."""
    yaw_velocity_max: float = 2.0 * math.pi
    """Largest yaw rate, rad/s (assumed: 360 deg/s; set for your machine)."""
    yaw_acceleration_max: float = 8.0 * math.pi
    """Largest yaw acceleration, rad/s^2 (assumed)."""
    yaw_jerk_max: float = 160.0 * math.pi
    """Largest yaw jerk, rad/s^3 (assumed)."""

    def __post_init__(self) -> None:
        _require_positive(
            "MoverSpec",
            size_x=self.size_x,
            size_y=self.size_y,
            height=self.height,
            mass=self.mass,
            flight_height_min=self.flight_height_min,
            flight_height_max=self.flight_height_max,
            tilt_max=self.tilt_max,
            yaw_max_anywhere=self.yaw_max_anywhere,
            payload_max=self.payload_max,
            payload_max_at_top=self.payload_max_at_top,
            velocity_max=self.velocity_max,
            acceleration_max=self.acceleration_max,
            jerk_max=self.jerk_max,
            yaw_velocity_max=self.yaw_velocity_max,
            yaw_acceleration_max=self.yaw_acceleration_max,
            yaw_jerk_max=self.yaw_jerk_max,
        )
        if self.flight_height_min >= self.flight_height_max:
            raise ConfigError("MoverSpec.flight_height_min must be below flight_height_max")

    @property
    def half_diagonal(self) -> float:
        """Radius of the circle around the footprint, m."""
        return 0.5 * math.hypot(self.size_x, self.size_y)

    def payload_capacity(self, flight_height: float) -> float:
        """Payload the mover can lift at ``flight_height``, kg (linear between the two published points)."""
        lo, hi = self.flight_height_min, self.flight_height_max
        if not lo <= flight_height <= hi:
            raise ConfigError(
                f"flight height {flight_height * 1e3:.2f} mm is outside the mover's range "
                f"{lo * 1e3:.1f}-{hi * 1e3:.1f} mm"
            )
        share = (flight_height - lo) / (hi - lo)
        return self.payload_max + share * (self.payload_max_at_top - self.payload_max)


@dataclass(frozen=True, slots=True)
class TileLayout:
    """A grid of motor tiles (default: the paper's lab, 4 x 3 APS4322 tiles of 240 mm).

    The world frame has its origin at the outer corner of tile (0, 0), x along columns, y along rows, z up
    from the tile surface. ``holes`` lists (column, row) cells without a tile.
    """

    columns: int = 4
    """Number of tiles along x (paper: 4)."""
    rows: int = 3
    """Number of tiles along y (paper: 3)."""
    tile_size: float = 0.240
    """Edge length of one square tile, m (XPlanar APS4322)."""
    holes: frozenset[tuple[int, int]] = field(default_factory=frozenset)
    """Cells (column, row) with no tile."""
    rotation_tolerance: float = 0.002
    """A mover may rotate fully when its centre is within this distance of a tile centre, m (assumed)."""

    def __post_init__(self) -> None:
        if not (isinstance(self.columns, int) and isinstance(self.rows, int)) or self.columns < 1 or self.rows < 1:
            raise ConfigError(f"TileLayout needs at least 1 x 1 tiles, got {self.columns!r} x {self.rows!r}")
        if self.columns > TILES_MAX or self.rows > TILES_MAX:
            raise ConfigError(
                f"TileLayout of {self.columns} x {self.rows} tiles is larger than {TILES_MAX} x {TILES_MAX}; "
                "describe the tiles the movers fly over"
            )
        _require_positive("TileLayout", tile_size=self.tile_size, rotation_tolerance=self.rotation_tolerance)
        low, high = TILE_SIZE_RANGE
        if not low <= self.tile_size <= high:
            raise ConfigError(
                f"TileLayout.tile_size = {self.tile_size} m is outside the plausible {low} m-{high} m (XPlanar: 0.24 m)"
            )
        for cell in self.holes:
            col, row = cell
            if not (0 <= col < self.columns and 0 <= row < self.rows):
                raise ConfigError(
                    f"TileLayout hole {cell} is outside the {self.columns} x {self.rows} grid; "
                    "holes are (column, row) with 0-based indices"
                )
        if len(self.holes) >= self.columns * self.rows:
            raise ConfigError("TileLayout has no tiles left: every cell is a hole")

    @property
    def width(self) -> float:
        """Extent along x, m."""
        return self.columns * self.tile_size

    @property
    def depth(self) -> float:
        """Extent along y, m."""
        return self.rows * self.tile_size

    def has_tile(self, column: int, row: int) -> bool:
        """Whether cell (column, row) holds a tile."""
        return 0 <= column < self.columns and 0 <= row < self.rows and (column, row) not in self.holes

    def tiles(self) -> list[tuple[int, int]]:
        """All (column, row) cells that hold a tile, row by row."""
        return [(c, r) for r in range(self.rows) for c in range(self.columns) if self.has_tile(c, r)]

    def tile_centre(self, column: int, row: int) -> tuple[float, float]:
        """Centre of cell (column, row) in the world frame, m."""
        return ((column + 0.5) * self.tile_size, (row + 0.5) * self.tile_size)

    def nearest_rotation_spot(self, x: float, y: float) -> tuple[float, float, float]:
        """The tile centre nearest to (x, y) and its distance: (cx, cy, distance), m."""
        best = (math.nan, math.nan, math.inf)
        for column, row in self.tiles():
            cx, cy = self.tile_centre(column, row)
            distance = math.hypot(x - cx, y - cy)
            if distance < best[2]:
                best = (cx, cy, distance)
        return best

    def allows_full_rotation(self, x: float, y: float) -> bool:
        """Whether a mover centred at (x, y) may rotate without the +-10 deg limit."""
        return self.nearest_rotation_spot(x, y)[2] <= self.rotation_tolerance


@dataclass(frozen=True, slots=True)
class Plant:
    """One machine: the platform, its movers and the tiles they fly over."""

    platform: PlatformGeometry = field(default_factory=PlatformGeometry)
    """Geometry of every MagBot on the plant."""
    mover: MoverSpec = field(default_factory=MoverSpec)
    """The movers' specification."""
    tiles: TileLayout = field(default_factory=TileLayout)
    """The tile layout."""
    mover_clearance: float = 0.005
    """Smallest gap between the footprints of movers of different MagBots, m (assumed)."""
    name: str = "lab"
    """A label for reports."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.mover_clearance) and self.mover_clearance >= 0.0):
            raise ConfigError(f"Plant.mover_clearance must be >= 0 m, got {self.mover_clearance!r}")
        if self.tiles.width < self.mover.size_x or self.tiles.depth < self.mover.size_y:
            raise ConfigError(
                f"the tile layout ({self.tiles.width} m x {self.tiles.depth} m) is smaller than one mover "
                f"({self.mover.size_x} m x {self.mover.size_y} m); add tiles or check tile_size and the mover's size"
            )
        if not (self.mover.flight_height_min <= self.platform.flight_height <= self.mover.flight_height_max):
            raise ConfigError(
                f"platform flight height {self.platform.flight_height * 1e3:.2f} mm is outside the mover's "
                f"range {self.mover.flight_height_min * 1e3:.1f}-{self.mover.flight_height_max * 1e3:.1f} mm"
            )


LAB_PLANT = Plant()
"""The paper's lab: 4 x 3 tiles, APM4330 movers, the published MagBot geometry."""
