"""From a grasp in pixels to a grasp in the world, and one executed grasp with its outcome.

``grasp_to_world``: the centre pixel and the depth seen there (median of the valid pixels in a
small window of the sensor's depth: what a robot has) give the surface point; the fingertips go
``motion.grasp_depth`` below it, never lower than ``motion.table_clearance`` above the table
(the table plane is calibrated, z = 0). The two ends of the opening, deprojected at the centre's
depth, give the opening in metres and its direction, hence the yaw; the opening is clipped to the
gripper's range.

``execute_grasp``: approach from ``motion.approach_height`` above with the fingers open
(force-guarded: it stops at the first firm contact), close with the force limit, lift, shake,
hold. Success: at the end, the object touches both finger pads and its lowest point is at least
``lifted_height`` m above the table (it did not fall during the whole grasp: the paper's
criterion); a grasp that disturbed the object on the way down but still lifted it succeeds, as
it would on a robot. A failure's reason, in this order:

- ``collision``: the approach moved an object by more than ``collision_displacement`` m or
  tilted it by more than ``collision_tilt_deg`` degrees (the gripper disturbed the scene);
- ``slipped``: the object touched both pads after closing but was not held at the end;
- ``missed``: it never did (the fingers closed on air, landed on top of it, or it was wider
  than the gripper opens).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from vergnet.sim.camera import Camera
from vergnet.sim.config import GripperConfig, MotionConfig
from vergnet.sim.gripper import Gripper
from vergnet.sim.scene import World

REASONS = ("no_grasp", "collision", "missed", "slipped")


@dataclass
class WorldGrasp:
    """A grasp in the world: ``tcp`` (3,) the fingertips' target (m), ``yaw`` (rad) of the
    opening direction about z, ``opening`` (m, clipped to the gripper) and ``opening_wanted``
    (before clipping), ``surface`` (3,) the point seen at the grasp centre."""

    tcp: np.ndarray
    yaw: float
    opening: float
    opening_wanted: float
    surface: np.ndarray

    def to_dict(self) -> dict:
        return {
            "tcp": [round(float(v), 6) for v in self.tcp],
            "yaw": round(float(self.yaw), 6),
            "opening": round(float(self.opening), 6),
            "opening_wanted": round(float(self.opening_wanted), 6),
            "surface": [round(float(v), 6) for v in self.surface],
        }


def depth_at(depth: np.ndarray, u: float, v: float, window: int) -> float | None:
    """Median of the valid (> 0) depths in a ``window`` px square around (u, v), widened up to
    4 times when it holds none; None when the centre is outside the frame or no depth is found."""
    h, w = depth.shape
    col, row = int(round(u)), int(round(v))
    if not (0 <= col < w and 0 <= row < h):
        return None
    for size in (window, 2 * window, 4 * window):
        r = max(size // 2, 0)
        patch = depth[max(row - r, 0) : row + r + 1, max(col - r, 0) : col + r + 1]
        valid = patch[patch > 0]
        if valid.size:
            return float(np.median(valid))
    return None


def grasp_to_world(
    row,
    depth: np.ndarray,
    camera: Camera,
    gripper: GripperConfig,
    motion: MotionConfig,
) -> WorldGrasp | None:
    """Grasp row (x, y, angle, opening, jaw) in frame pixels -> ``WorldGrasp``; None when there
    is no valid depth at the centre (or the centre is outside the frame)."""
    x, y, angle, opening_px = (float(v) for v in row[:4])
    z = depth_at(depth, x, y, motion.depth_window_px)
    if z is None:
        return None
    surface = camera.deproject([x, y], z)
    direction = np.array([math.cos(angle), -math.sin(angle)])  # image y points down (GUIDE §2)
    ends = camera.deproject(
        np.array([[x, y] - direction * opening_px / 2, [x, y] + direction * opening_px / 2]),
        np.array([z, z]),
    )
    axis = ends[1] - ends[0]
    wanted = float(np.linalg.norm(axis[:2]))
    yaw = math.atan2(axis[1], axis[0])
    tip_z = max(surface[2] - motion.grasp_depth, motion.table_clearance)
    return WorldGrasp(
        tcp=np.array([surface[0], surface[1], tip_z]),
        yaw=yaw,
        opening=float(np.clip(wanted, gripper.min_opening, gripper.max_opening)),
        opening_wanted=wanted,
        surface=surface,
    )


@dataclass
class Outcome:
    """What happened: ``success``, ``reason`` (None or one of REASONS), the bodies held at the
    end, and measurements: ``reached`` (the approach got to the grasp depth), ``stop_height``
    (TCP z where it stopped), ``displacement`` / ``tilt_deg`` (largest object motion during the
    approach), ``opening_closed`` (m, after closing), ``physics_s`` (wall time)."""

    success: bool
    reason: str | None
    held: list[int] = field(default_factory=list)
    touched_after_close: list[int] = field(default_factory=list)
    reached: bool = True
    stop_height: float = 0.0
    displacement: float = 0.0
    tilt_deg: float = 0.0
    opening_closed: float = 0.0
    disturbed: bool = False
    physics_s: float = 0.0

    def details(self) -> dict:
        return {
            "reached": self.reached,
            "stop_height": round(self.stop_height, 5),
            "displacement": round(self.displacement, 5),
            "tilt_deg": round(self.tilt_deg, 3),
            "opening_closed": round(self.opening_closed, 5),
            "disturbed": self.disturbed,
        }


def _tilt_deg(q0, q1) -> float:
    """Angle (degrees) of the rotation from quaternion q0 to q1."""
    dot = abs(float(np.dot(np.asarray(q0), np.asarray(q1))))
    return math.degrees(2 * math.acos(min(1.0, dot)))


def execute_grasp(
    world: World, gripper: Gripper, grasp: WorldGrasp, motion: MotionConfig, on_closed=None
) -> Outcome:
    """Run the whole grasp in ``world`` with ``gripper`` (spawned here, left in place so the
    caller can look at the end state; call ``gripper.remove()`` afterwards). ``on_closed``: a
    function called once the fingers have closed (e.g. to take a picture)."""
    start = time.perf_counter()
    bodies = list(world.objects)
    before = {b: world.pose(b) for b in bodies}
    gripper.spawn(grasp.tcp + [0.0, 0.0, motion.approach_height], grasp.yaw, grasp.opening)

    def contact() -> bool:
        return any(gripper.touching(b) > motion.contact_stop_force for b in bodies)

    reached = gripper.move_to(grasp.tcp, motion.approach_speed, guard=contact)
    stop_height = float(gripper.position[2])
    displacement, tilt = 0.0, 0.0
    for b in bodies:
        position, orientation = world.pose(b)
        displacement = max(displacement, float(np.linalg.norm(position - before[b][0])))
        tilt = max(tilt, _tilt_deg(orientation, before[b][1]))
    outcome = Outcome(False, None, reached=reached, stop_height=stop_height,
                      displacement=displacement, tilt_deg=tilt)  # fmt: skip
    outcome.disturbed = (
        displacement > motion.collision_displacement or tilt > motion.collision_tilt_deg
    )

    gripper.set_opening(0.0)
    gripper.wait(motion.close_time)
    outcome.opening_closed = gripper.opening()
    outcome.touched_after_close = [b for b in bodies if all(gripper.pad_contact(b))]
    if on_closed is not None:
        on_closed()

    gripper.move_to(gripper.position + [0.0, 0.0, motion.lift_height], motion.lift_speed)
    gripper.shake(motion.shake_time, motion.shake_amplitude, motion.shake_frequency)
    gripper.wait(motion.hold_time)
    outcome.held = [
        b
        for b in bodies
        if all(gripper.pad_contact(b)) and world.lowest_point(b) >= motion.lifted_height
    ]
    outcome.success = bool(outcome.held)
    if not outcome.success:
        if outcome.disturbed:
            outcome.reason = "collision"
        else:
            outcome.reason = "slipped" if outcome.touched_after_close else "missed"
    outcome.physics_s = time.perf_counter() - start
    return outcome


def release(world: World, gripper: Gripper, settle_time: float) -> None:
    """Take the gripper away (whatever it holds drops) and let the objects settle."""
    gripper.remove()
    world.settle(settle_time)
