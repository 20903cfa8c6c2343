"""The simulated gripper and the grasp protocol, checked on boxes whose outcome physics decides:
a cube grasped at its centre is lifted, the same grasp beside it closes on air, a box longer than
the gripper opens cannot be grasped along its length; pixel grasps map to world grasps with the
project's angle convention."""

import math

import numpy as np
import pytest

from vergnet.sim.camera import Camera, Light
from vergnet.sim.config import SimConfig
from vergnet.sim.grasping import WorldGrasp, depth_at, execute_grasp, grasp_to_world
from vergnet.sim.gripper import Gripper, gripper_urdf

CONFIG = SimConfig()
LIGHT = Light((0.3, 0.2, 0.9), 0.6, 0.4, 0.1, shadow=False)


@pytest.fixture
def box_world():
    """A function: box size (3,) m, yaw -> (world with that box settled on the table, body)."""
    from vergnet.sim.scene import World

    worlds = []

    def make(size, yaw=0.0, mass=0.1):
        world = World(CONFIG)
        worlds.append(world)
        world.reset()
        body = world.add_box(size, [0.0, 0.0, size[2] / 2], mass=mass, yaw=yaw)
        world.settle(0.5)
        world.camera = Camera.looking_down(CONFIG.camera, 0.6)
        world.light = LIGHT
        return world, body

    yield make
    for world in worlds:
        world.close()


def grasp_at(x, y, height, yaw, opening):
    tcp = np.array([x, y, max(height - CONFIG.motion.grasp_depth, CONFIG.motion.table_clearance)])
    return WorldGrasp(tcp, yaw, min(opening, CONFIG.gripper.max_opening), opening, tcp)


def run(world, grasp):
    gripper = Gripper(world.client, CONFIG.gripper, CONFIG.physics.time_step)
    return execute_grasp(world, gripper, grasp, CONFIG.motion), gripper


def test_urdf_opening_range():
    text = gripper_urdf(CONFIG.gripper)
    assert text.count('type="prismatic"') == 2 and 'upper="0.05"' in text


def test_cube_grasped_at_its_centre_is_lifted(box_world):
    world, cube = box_world((0.04, 0.04, 0.04))
    outcome, gripper = run(world, grasp_at(0.0, 0.0, 0.04, 0.0, 0.06))
    assert outcome.success and outcome.reason is None and outcome.held == [cube]
    assert outcome.opening_closed == pytest.approx(0.04, abs=0.003)  # the fingers rest on it
    assert world.lowest_point(cube) > CONFIG.motion.lift_height - 0.01  # lifted by ~15 cm
    assert all(gripper.pad_contact(cube))


@pytest.mark.parametrize("offset", [(0.06, 0.0), (0.0, 0.06)])
def test_same_grasp_6cm_off_the_cube_misses(box_world, offset):
    world, cube = box_world((0.04, 0.04, 0.04))
    outcome, _ = run(world, grasp_at(*offset, 0.04, 0.0, 0.06))
    assert not outcome.success and outcome.reason == "missed"
    assert outcome.opening_closed < 0.005  # closed on air
    assert world.lowest_point(cube) < 0.001  # still on the table


def test_box_longer_than_the_opening_is_missed_along_its_length(box_world):
    world, box = box_world((0.14, 0.03, 0.03))
    outcome, _ = run(world, grasp_at(0.0, 0.0, 0.03, 0.0, 0.16))  # opening clipped to 0.10
    assert not outcome.success and outcome.reason == "missed"
    assert not outcome.reached  # the fingers landed on top of the box
    world2, box2 = box_world((0.14, 0.03, 0.03))
    across, _ = run(world2, grasp_at(0.0, 0.0, 0.03, math.pi / 2, 0.06))
    assert across.success  # the same box across its 3 cm side


def test_heavier_than_the_grip_holds_slips(box_world):
    world, box = box_world((0.04, 0.04, 0.04), mass=5.0)  # 49 N > 2 x 0.8 x 20 N of friction
    outcome, _ = run(world, grasp_at(0.0, 0.0, 0.04, 0.0, 0.06))
    assert not outcome.success and outcome.reason == "slipped"


def _pixel_grasp(camera, centre, yaw, opening_m):
    """A pixel grasp row for a world grasp: the centre and both ends projected."""
    direction = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    ends = np.array([centre - direction * opening_m / 2, centre + direction * opening_m / 2])
    (u, v), _ = camera.project(centre)
    (u0, v0), (u1, v1) = camera.project(ends)[0]
    angle = math.atan2(-(v1 - v0), u1 - u0)  # opening along (cos a, -sin a) on screen
    angle = (angle + math.pi / 2) % math.pi - math.pi / 2
    return [u, v, angle, math.hypot(u1 - u0, v1 - v0), 20.0]


def test_pixel_grasp_becomes_the_world_grasp_and_lifts_a_turned_box(box_world):
    yaw = math.radians(30)
    world, box = box_world((0.12, 0.03, 0.03), yaw=yaw)
    frame = world.camera.render(world.client, world.light)
    top = np.array([0.0, 0.0, 0.03])
    short_axis = yaw + math.pi / 2  # 120 degrees: across the 3 cm side
    row = _pixel_grasp(world.camera, top, short_axis, 0.06)
    assert row[2] == pytest.approx(math.radians(-60), abs=1e-6)  # by hand: 120 - 180 degrees
    grasp = grasp_to_world(row, frame.depth, world.camera, CONFIG.gripper, CONFIG.motion)
    assert grasp.surface == pytest.approx(top, abs=0.002)  # depth seen at the centre: the top
    assert grasp.tcp[2] == pytest.approx(0.03 - CONFIG.motion.grasp_depth, abs=0.002)
    assert grasp.opening == pytest.approx(0.06, abs=0.002)
    gap = (grasp.yaw - short_axis) % math.pi
    assert min(gap, math.pi - gap) < math.radians(0.5)
    assert run(world, grasp)[0].success
    # the same centre along the 12 cm side: wider than the gripper
    world2, _ = box_world((0.12, 0.03, 0.03), yaw=yaw)
    along = _pixel_grasp(world2.camera, top, yaw, 0.14)
    grasp2 = grasp_to_world(along, frame.depth, world2.camera, CONFIG.gripper, CONFIG.motion)
    assert grasp2.opening == CONFIG.gripper.max_opening and grasp2.opening_wanted > 0.13
    assert run(world2, grasp2)[0].reason == "missed"


def test_depth_window_skips_holes_and_refuses_outside():
    depth = np.zeros((50, 50), np.float32)
    depth[20:30, 20:30] = 0.55
    assert depth_at(depth, 25, 25, 5) == pytest.approx(0.55)
    assert depth_at(depth, 17, 25, 5) == pytest.approx(0.55)  # a hole: the window widens
    assert depth_at(depth, 60, 25, 5) is None
    assert depth_at(np.zeros((50, 50)), 25, 25, 5) is None


def test_crop_centre_is_the_largest_blob_not_a_point_between_objects():
    from vergnet.sim.heuristic import largest_blob

    depth = np.full((120, 160), 0.6, np.float32)
    depth[20:40, 10:30] = 0.55  # small object, left
    depth[60:100, 110:150] = 0.54  # big object, right
    depth[5, 5] = 0.0  # a hole is table, not an object
    blob = largest_blob(depth)
    ys, xs = np.nonzero(blob)
    assert (xs.mean(), ys.mean()) == pytest.approx((129.5, 79.5))
    assert largest_blob(np.full((50, 50), 0.6, np.float32)) is None  # an empty table
