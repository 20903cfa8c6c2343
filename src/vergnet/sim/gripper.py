"""A parallel-jaw gripper moved as a free body: its own small URDF, position and force control.

The URDF (written once per process from ``GripperConfig``): a box palm and two box fingers on
prismatic joints along the palm's x axis (the opening direction). Joint value q is the distance
of a finger pad's inner face from the centre, so the opening is 2 q, in [0, max_opening]. A gear
constraint (ratio -1) couples the fingers, as the single motor of a real parallel gripper does:
the object is squeezed from both sides at once and cannot push one finger back. Closing drives
both joints to 0 under POSITION_CONTROL with the motor force limited to ``grip_force`` N.

The palm hangs on a fixed constraint to the world whose pivot is moved step by step
(``changeConstraint``, at most ``hold_force`` N): no arm kinematics. Positions given to this
class are those of the TCP, the point midway between the fingertips; the fingers point down (-z).
"""

from __future__ import annotations

import hashlib
import json
import math
import tempfile
from pathlib import Path

import numpy as np
import pybullet as p

from vergnet.io import atomic_write_text
from vergnet.sim.config import GripperConfig

_LINK = """  <link name="{name}">
    <inertial><origin xyz="{cx} 0 {cz}"/><mass value="{mass}"/>
      <inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/></inertial>
    <visual><origin xyz="{cx} 0 {cz}"/><geometry><box size="{sx} {sy} {sz}"/></geometry>
      <material name="{name}_grey"><color rgba="{rgba}"/></material></visual>
    <collision><origin xyz="{cx} 0 {cz}"/><geometry><box size="{sx} {sy} {sz}"/></geometry>
    </collision>
  </link>
"""
_JOINT = """  <joint name="{name}_joint" type="prismatic">
    <parent link="palm"/><child link="{name}"/>
    <origin xyz="0 0 {z}"/><axis xyz="{axis} 0 0"/>
    <limit lower="0" upper="{upper}" effort="{force}" velocity="{speed}"/>
  </joint>
"""


def gripper_urdf(config: GripperConfig) -> str:
    """The URDF text for ``config`` (the palm frame is the palm's centre)."""
    t, w, length = config.finger_thickness, config.finger_width, config.finger_length
    q = config.max_opening / 2
    palm_x = 2 * (q + t) + 0.01
    links = _LINK.format(
        name="palm", cx=0, cz=0, mass=config.palm_mass, i=1e-4,
        sx=palm_x, sy=max(w, 0.03), sz=config.palm_height, rgba="0.35 0.35 0.38 1",
    )  # fmt: skip
    joints = ""
    for name, side in (("left", -1), ("right", 1)):
        links += _LINK.format(
            name=name, cx=side * t / 2, cz=-length / 2, mass=config.finger_mass, i=1e-5,
            sx=t, sy=w, sz=length, rgba="0.12 0.12 0.12 1",
        )  # fmt: skip
        joints += _JOINT.format(
            name=name, z=-config.palm_height / 2, axis=side, upper=q,
            force=config.grip_force, speed=config.close_speed,
        )  # fmt: skip
    return f'<?xml version="1.0"?>\n<robot name="vergnet_gripper">\n{links}{joints}</robot>\n'


def urdf_path(config: GripperConfig) -> Path:
    """The URDF written to the temporary folder, named by a hash of its text (written once)."""
    text = gripper_urdf(config)
    digest = hashlib.sha1(text.encode()).hexdigest()[:12]
    path = Path(tempfile.gettempdir()) / f"vergnet-gripper-{digest}.urdf"
    if not path.is_file():
        atomic_write_text(path, text)
    return path


def yaw_quaternion(yaw: float) -> list[float]:
    return list(p.getQuaternionFromEuler([0.0, 0.0, float(yaw)]))


