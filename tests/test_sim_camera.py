"""The simulated camera: matrices against pybullet's own, pixel <-> world round trips checked on
rendered images, the depth buffer's conversion, depth noise, low light."""

import math

import numpy as np
import pybullet as p
import pytest

from vergnet.data.lowlight import LowLightConfig
from vergnet.sim.camera import Camera, Light, sensor_depth
from vergnet.sim.config import CameraConfig, SimConfig
from vergnet.sim.lighting import check_condition, observe
from vergnet.sim.scene import World, sample_scene, scene_rng

D435 = CameraConfig()
LIGHT = Light((0.3, 0.2, 0.9), 0.6, 0.4, 0.1, shadow=False)


def test_matrices_equal_pybullets_for_a_centred_camera():
    cam = Camera.looking_down(D435, 0.6, tilt_deg=12.0)
    fov = math.degrees(2 * math.atan(D435.height / 2 / D435.fy))
    expected_proj = p.computeProjectionMatrixFOV(fov, D435.width / D435.height, D435.near, D435.far)
    np.testing.assert_allclose(cam.projection_matrix((0, 0)), expected_proj, rtol=1e-6, atol=1e-9)
    expected_view = p.computeViewMatrix(cam.eye.tolist(), [0, 0, 0], [0, 1, 0])
    np.testing.assert_allclose(cam.view_matrix(), expected_view, atol=1e-6)


def test_projection_by_hand_and_exact_round_trip():
    cam = Camera.looking_down(D435, 0.6)
    # Straight down from 0.6 m: world (x, y) maps to u = fx x / 0.6 + cx, v = -fy y / 0.6 + cy
    uv, z = cam.project([0.06, 0.03, 0.0])
    assert z == pytest.approx(0.6)
    assert uv[0] == pytest.approx(615 * 0.1 + 319.5)
    assert uv[1] == pytest.approx(-615 * 0.05 + 239.5)
    tilted = Camera.looking_down(
        CameraConfig(fx=600.0, fy=630.0, cx=300.0, cy=250.0), 0.55, tilt_deg=20.0
    )
    points = np.random.default_rng(0).uniform([-0.2, -0.15, 0.0], [0.2, 0.15, 0.1], (50, 3))
    uv, depth = tilted.project(points)
    np.testing.assert_allclose(tilted.deproject(uv, depth), points, atol=1e-12)


def _render_marker(config: CameraConfig, camera: Camera, point, radius=0.006):
    """A small sphere at ``point`` (and nothing else) rendered by ``camera``."""
    client = p.connect(p.DIRECT)
    try:
        shape = p.createVisualShape(p.GEOM_SPHERE, radius=radius, physicsClientId=client)
        body = p.createMultiBody(0, -1, shape, list(point), physicsClientId=client)
        return camera.render(client, LIGHT), body
    finally:
        p.disconnect(client)


@pytest.mark.parametrize(
    "config, distance, tilt",
    [
        (D435, 0.6, 0.0),
        (D435, 0.5, 15.0),
        (CameraConfig(width=320, height=240, fx=300.0, fy=320.0, cx=150.0, cy=130.0), 0.7, 8.0),
    ],
)
def test_rendered_pixel_matches_projection_within_half_a_pixel(config, distance, tilt):
    camera = Camera.looking_down(config, distance, tilt)
    for point in ([0.0, 0.0, 0.0], [0.07, -0.04, 0.05], [-0.1, 0.06, 0.02]):
        frame, body = _render_marker(config, camera, point)
        ys, xs = np.nonzero(frame.segmentation == body)
        assert len(xs) > 10
        uv, z = camera.project(point)
        assert abs(xs.mean() - uv[0]) < 0.5 and abs(ys.mean() - uv[1]) < 0.5, (xs.mean(), uv)
        # depth: the sphere's front surface, z minus about the radius at the centre pixel
        row, col = int(round(uv[1])), int(round(uv[0]))
        assert frame.depth[row, col] == pytest.approx(z - 0.006, abs=0.0015)
        back = camera.deproject([xs.mean(), ys.mean()], z)
        assert np.linalg.norm(back - np.asarray(point)) < camera.metres_per_pixel(z)


def test_depth_buffer_conversion_is_exact_at_the_ends():
    cam = Camera.looking_down(D435, 0.6)
    z = cam.buffer_to_depth(np.array([0.0, 1.0]))
    assert z[0] == pytest.approx(D435.near) and z[1] == pytest.approx(D435.far)


def test_table_depth_is_the_plane_seen_by_the_camera():
    config = SimConfig()
    with World(config) as world:
        world.reset()
        world.camera = Camera.looking_down(config.camera, 0.6, tilt_deg=10.0)
        frame = world.camera.render(world.client, LIGHT)
    rows, cols = np.mgrid[0 : config.camera.height : 40, 0 : config.camera.width : 40]
    points = world.camera.deproject(
        np.stack([cols, rows], -1).astype(float), frame.depth[rows, cols]
    )
    assert np.abs(points[..., 2]).max() < 1e-3  # every pixel deprojects onto z = 0


def test_sensor_noise_grows_with_distance_and_marks_holes_zero():
    config = CameraConfig(dropout=0.01)
    rng = np.random.default_rng(1)
    flat = np.full((200, 200), 0.5, np.float32)
    near = sensor_depth(flat, config, rng)
    far = sensor_depth(np.full((200, 200), 1.0, np.float32), config, rng)
    valid_near, valid_far = near[near > 0], far[far > 0]
    assert 0.005 < (near == 0).mean() < 0.02  # the dropout fraction
    assert valid_far.std() > 2.5 * valid_near.std()  # std ~ z^2: 4x from 0.5 to 1 m
    assert np.allclose(np.round(valid_near / 0.001) * 0.001, valid_near, atol=1e-6)  # quantised
    step = flat.copy()
    step[:, 100:] = 0.45
    holes = sensor_depth(step, CameraConfig(dropout=0.0), rng) == 0
    # the jump marks the first pixel past the edge (column 100), widened by 1 px on each side
    assert holes[:, 99:102].all() and not holes[:, :99].any() and not holes[:, 102:].any()
    exact = sensor_depth(step, CameraConfig(depth_noise=False), rng)
    np.testing.assert_array_equal(exact, step)


def test_low_light_both_ways_same_seed_same_frame():
    config = SimConfig(camera=CameraConfig(width=160, height=120, fx=153.75, fy=153.75))
    spec = sample_scene(config, "single", ["r905"], scene_rng(3, "r905/0"))
    gamma = LowLightConfig(mode="gamma", gamma=1.8, noise_std=0.03)
    physical = LowLightConfig(mode="physical", light_level=0.2)
    with World(config) as world:
        world.build(spec)
        bright, _ = observe(world, LowLightConfig(mode="none"), "image_model", "k")
        dark, _ = observe(world, gamma, "image_model", "k")
        again, _ = observe(world, gamma, "image_model", "k")
        other, _ = observe(world, gamma, "image_model", "k2")
        dim, render = observe(world, physical, "dim_scene", "k")
    np.testing.assert_array_equal(dark, again)  # the same key: the same noise
    assert not np.array_equal(dark, other)
    assert dark.mean() < 0.8 * bright.mean()
    # the dim scene: the renderer's light at 0.2 (about 0.2 of the brightness), then sensor noise
    assert dim.mean() == pytest.approx(0.2 * bright.mean(), rel=0.15)
    assert np.abs(dim.astype(int) - render.rgb.astype(int)).mean() > 0.5  # the noise is there
    with pytest.raises(ValueError, match="needs lowlight.mode=physical"):
        check_condition(gamma, "dim_scene")
