"""Scenes: the object catalogue and its split, sizes within the gripper's range, determinism per
seed, clutter that stays in view, and the restore used by grasp labelling."""

import numpy as np
import pytest

from vergnet.sim.config import CameraConfig, SimConfig, SimConfigError
from vergnet.sim.objects import TEST_RANDOM, asset, catalogue, excluded
from vergnet.sim.scene import World, sample_scene, scene_rng

SMALL = SimConfig(camera=CameraConfig(width=160, height=120, fx=153.75, fy=153.75))


def test_catalogue_split_is_fixed_and_disjoint():
    cat = catalogue()
    train, test = {a.id for a in cat["train"]}, {a.id for a in cat["test"]}
    assert not train & test
    assert {"duck", "teddy"} <= test and {"mug", "jenga"} <= train
    assert all(a.id in ("duck", "teddy") or int(a.id[1:]) in TEST_RANDOM for a in cat["test"])
    assert [a.id for a in cat["test"]][:3] == ["duck", "teddy", "r900"]  # everyday first
    left_out = excluded()
    assert "non-finite" in left_out["r168"]  # its mesh has NaN vertices
    assert all(a.aspect >= 0.15 for a in cat["train"] + cat["test"])
    assert len(train) + len(test) + len(left_out) == 1004
    with pytest.raises(KeyError, match="unknown object id 'r1000'"):
        asset("r1000")


def test_scene_draws_depend_only_on_seed_and_key():
    a = sample_scene(SMALL, "single", ["r905"], scene_rng(7, "r905/3"))
    b = sample_scene(SMALL, "single", ["r905"], scene_rng(7, "r905/3"))
    c = sample_scene(SMALL, "single", ["r905"], scene_rng(7, "r905/4"))
    assert a == b and a != c
    low, high = SMALL.world.size
    entry = asset("r905")
    assert low <= a.objects[0].scale * max(entry.extents) <= high  # fits the 10 cm opening
    with pytest.raises(ValueError, match="sim.scene must be 'single' or 'clutter'"):
        sample_scene(SMALL, "pile", ["r905"], scene_rng(0, "x"))


def test_built_scene_is_identical_in_two_worlds_and_after_restore():
    spec = sample_scene(SMALL, "single", ["duck"], scene_rng(1, "duck/0"))
    frames, poses = [], []
    for _ in range(2):
        with World(SMALL) as world:
            world.build(spec)
            body = next(iter(world.objects))
            poses.append(np.concatenate(world.pose(body)))
            frames.append(world.camera.render(world.client, world.light))
            settled = [(world.objects[body], *world.pose(body))]
            world.restore(spec, settled)
            restored = world.camera.render(world.client, world.light)
    np.testing.assert_array_equal(poses[0], poses[1])
    np.testing.assert_array_equal(frames[0].rgb, frames[1].rgb)
    np.testing.assert_array_equal(frames[0].depth, frames[1].depth)
    # the restored copy shows the same scene (the same object pixels, the same depth)
    np.testing.assert_array_equal(restored.segmentation >= 1, frames[1].segmentation >= 1)
    np.testing.assert_allclose(restored.depth, frames[1].depth, atol=1e-6)


def test_clutter_settles_on_the_table_in_view():
    ids = ["r900", "r901", "r902", "r903", "r904", "r905"]
    spec = sample_scene(SMALL, "clutter", ids, scene_rng(2, "clutter/0"))
    with World(SMALL) as world:
        world.build(spec)
        assert len(world.on_table()) == 6
        frame = world.camera.render(world.client, world.light)
        visible = set(np.unique(frame.segmentation).tolist())
        assert set(world.objects) <= visible  # every object shows in the camera's view
        for body in world.objects:
            assert world.lowest_point(body) < 0.1  # resting, not floating


def test_config_errors_name_the_key():
    with pytest.raises(SimConfigError, match=r"sim.gripper.max_opening: must be > 0"):
        SimConfig.from_mapping({"gripper": {"max_opening": -1}})
    with pytest.raises(SimConfigError, match=r"sim.camera: unknown key\(s\) \['fov'\]"):
        SimConfig.from_mapping({"camera": {"fov": 60}})
    with pytest.raises(SimConfigError, match=r"sim.world.size"):
        SimConfig.from_mapping({"world": {"size": [0.09, 0.05]}})
    config = SimConfig.from_mapping({"camera": {"distance": [0.6, 0.6]}})
    assert config.camera.distance == (0.6, 0.6) and config.to_dict()["camera"]["fx"] == 615.0
