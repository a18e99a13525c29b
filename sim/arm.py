"""A Franka Panda arm: IK trajectory planning and torque-controlled joint impedance.

The controller is a computed-torque law: feedforward inverse dynamics along the
desired trajectory (gravity, Coriolis and inertia of the arm, not of the tool or the
food) plus joint-space stiffness and damping. Its output is the desired effort (E1);
an actuator model with lag and torque limits turns it into the applied effort (E2), so
the two differ under load, and the food's stiffness changes the closed-loop dynamics.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicSpline

from beliefplan.errors import SimulationError
from beliefplan.sim._bullet import p, pybullet_data

N_JOINTS = 7
EE_LINK = 11  # panda_grasptarget
FT_JOINT = 7  # fixed joint panda_joint8 between link 7 and the hand
FINGERS = (9, 10)
TORQUE_LIMIT = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
KP = np.array([300.0, 300.0, 300.0, 300.0, 60.0, 40.0, 15.0])
KD = np.array([25.0, 25.0, 25.0, 25.0, 4.0, 2.5, 1.0])
ACTUATOR_LAG = 0.008  # s, first-order current loop
REST = [0.0, 0.2, 0.0, -2.0, 0.0, 2.2, 0.785]
TOOL_REACH = 0.12  # m from the grasp point to the farthest tool tip
KNOT_DT = 0.2  # s between IK knots; the joint spline fills in between
ID_STRIDE = 8  # inverse dynamics every few steps, interpolated (it varies slowly)


@dataclass(frozen=True)
class JointTrajectory:
    """Desired joint motion sampled at every physics step.

    Attributes
    ----------
    q, qd, qdd : numpy.ndarray, shape (N, 7)
        Desired positions, velocities and accelerations.
    tau_ff : numpy.ndarray, shape (N, 7)
        Feedforward inverse-dynamics torques along it.
    """

    q: np.ndarray
    qd: np.ndarray
    qdd: np.ndarray
    tau_ff: np.ndarray


class Arm:
    """One Panda on the table.

    Parameters
    ----------
    name : str
        "left" or "right".
    base : sequence of float, length 3
    client : int
        PyBullet physics client id.
    """

    def __init__(self, name: str, base, client: int):
        self.name, self.client = name, client
        self.robot = p.loadURDF(
            "franka_panda/panda.urdf", base, useFixedBase=True,
            flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=client,
        )
        self.joints = list(range(N_JOINTS))
        info = [p.getJointInfo(self.robot, j, physicsClientId=client) for j in self.joints]
        self.lower = [i[8] for i in info]
        self.upper = [i[9] for i in info]
        p.enableJointForceTorqueSensor(self.robot, FT_JOINT, True, physicsClientId=client)
        # torque control needs the default velocity motors switched off
        p.setJointMotorControlArray(self.robot, self.joints, p.VELOCITY_CONTROL,
                                    forces=[0.0] * N_JOINTS, physicsClientId=client)
        self.tool: int | None = None
        self.constraint: int | None = None
        self.reset(REST)

    def reset(self, q) -> None:
        """Teleport to joint positions q (7,) with zero velocity; fingers closed on a handle."""
        for j, v in zip(self.joints, q, strict=True):
            p.resetJointState(self.robot, j, float(v), 0.0, physicsClientId=self.client)
        for f in FINGERS:
            p.resetJointState(self.robot, f, 0.006, 0.0, physicsClientId=self.client)
        p.setJointMotorControlArray(self.robot, list(FINGERS), p.POSITION_CONTROL,
                                    targetPositions=[0.006, 0.006], forces=[40.0, 40.0],
                                    physicsClientId=self.client)

    def ee_pose(self):
        """World position (3,) and quaternion (4,) of the grasp point."""
        s = p.getLinkState(self.robot, EE_LINK, computeForwardKinematics=1,
                           physicsClientId=self.client)
        return s[4], s[5]

    def ik(self, position, orientation, seed_q, action: str, repeats: int = 3) -> list[float]:
        """Joint solution within limits, repeated from ``seed_q`` until it converges.

        Plain ``calculateInverseKinematics`` can leave the limits; repeating it from
        the last good pose converges within them.
        """
        c = self.client
        q = list(seed_q)
        for _ in range(repeats):
            for j, v in zip(self.joints, q, strict=True):
                p.resetJointState(self.robot, j, v, physicsClientId=c)
            sol = p.calculateInverseKinematics(
                self.robot, EE_LINK, position, orientation,
                lowerLimits=self.lower + [0.0, 0.0], upperLimits=self.upper + [0.04, 0.04],
                jointRanges=[u - lo for u, lo in zip(self.upper, self.lower, strict=True)]
                + [0.04, 0.04],
                restPoses=list(REST) + [0.006, 0.006], maxNumIterations=30,
                residualThreshold=1e-5, physicsClientId=c,
            )
            q = [min(max(v, lo), u) for v, lo, u in
                 zip(sol[:N_JOINTS], self.lower, self.upper, strict=True)]
        for j, v in zip(self.joints, q, strict=True):
            p.resetJointState(self.robot, j, v, physicsClientId=c)
        state = p.getLinkState(self.robot, EE_LINK, computeForwardKinematics=1,
                               physicsClientId=c)
        # the tool tip sits TOOL_REACH beyond the grasp point: turn orientation error into
        # tip displacement so a tilted solution cannot pass on position alone
        turn = 2.0 * math.acos(min(1.0, abs(float(np.dot(state[5], orientation)))))
        err = float(np.linalg.norm(np.array(state[4]) - np.asarray(position))) + TOOL_REACH * turn
        if err > 0.005:
            raise SimulationError(
                f"{self.name} arm cannot reach {np.round(position, 3).tolist()} "
                f"(IK error at the tool tip {err * 1000:.1f} mm)", action=action)
        return q

    def plan(self, times, positions, orientations, dt: float, n_steps: int,
             action: str) -> JointTrajectory:
        """IK at knots along a Cartesian path, splined in joint space.

        Parameters
        ----------
        times : numpy.ndarray, shape (K,)
            Knot times, s, starting at 0.
        positions : numpy.ndarray, shape (K, 3)
            Grasp-point positions.
        orientations : numpy.ndarray, shape (K, 4)
            Grasp-frame quaternions.
        dt : float
            Physics step.
        n_steps : int
            Steps to sample.
        action : str
            For error messages.
        """
        q_knots, q = [], REST
        for i, (pos, orn) in enumerate(zip(positions, orientations, strict=True)):
            if i and np.array_equal(pos, positions[i - 1]) and np.array_equal(
                    orn, orientations[i - 1]):
                q_knots.append(q)  # a hold: same pose, same joints
                continue
            # the first knot starts from the rest pose; later ones from their neighbour
            q = self.ik(pos.tolist(), orn.tolist(), q, action, repeats=3 if i == 0 else 1)
            q_knots.append(q)
        spline = CubicSpline(times, np.array(q_knots), bc_type="clamped")
        t = np.minimum(np.arange(n_steps) * dt, times[-1])
        qd_, qdd_ = spline(t, 1), spline(t, 2)
        q_ = spline(t)
        fingers = [0.006, 0.006]
        idx = np.unique(np.r_[np.arange(0, n_steps, ID_STRIDE), n_steps - 1])
        tau_k = np.array([
            p.calculateInverseDynamics(self.robot, q_[i].tolist() + fingers,
                                       qd_[i].tolist() + [0.0, 0.0],
                                       qdd_[i].tolist() + [0.0, 0.0],
                                       physicsClientId=self.client)[:N_JOINTS]
            for i in idx
        ])
        steps = np.arange(n_steps)
        tau = np.stack([np.interp(steps, idx, tau_k[:, j]) for j in range(N_JOINTS)], axis=1)
        return JointTrajectory(q_, qd_, qdd_, tau)

    def attach(self, tool: int) -> None:
        """Hold a tool in the fingers: teleport it to the grasp frame and fix it there."""
        self.detach()
        pos, orn = self.ee_pose()
        c = self.client
        p.resetBasePositionAndOrientation(tool, pos, orn, physicsClientId=c)
        p.resetBaseVelocity(tool, [0, 0, 0], [0, 0, 0], physicsClientId=c)
        for link in range(-1, p.getNumJoints(self.robot, physicsClientId=c)):
            p.setCollisionFilterPair(self.robot, tool, link, -1, 0, physicsClientId=c)
        self.constraint = p.createConstraint(self.robot, EE_LINK, tool, -1, p.JOINT_FIXED,
                                             [0, 0, 0], [0, 0, 0], [0, 0, 0], physicsClientId=c)
        p.changeConstraint(self.constraint, maxForce=2000.0, physicsClientId=c)
        self.tool = tool

    def detach(self) -> None:
        """Let go of the held tool (it stays where it is)."""
        if self.constraint is not None:
            p.removeConstraint(self.constraint, physicsClientId=self.client)
        self.constraint, self.tool = None, None


def search_path() -> str:
    """Where the Panda URDF lives."""
    return pybullet_data.getDataPath()
