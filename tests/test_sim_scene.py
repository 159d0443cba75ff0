"""The MjSpec scene: structure, masses, contacts, options, bad inputs."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from magbot6d import LAB_PLANT, ConfigError, Plant, TileLayout
from magbot6d.sim import Payload, SceneOptions, build_scene
from magbot6d.sim.parts import part_masses


def _names(model: mujoco.MjModel, kind: mujoco.mjtObj, count: int) -> list[str]:
    return [mujoco.mj_id2name(model, kind, i) or "" for i in range(count)]


def test_scene_structure() -> None:
    model, index = build_scene(LAB_PLANT)
    bodies = _names(model, mujoco.mjtObj.mjOBJ_BODY, model.nbody)
    for name in (
        "base1",
        "rail1",
        "link1a",
        "link1b",
        "top",
        "link2a",
        "link2b",
        "base2",
        "rail2",
        "gimbal",
        "platform",
        "rack1",
        "rack2",
    ):
        assert f"magbot0/{name}" in bodies
    assert model.nmocap == 2
    eqs = _names(model, mujoco.mjtObj.mjOBJ_EQUALITY, model.neq)
    assert sorted(e.split("/")[-1] for e in eqs) == sorted(
        ["close1", "close2", "rack1_drive", "alpha_drive", "rack2_drive", "beta_drive", "latch1", "latch2"]
    )
    # No actuator touches the MagBot: every actuator acts on a mover site or a filter node.
    for a in range(model.nactuator):
        site = model.actuator_trnid[a, 0]
        assert "/mover" in mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SITE, site)
    assert index.magbots[0].mass == pytest.approx(LAB_PLANT.platform.mass)
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_part_masses_sum_to_magbot_mass() -> None:
    masses = part_masses(1.09)
    counts = {"base": 2, "rail": 2, "link": 4, "top": 1, "gimbal": 1, "platform": 1, "rack": 2}
    assert sum(masses[k] * n for k, n in counts.items()) == pytest.approx(1.09)


def test_payload_body_and_mass() -> None:
    model, index = build_scene(LAB_PLANT, payloads=(Payload(0.5, position=(0.03, 0.0)),))
    assert index.magbots[0].mass == pytest.approx(1.59)
    body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "magbot0/payload0")
    assert model.body_parentid[body] == index.magbots[0].platform_body
    assert model.body_pos[body][:2] == pytest.approx([0.03, 0.0])


def test_contacts_only_where_they_do_not_fight_the_model() -> None:
    model, _ = build_scene(LAB_PLANT)
    geoms = _names(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom)

    def collide(a: int, b: int) -> bool:
        return bool(
            model.geom_contype[a] & model.geom_conaffinity[b] or model.geom_contype[b] & model.geom_conaffinity[a]
        )

    tile = geoms.index("tile_0_0")
    mover = geoms.index("magbot0/mover1/box")
    plate = geoms.index("magbot0/plate")
    housing = geoms.index("magbot0/base1_housing")
    assert collide(tile, mover)  # a dropped mover lands
    assert collide(tile, plate)  # a dropped MagBot lands
    assert not collide(mover, housing)  # the MagBot sits on its mover without contact
    assert not collide(plate, housing)  # no self-collision inside the mechanism


def test_two_magbots_and_table() -> None:
    plant = Plant(tiles=TileLayout(columns=6, rows=4))
    model, index = build_scene(plant, magbots=2, options=SceneOptions(table_height=0.75))
    assert len(index.magbots) == 2 and model.nmocap == 4
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    assert model.geom_pos[floor][2] == pytest.approx(-0.77)
    tiles = [n for n in _names(model, mujoco.mjtObj.mjOBJ_GEOM, model.ngeom) if n.startswith("tile_")]
    assert len(tiles) == 24


def test_edit_hook_and_spec_kept() -> None:
    def add_marker(spec: mujoco.MjSpec) -> None:
        spec.worldbody.add_site(name="marker", pos=[0.1, 0.1, 0.0])

    model, index = build_scene(LAB_PLANT, edit=add_marker)
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, "marker") >= 0
    assert isinstance(index.spec, mujoco.MjSpec)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"magbots": 0}, "magbots"),
        ({"options": SceneOptions(timestep=0.005)}, "timestep"),
        ({"options": SceneOptions(param_set=4)}, "parameter set"),
        ({"options": SceneOptions(table_height=-1.0)}, "table_height"),
        ({"payloads": (Payload(1.0, magbot=2),)}, "payload"),
    ],
)
def test_bad_scene_inputs_raise(kwargs: dict[str, object], match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        build_scene(LAB_PLANT, **kwargs)  # type: ignore[arg-type]


@pytest.mark.parametrize("bad", [{"mass": 0.0}, {"mass": 1.0, "position": (0.0,)}, {"mass": 1.0, "size": (0, 1, 1)}])
def test_bad_payload_raises(bad: dict[str, object]) -> None:
    with pytest.raises(ConfigError):
        Payload(**bad)  # type: ignore[arg-type]


def test_joint_ranges_admit_the_workspace() -> None:
    model, _ = build_scene(LAB_PLANT)
    for name in ("alpha", "beta"):
        j = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"magbot0/{name}")
        assert model.jnt_range[j][1] > np.radians(14.0)
