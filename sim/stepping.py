"""The kitchen's physics loop: joint control, contact forces and sensing, step by step.

A probe or a knife press runs the loop once: a thousand-odd PyBullet steps in which both
arms' torque controllers follow their planned joint trajectories, the contact models
(:mod:`beliefplan.sim.material`) push the working tools and the food apart, and the
recorded arms' poses, torques and wrist readings are logged. Kept apart from
:class:`~beliefplan.sim.kitchen.Kitchen`, which builds the scene, places the object, plans
the trajectories the loop follows and turns its raw signals into recordings. ``DT`` (the
physics time step), ``ARMS`` and ``MAX_FORCE`` are defined here and importable from
:mod:`beliefplan.sim.kitchen` as before.
"""

from __future__ import annotations

import math
from itertools import chain

import numpy as np

from beliefplan.errors import SimulationError
from beliefplan.sim import sensors
from beliefplan.sim._bullet import p
from beliefplan.sim.arm import ACTUATOR_LAG, EE_LINK, FT_JOINT, KD, KP, N_JOINTS, TORQUE_LIMIT
from beliefplan.sim.food.catalog import top_height

DT = 1.0 / sensors.PHYSICS_RATE
ARMS = ("left", "right")
MAX_FORCE = 400.0  # N; beyond this the contact state has exploded