class Gripper:
    """A gripper in a world. ``tcp_offset``: palm centre to TCP (m, along -z)."""

    def __init__(self, client: int, config: GripperConfig, time_step: float):
        self.client = client
        self.config = config
        self.dt = time_step
        self.tcp_offset = config.palm_height / 2 + config.finger_length
        self.body: int | None = None
        self.constraint: int | None = None
        self.position = np.zeros(3)  # commanded TCP position
        self.yaw = 0.0

    # --- life cycle ---------------------------------------------------------------------------

    def spawn(self, tcp, yaw: float, opening: float) -> None:
        """Place the gripper with its TCP at ``tcp`` (3,), opening direction at ``yaw`` rad about
        world z, fingers ``opening`` m apart (clipped to the range)."""
        c, cfg = self.client, self.config
        self.yaw = float(yaw)
        self.position = np.asarray(tcp, dtype=np.float64)
        orn = yaw_quaternion(self.yaw)
        palm = self.position + [0.0, 0.0, self.tcp_offset]
        self.body = p.loadURDF(str(urdf_path(cfg)), palm.tolist(), orn, physicsClientId=c)
        half = float(np.clip(opening, 0.0, cfg.max_opening)) / 2
        for joint in (0, 1):
            p.changeDynamics(
                self.body, joint, lateralFriction=cfg.lateral_friction,
                spinningFriction=cfg.spinning_friction, rollingFriction=cfg.rolling_friction,
                physicsClientId=c,
            )  # fmt: skip
            p.resetJointState(self.body, joint, half, physicsClientId=c)
        gear = p.createConstraint(
            self.body, 0, self.body, 1, p.JOINT_GEAR, [1, 0, 0], [0, 0, 0], [0, 0, 0],
            physicsClientId=c,
        )  # fmt: skip
        p.changeConstraint(gear, gearRatio=-1, erp=0.2, maxForce=5 * cfg.grip_force,
                           physicsClientId=c)  # fmt: skip
        self.constraint = p.createConstraint(
            self.body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], palm.tolist(),
            childFrameOrientation=orn, physicsClientId=c,
        )  # fmt: skip
        self._hold_pose()
        self.set_opening(2 * half)

    def remove(self) -> None:
        if self.body is not None:
            p.removeConstraint(self.constraint, physicsClientId=self.client)
            p.removeBody(self.body, physicsClientId=self.client)
        self.body = self.constraint = None

    # --- commands -----------------------------------------------------------------------------

    def _hold_pose(self) -> None:
        palm = self.position + [0.0, 0.0, self.tcp_offset]
        p.changeConstraint(
            self.constraint, palm.tolist(), yaw_quaternion(self.yaw),
            maxForce=self.config.hold_force, physicsClientId=self.client,
        )  # fmt: skip

    def set_opening(self, opening: float, force: float | None = None) -> None:
        """Drive the fingers towards ``opening`` m (clipped) with at most ``force`` N each."""
        half = float(np.clip(opening, 0.0, self.config.max_opening)) / 2
        for joint in (0, 1):
            p.setJointMotorControl2(
                self.body, joint, p.POSITION_CONTROL, targetPosition=half,
                force=self.config.grip_force if force is None else force,
                maxVelocity=self.config.close_speed, physicsClientId=self.client,
            )  # fmt: skip

    def opening(self) -> float:
        """The fingers' current opening, m (mean of the two joints, times 2)."""
        q = [p.getJointState(self.body, j, physicsClientId=self.client)[0] for j in (0, 1)]
        return float(q[0] + q[1])

    def move_to(self, tcp, speed: float, guard=None) -> bool:
        """Move the TCP in a straight line at ``speed`` m/s, one step per time step.

        ``guard``: a function called after every step; a true result stops the move there (the
        gripper then holds where it is). Returns True when the target was reached.
        """
        start, target = self.position.copy(), np.asarray(tcp, dtype=np.float64)
        steps = max(1, math.ceil(np.linalg.norm(target - start) / (speed * self.dt)))
        for i in range(1, steps + 1):
            self.position = start + (target - start) * (i / steps)
            self._hold_pose()
            p.stepSimulation(physicsClientId=self.client)
            if guard is not None and guard():
                return False
        return True

    def wait(self, seconds: float) -> None:
        for _ in range(max(0, round(seconds / self.dt))):
            p.stepSimulation(physicsClientId=self.client)

    def shake(self, seconds: float, amplitude: float, frequency: float) -> None:
        """Move the TCP on a horizontal circle of radius ``amplitude`` m at ``frequency`` Hz,
        starting and ending at rest where it is (a smooth ramp of the radius)."""
        centre = self.position.copy()
        steps = max(0, round(seconds / self.dt))
        for i in range(1, steps + 1):
            t = i * self.dt
            ramp = math.sin(math.pi * i / steps) if steps else 0.0  # 0 -> 1 -> 0
            phase = 2 * math.pi * frequency * t
            offset = amplitude * ramp * np.array([math.cos(phase) - 1, math.sin(phase), 0.0])
            self.position = centre + offset
            self._hold_pose()
            p.stepSimulation(physicsClientId=self.client)
        self.position = centre
        self._hold_pose()

    # --- sensing ------------------------------------------------------------------------------

    def touching(self, body: int, min_force: float = 0.0) -> float:
        """Total normal force (N) between any gripper link and ``body`` (0 when not touching)."""
        points = p.getContactPoints(self.body, body, physicsClientId=self.client)
        return float(sum(pt[9] for pt in points if pt[9] > min_force))

    def pad_contact(self, body: int) -> tuple[bool, bool]:
        """(left, right): whether each finger touches ``body`` with its inner pad, i.e. with a
        contact normal within 60 degrees of the opening axis (not with a fingertip on top)."""
        axis = np.array([math.cos(self.yaw), math.sin(self.yaw), 0.0])
        result = []
        for link in (0, 1):
            points = p.getContactPoints(self.body, body, link, -1, physicsClientId=self.client)
            result.append(any(abs(np.dot(pt[7], axis)) > 0.5 and pt[9] > 0 for pt in points))
        return result[0], result[1]

    def tcp(self) -> np.ndarray:
        """Where the TCP actually is (the palm may lag its command slightly)."""
        position, _ = p.getBasePositionAndOrientation(self.body, physicsClientId=self.client)
        return np.asarray(position) - [0.0, 0.0, self.tcp_offset]

    def settings(self) -> dict:
        return {**json.loads(json.dumps(vars(self.config))), "tcp_offset": self.tcp_offset}
