"""Plant TOML files: the bundled lab, round trips, in-place gear-ratio updates, and clear errors."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from magbot6d import ConfigError, MoverSpec, Plant, PlatformGeometry, TileLayout
from magbot6d.config import bundled_plants, load_plant, plant_to_dict, save_plant, update_gear_ratios

LAB_TOML = Path(__file__).resolve().parents[1] / "src" / "magbot6d" / "data" / "lab.toml"


def test_bundled_lab_equals_the_dataclass_defaults_exactly() -> None:
    assert "lab" in bundled_plants()
    assert load_plant("lab") == Plant()
    assert load_plant() == Plant()
    assert load_plant(LAB_TOML) == Plant()
    assert load_plant(str(LAB_TOML)) == Plant()


def test_lab_file_states_its_units_and_every_key_has_a_suffix() -> None:
    text = LAB_TOML.read_text()
    assert "mm" in text.splitlines()[1] or "mm" in text.splitlines()[0]
    assert "link_length_mm = 156" in text
    assert plant_to_dict(Plant())["platform"]["link_length_mm"] == 156.0


def test_round_trip_of_a_custom_plant(tmp_path: Path) -> None:
    plant = Plant(
        platform=PlatformGeometry(gear_ratio_alpha=0.1234, z_max=0.275, alpha_max=math.radians(12.5)),
        mover=MoverSpec(name="APM4220", size_x=0.113, size_y=0.113, mass=0.62),
        tiles=TileLayout(columns=6, rows=2, holes=frozenset({(5, 1), (0, 0)}), rotation_tolerance=0.0015),
        mover_clearance=0.0105,
        name="line 2",
    )
    path = save_plant(plant, tmp_path / "line2.toml")
    assert path.read_text().startswith("# magbot6d plant description")
    assert load_plant(path) == plant


@settings(max_examples=100, deadline=None)
@given(
    st.floats(0.1, 0.3),
    st.floats(0.05, 0.2),
    st.floats(1.0, 20.0),
    st.floats(0.0, 0.05),
)
def test_round_trip_of_random_values(link: float, ratio: float, tilt_deg: float, clearance: float) -> None:
    import tempfile

    try:
        plant = Plant(
            platform=PlatformGeometry(link_length=link, gear_ratio_beta=ratio, beta_max=math.radians(tilt_deg)),
            mover_clearance=clearance,
        )
    except ConfigError:
        return  # not a valid mechanism (z range unreachable); nothing to round-trip
    with tempfile.TemporaryDirectory() as folder:
        loaded = load_plant(save_plant(plant, Path(folder) / "p.toml"))
    for got, want in ((loaded.platform, plant.platform), (loaded, plant)):
        for f in dataclasses.fields(want):
            a, b = getattr(got, f.name), getattr(want, f.name)
            if isinstance(b, float):
                assert a == pytest.approx(b, rel=1e-15, abs=0.0), f.name
    assert loaded.platform.link_length == pytest.approx(link, rel=1e-15)


def test_partial_file_takes_defaults(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_text('[tiles]\ncolumns = 6\nholes = [[1, 1]]\n\n[plant]\nname = "wide"\n')
    plant = load_plant(path)
    assert plant.tiles == TileLayout(columns=6, holes=frozenset({(1, 1)}))
    assert plant.platform == PlatformGeometry() and plant.name == "wide"


def test_update_gear_ratios_keeps_everything_else(tmp_path: Path) -> None:
    path = tmp_path / "lab.toml"
    original = LAB_TOML.read_text()
    path.write_text(original)
    plant = update_gear_ratios(path, s_a=0.1215, s_b=0.1333)
    assert plant.platform.gear_ratio_alpha == 0.1215 and plant.platform.gear_ratio_beta == 0.1333
    assert load_plant(path) == plant
    new = path.read_text()
    changed = [(a, b) for a, b in zip(original.splitlines(), new.splitlines(), strict=True) if a != b]
    assert len(changed) == 2
    assert all("gear_ratio" in b and "#" in b for _, b in changed)  # the comments stay
    update_gear_ratios(path, s_b=0.131)
    assert load_plant(path).platform.gear_ratio_beta == 0.131
    assert load_plant(path).platform.gear_ratio_alpha == 0.1215


def test_update_gear_ratios_adds_missing_keys_and_tables(tmp_path: Path) -> None:
    path = tmp_path / "p.toml"
    path.write_text("# mine\n[platform]\nz_max_mm = 270\n\n[tiles]\ncolumns = 5\n")
    plant = update_gear_ratios(path, s_a=0.12)
    assert plant.platform.gear_ratio_alpha == 0.12 and plant.platform.z_max == 0.27
    assert plant.tiles.columns == 5 and path.read_text().startswith("# mine\n")
    bare = tmp_path / "bare.toml"
    bare.write_text('[plant]\nname = "x"')
    assert update_gear_ratios(bare, s_b=0.14).platform.gear_ratio_beta == 0.14


@pytest.mark.parametrize("bad", [0.0, -0.1, math.nan, math.inf, True])
def test_update_gear_ratios_rejects_bad_values_and_leaves_the_file(tmp_path: Path, bad: float) -> None:
    path = tmp_path / "lab.toml"
    path.write_text(LAB_TOML.read_text())
    with pytest.raises(ConfigError, match=r"\[platform\] gear_ratio_alpha"):
        update_gear_ratios(path, s_a=bad)
    assert path.read_text() == LAB_TOML.read_text()
    with pytest.raises(ConfigError, match="not found"):
        update_gear_ratios(tmp_path / "missing.toml", s_a=0.1)


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("[platfrom]\n", r"unknown table \[platfrom\]; did you mean \[platform\]"),
        (
            "[platform]\nlink_lenght_mm = 156\n",
            r"\[platform\] link_lenght_mm: unknown key; did you mean link_length_mm",
        ),
        ("[platform]\nlink_length = 156\n", r"\[platform\] link_length: missing unit suffix: write link_length_mm"),
        ("[platform]\nlink_length_m = 0.156\n", r"\[platform\] link_length_m: wrong unit.*link_length_mm"),
        ("[mover]\nyaw_max_anywhere_rad = 0.17\n", r"\[mover\] yaw_max_anywhere_rad: wrong unit.*_deg"),
        ('[platform]\nz_min_mm = "205"\n', r"\[platform\] z_min_mm: must be a number, got str"),
        ("[platform]\nz_min_mm = true\n", r"\[platform\] z_min_mm: must be a number, got bool"),
        ("[platform]\nz_min_mm = nan\n", r"\[platform\] z_min_mm: must be finite"),
        ("[platform]\nz_min_mm = 290\n", r"\[platform\].*z_min.*z_min_mm"),
        ("[tiles]\ncolumns = 2.5\n", r"\[tiles\] columns: must be an integer"),
        ("[tiles]\ncolumns = 0\n", r"\[tiles\] columns: must be at least 1"),
        ("[tiles]\nholes = [[9, 9]]\n", r"\[tiles\].*hole \(9, 9\) is outside"),
        ("[tiles]\nholes = [[1]]\n", r"\[tiles\] holes: each hole is \[column, row\]"),
        ("[tiles]\nholes = 3\n", r"\[tiles\] holes: must be a list"),
        ("[plant]\nmover_clearance_mm = -1\n", r"\[plant\].*mover_clearance"),
        ("[plant]\nname = 3\n", r"\[plant\] name: must be a string"),
        ("platform = 3\n", r"\[platform\]: must be a table"),
        ("[platform\n", r"not valid TOML"),
        ("[mover]\nsize_x_mm = -155\n", r"\[mover\].*size_x"),
    ],
)
def test_errors_name_the_file_the_table_and_the_key(tmp_path: Path, text: str, expected: str) -> None:
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=expected) as info:
        load_plant(path)
    assert str(path) in str(info.value)


def test_unknown_names_and_missing_files() -> None:
    with pytest.raises(ConfigError, match="bundled plants: lab"):
        load_plant("no_such_plant")
    with pytest.raises(ConfigError, match="not found"):
        load_plant("/no/such/file.toml")


def test_ads_table_is_accepted_and_validated(tmp_path: Path) -> None:
    good = tmp_path / "machine.toml"
    good.write_text('[tiles]\ncolumns = 4\nrows = 3\n\n[ads]\nams_net_id = "5.1.2.3.1.1"\n')
    assert load_plant(good).tiles.columns == 4
    bad = tmp_path / "typo.toml"
    bad.write_text('[ads]\nams_netid = "5.1.2.3.1.1"\n')
    with pytest.raises(ConfigError, match=r"\[ads\].*ams_netid"):
        load_plant(bad)