def _run_steps(kitchen, action, obj, plan, trajs, tips, contacts, link, hinge, spec, n_steps,
               floor_z, slips, on_step):
    """The physics loop of ``kitchen``: control, contact forces, sensing. Returns raw
    per-step signals.

    Plain Python floats and lists throughout: at 14 joints and a handful of forces,
    numpy's per-call overhead costs more than the arithmetic. ``slips``
    (:class:`~beliefplan.sim.faults.Slip`) slide held tools into the gripper.
    """
    c = kitchen.client
    robots = [kitchen.arms[n].robot for n in ARMS]
    joints = list(range(N_JOINTS))
    nj = N_JOINTS
    q_des = np.concatenate([trajs[n].q for n in ARMS], axis=1).tolist()
    qd_des = np.concatenate([trajs[n].qd for n in ARMS], axis=1).tolist()
    tau_ff = np.concatenate([trajs[n].tau_ff for n in ARMS], axis=1).tolist()
    kp, kd = np.tile(KP, 2).tolist(), np.tile(KD, 2).tolist()
    limit = np.tile(TORQUE_LIMIT, 2).tolist()
    alpha = DT / ACTUATOR_LAG
    tau = list(tau_ff[0])
    e1_log, e2_log = [], []
    rec = [i for i, n in enumerate(ARMS) if n in spec.recorded]
    read = [joints + [FT_JOINT] if i in rec else joints for i in range(len(ARMS))]
    ft0, ft1 = 0 in rec, 1 in rec
    work = [i for i, n in enumerate(ARMS) if n in tips]
    sensed = sorted(set(rec) | set(work))
    pose_log = {i: [] for i in rec}
    wrench_log = {i: [] for i in rec}
    load_log = {i: [] for i in rec}
    cons = {i: kitchen.arms[ARMS[i]].constraint for i in work}
    tool_ids = {i: kitchen.arms[ARMS[i]].tool for i in work}
    tip_len = {i: tips[ARMS[i]] for i in work}
    axial = {i: contacts[ARMS[i]] for i in work}
    tops = {i: top_height(obj.shape, obj.dims, *plan.entries[ARMS[i]]) for i in work}
    left, right = ARMS.index("left"), ARMS.index("right")
    food = kitchen._food_body
    # the food is steadied on the board: its frame is read once, not every step
    fpos, forn = p.getBasePositionAndOrientation(food, physicsClientId=c)
    fyaw = math.atan2(2.0 * (forn[3] * forn[2] + forn[0] * forn[1]),
                      1.0 - 2.0 * (forn[1] ** 2 + forn[2] ** 2))
    cy, sy = math.cos(fyaw), math.sin(fyaw)
    prev_theta, prev_depth = 0.0, {i: None for i in work}
    if hinge is not None:
        hinge_x, hinge_z = plan.hinge
        hinge_angle, top_right = plan.hinge_angle, tops[right]
        c0, s0 = math.cos(hinge_angle), math.sin(hinge_angle)
    tip_w, local = [None, None], [None, None]
    torque = p.TORQUE_CONTROL
    world = p.WORLD_FRAME
    # bound once: the loop runs a thousand times per probe
    get_states, set_motors, link_state = p.getJointStates, p.setJointMotorControlArray, \
        p.getLinkState
    push, joint_state, constraint_state = p.applyExternalForce, p.getJointState, \
        p.getConstraintState
    matrix, step = p.getMatrixFromQuaternion, p.stepSimulation
    forces = {i: [0.0, 0.0, 0.0] for i in work}
    # physics step -> (arm index, slid distance, tip length): the holding constraint's
    # child pivot moves up the tool axis, and the tip the contact model sees with it
    slide = {}
    for slip in slips:
        i = ARMS.index(slip.arm)
        for k, d in slip.offsets():
            slide.setdefault(k, []).append((i, d, tips[slip.arm] - d))
    for k in range(n_steps):
        if slide and k in slide:
            for i, d, length in slide[k]:
                p.changeConstraint(cons[i], jointChildPivot=[0.0, 0.0, d],
                                   physicsClientId=c)
                tip_len[i] = length
        # a recorded arm's wrist F/T reading of the previous step comes with its joint
        # states (one call, not two)
        js0 = get_states(robots[0], read[0], physicsClientId=c)
        js1 = get_states(robots[1], read[1], physicsClientId=c)
        if k:
            if ft0:
                wrench_log[0].append(js0[nj][2])
            if ft1:
                wrench_log[1].append(js1[nj][2])
        ff, qk, qdk = tau_ff[k], q_des[k], qd_des[k]
        e1 = [f + g * (q - st[0]) + d * (qd - st[1]) for f, g, q, st, d, qd
              in zip(ff, kp, qk, chain(js0[:nj], js1[:nj]), kd, qdk, strict=True)]
        # actuator: first-order lag, then the torque limit
        tau = [lim if (t := u + alpha * (e - u)) > lim else (-lim if t < -lim else t)
               for u, e, lim in zip(tau, e1, limit, strict=True)]
        e1_log.append(e1)
        e2_log.append(tau)
        set_motors(robots[0], joints, torque, forces=tau[:nj], physicsClientId=c)
        set_motors(robots[1], joints, torque, forces=tau[nj:], physicsClientId=c)
        for i in sensed:
            ls = link_state(robots[i], EE_LINK, physicsClientId=c)
            if i in pose_log:
                pose_log[i].append(ls)
            if i not in tip_len:
                continue
            m = matrix(ls[5])
            L = tip_len[i]
            r0, r1, r2 = m[2] * L, m[5] * L, m[8] * L
            pos = ls[4]
            pw = (pos[0] + r0, pos[1] + r1, pos[2] + r2)
            tip_w[i] = pw
            dx, dy = pw[0] - fpos[0], pw[1] - fpos[1]
            local[i] = (cy * dx + sy * dy, -sy * dx + cy * dy, pw[2] - fpos[2])
            if not pw[2] > floor_z:
                raise SimulationError(
                    f"{ARMS[i]} {spec.tools[ARMS[i]]} tunnelled through the food to "
                    f"z={pw[2]:.4f} m", action=action, step=k)
        for i in work:
            f = forces[i]
            f[0] = f[1] = 0.0
            if hinge is not None and i == right:
                f[2] = 0.0
                continue
            # penetration rate by finite difference of the depth the model sees
            depth = tops[i] - local[i][2]
            rate = 0.0 if prev_depth[i] is None else (depth - prev_depth[i]) / DT
            prev_depth[i] = depth
            f[2] = axial[i].force(depth, rate, DT)
        if link is not None:
            (xr, yr, zr), (xl, yl, zl) = local[right], local[left]
            inserted = tops[right] - zr > 0.002 and tops[left] - zl > 0.002
            dist = math.hypot(xl - xr, yl - yr)
            f = link.force(dist - plan.gauge) if inserted and dist > 1e-6 else 0.0
            ux, uy = ((xl - xr) / dist, (yl - yr) / dist) if f else (0.0, 0.0)
            wx, wy = cy * ux - sy * uy, sy * ux + cy * uy
            forces[right][0] += f * wx
            forces[right][1] += f * wy
            forces[left][0] -= f * wx
            forces[left][1] -= f * wy
        if hinge is not None:
            x_rel, z_rel = local[right][0] - hinge_x, local[right][2] - hinge_z
            rad = math.hypot(x_rel, z_rel)
            cp, sp = x_rel / rad, z_rel / rad  # direction of the lever from the hinge
            theta = math.atan2(z_rel, x_rel) - hinge_angle
            rate = (theta - prev_theta) / DT
            prev_theta = theta
            ct, st = cp * c0 + sp * s0, sp * c0 - cp * s0  # cos, sin of theta
            # depth measured in the frame of the half that turns with the fork, and its
            # rate from that depth (the arc itself lifts the tip in the world frame)
            depth = top_right - (hinge_z - st * x_rel + ct * z_rel)
            d_rate = 0.0 if prev_depth[right] is None else (depth - prev_depth[right]) / DT
            prev_depth[right] = depth
            f_ax = axial[right].force(depth, d_rate, DT)
            lever = (hinge.moment(theta, rate) if depth > 0.002 else 0.0) / rad
            fx = -st * f_ax + lever * sp
            f = forces[right]
            f[0] += cy * fx
            f[1] += sy * fx
            f[2] += ct * f_ax - lever * cp
        for i in work:
            f = forces[i]
            mag = math.sqrt(f[0] * f[0] + f[1] * f[1] + f[2] * f[2])
            if not mag < MAX_FORCE:
                raise SimulationError(
                    f"contact force on the {ARMS[i]} {spec.tools[ARMS[i]]} exploded "
                    f"({mag:.1f} N)", action=action, step=k)
            if mag > 0.0:
                push(tool_ids[i], -1, f, tip_w[i], world, physicsClientId=c)
                push(food, -1, [-f[0], -f[1], -f[2]], tip_w[i], world, physicsClientId=c)
        step(physicsClientId=c)
        if on_step is not None:
            on_step(k)
        # reaction forces exist only after a step: a reading before the first one would
        # be left over from the previous probe
        for i in rec:
            load_log[i].append(constraint_state(cons[i], physicsClientId=c)
                               if i in cons else (0.0,) * 6)
    for i in rec:  # the last step's wrist reading
        wrench_log[i].append(joint_state(robots[i], FT_JOINT, physicsClientId=c)[2])
    e1_arr, e2_arr = np.array(e1_log), np.array(e2_log)
    out = {}
    for i in rec:
        poses = np.array([ls[4] + ls[5] for ls in pose_log[i]])
        sl = slice(i * nj, (i + 1) * nj)
        out[ARMS[i]] = (poses[:, :3], poses[:, 3:], e1_arr[:, sl], e2_arr[:, sl],
                        np.array(wrench_log[i]), np.array(load_log[i]))
    return out
