"""The plant as data: derived limits, validation, tile layout queries."""

from __future__ import annotations

import dataclasses
import math

import pytest

from magbot6d import LAB_PLANT, ConfigError, MoverSpec, Plant, PlatformGeometry, TileLayout


def test_derived_limits_are_computed_from_the_primary_numbers() -> None:
    g = PlatformGeometry()
    assert g.mover_distance_max == g.mover_distance(g.z_min)
    assert g.mover_distance_min == g.mover_distance(g.z_max)
    longer = dataclasses.replace(g, link_length=0.160)
    assert longer.mover_distance_max > g.mover_distance_max
    rise = g.z_min - g.flight_height - g.base_height - g.top_height
    assert g.link_rise(g.z_min) == pytest.approx(rise)
    expected = 2 * (g.base_offset_x + g.top_offset_x + math.sqrt(g.link_length**2 - rise**2))
    assert g.mover_distance(g.z_min) == pytest.approx(expected)
    assert g.mover_yaw_offset_max == pytest.approx(math.radians(14) / 0.119)


def test_lab_plant_is_the_paper_lab() -> None:
    assert Plant() == LAB_PLANT
    assert LAB_PLANT.tiles.width == pytest.approx(0.96)
    assert LAB_PLANT.tiles.depth == pytest.approx(0.72)
    assert len(LAB_PLANT.tiles.tiles()) == 12
    assert LAB_PLANT.mover.half_diagonal == pytest.approx(0.5 * math.hypot(0.155, 0.155))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"link_length": -0.1},
        {"link_length": math.nan},
        {"gear_ratio_alpha": 0.0},
        {"z_min": 0.29},
        {"z_max": 0.40},  # the link cannot reach it
        {"z_min": 0.10},  # below the hinges
        {"alpha_max": math.radians(95)},
    ],
)
def test_platform_geometry_rejects_bad_values(kwargs: dict[str, float]) -> None:
    with pytest.raises(ConfigError):
        PlatformGeometry(**kwargs)


@pytest.mark.parametrize(
    "kwargs",
    [{"size_x": 0.0}, {"flight_height_min": 0.006}, {"yaw_max_anywhere": -1.0}, {"mass": math.inf}],
)
def test_mover_spec_rejects_bad_values(kwargs: dict[str, float]) -> None:
    with pytest.raises(ConfigError):
        MoverSpec(**kwargs)


def test_payload_capacity_falls_with_height() -> None:
    m = MoverSpec()
    assert m.payload_capacity(0.001) == pytest.approx(1.8)
    assert m.payload_capacity(0.005) == pytest.approx(0.6)
    assert m.payload_capacity(0.003) == pytest.approx(1.2)
    with pytest.raises(ConfigError):
        m.payload_capacity(0.0)


def test_tile_layout_queries() -> None:
    t = TileLayout(holes=frozenset({(1, 1)}))
    assert not t.has_tile(1, 1) and t.has_tile(0, 0) and not t.has_tile(4, 0) and not t.has_tile(-1, 0)
    assert len(t.tiles()) == 11 and (1, 1) not in t.tiles()
    assert t.tile_centre(0, 0) == pytest.approx((0.12, 0.12))
    assert t.allows_full_rotation(0.121, 0.12)
    assert not t.allows_full_rotation(0.125, 0.12)
    assert not t.allows_full_rotation(0.36, 0.36)  # the hole's centre is no rotation spot
    cx, cy, d = t.nearest_rotation_spot(0.35, 0.36)
    assert d == pytest.approx(math.hypot(0.35 - cx, 0.36 - cy))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"columns": 0},
        {"rows": 2.5},
        {"holes": frozenset({(4, 0)})},
        {"columns": 1, "rows": 1, "holes": frozenset({(0, 0)})},
        {"tile_size": -0.24},
        {"rotation_tolerance": 0.0},
    ],
)
def test_tile_layout_rejects_bad_values(kwargs: dict[str, object]) -> None:
    with pytest.raises(ConfigError):
        TileLayout(**kwargs)  # type: ignore[arg-type]


def test_plant_validation() -> None:
    with pytest.raises(ConfigError):
        Plant(mover_clearance=-0.001)
    with pytest.raises(ConfigError, match="flight height"):
        Plant(platform=PlatformGeometry(flight_height=0.0005, z_min=0.21))


def test_dataclasses_are_frozen() -> None:
    with pytest.raises(dataclasses.FrozenInstanceError):
        LAB_PLANT.platform.link_length = 1.0  # type: ignore[misc]
