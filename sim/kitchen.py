"""The simulated kitchen: two Panda arms, tools, a cutting board and a food object.

The physics loop a probe or a knife press runs is in :mod:`beliefplan.sim.stepping`.
"""

from __future__ import annotations

import copy
import math

import numpy as np

from beliefplan.errors import InvalidInputError, KitchenClosedError, SimulationError
from beliefplan.recording import HapticRecording
from beliefplan.sim import manipulation, sensors
from beliefplan.sim._bullet import p
from beliefplan.sim.actions import (
    ActionSpec,
    get_action,
    plan_action,
    resolve_params,
    sample_timeline,
)
from beliefplan.sim.arm import KNOT_DT, N_JOINTS, REST, Arm, JointTrajectory, search_path
from beliefplan.sim.faults import (
    Faults,
    apply_sensor_faults,
    draw_slips,
    fault_generator,
    object_generator,
)
from beliefplan.sim.food.catalog import FoodObject
from beliefplan.sim.food.catalogs import Catalog
from beliefplan.sim.manipulation import Outcome
from beliefplan.sim.material import FORK, AxialContact, BendHinge, CohesiveLink, knife_geometry
from beliefplan.sim.robots import Robot
from beliefplan.sim.stepping import ARMS, DT, _run_steps
from beliefplan.sim.stepping import MAX_FORCE as MAX_FORCE  # importable from here, as before
from beliefplan.sim.tools import SPECS, create_tool

# DT (the physics time step), ARMS and MAX_FORCE are the physics loop's (stepping.py)
BOARD_TOP = 0.015
FOOD_XY = (0.5, 0.0)
ARM_BASES = {"left": (0.0, 0.32, 0.0), "right": (0.0, -0.32, 0.0)}
#: How far the middle of a tilted blade may stay above the board while its edge meets it,
#: m (half a 10 cm blade at about 7 degrees of wrist tilt).
TILT_ALLOWANCE = 0.006


class Kitchen:
    """One PyBullet world with two Panda arms, two forks, a knife and two spatulas.

    Parameters
    ----------
    seed : int
        Seeds every stochastic part (object sampling, sensor noise, taxel spread)
        through ``numpy.random.SeedSequence``; the same seed and calls give
        bit-identical recordings.
    gui : bool
        Open PyBullet's GUI instead of the DIRECT (headless) client.
    faults : Faults or mapping, optional
        Fault injection (:class:`beliefplan.sim.faults.Faults`: channel dropout, noise
        bursts, tool slip); also settable later as ``kitchen.faults``. Default: none, and
        then nothing differs from a kitchen without fault injection.
    catalog : Catalog or path, optional
        The food catalog :meth:`sample_object` draws from
        (:class:`~beliefplan.sim.food.catalogs.Catalog`, or the path of a user's catalog
        file); default: the built-in one. Its categories' instances of built-in categories
        are drawn exactly as in a kitchen without it.
    robot : str or Robot, optional
        The robot whose sensors record the probes and whose arms move the tools
        (:mod:`beliefplan.sim.robots`: ``"panda"``, the default, or ``"pr2"``, the paper's).
    sensor_noise : float, optional
        Multiplier on every channel's noise std, in [0, 100] (default: the robot's, 1).
    variability : float, optional
        Multiplier on the within-category spread of the instances the kitchen samples
        (:meth:`Catalog.with_variability
        <beliefplan.sim.food.catalogs.Catalog.with_variability>`), in [0, 100]; default:
        the catalog's own (1).

    Notes
    -----
    Each instance owns its own physics client, so kitchens can live side by side.
    """

    def __init__(self, seed: int = 0, gui: bool = False, faults: Faults | None = None,
                 catalog: Catalog | None = None, robot: str | Robot | None = None,
                 sensor_noise: float | None = None, variability: float | None = None):
        if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or seed < 0:
            raise InvalidInputError(f"seed must be a non-negative integer; got {seed!r}")
        self.seed = int(seed)
        self.faults = faults
        self.robot = Robot.coerce(robot, sensor_noise)
        self.catalog = Catalog.coerce(catalog)
        if variability is not None:
            self.catalog = self.catalog.with_variability(variability)
        seq = np.random.SeedSequence(self.seed)
        sensor_seq, object_seq, probe_seq = seq.spawn(3)
        self._fault_seq = seq.spawn(1)[0]  # a 4th child: the first three stay as they were
        self.rng = np.random.default_rng(object_seq)
        self._probe_rng = np.random.default_rng(probe_seq)
        self.client = p.connect(p.GUI if gui else p.DIRECT)
        if self.client < 0:
            raise SimulationError("could not connect to a PyBullet physics server")
        c = self.client
        p.setAdditionalSearchPath(search_path(), physicsClientId=c)
        p.setGravity(0, 0, -9.81, physicsClientId=c)
        p.setTimeStep(DT, physicsClientId=c)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=c)
        table = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.5, 0.7, 0.35],
                                       physicsClientId=c)
        self.table = p.createMultiBody(0, table, -1, [0.45, 0.0, -0.35], physicsClientId=c)
        board = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.16, 0.2, BOARD_TOP / 2],
                                       physicsClientId=c)
        board_vis = p.createVisualShape(p.GEOM_BOX, halfExtents=[0.16, 0.2, BOARD_TOP / 2],
                                        rgbaColor=[0.7, 0.5, 0.3, 1], physicsClientId=c)
        self.board = p.createMultiBody(0, board, board_vis, [*FOOD_XY, BOARD_TOP / 2],
                                       physicsClientId=c)
        p.changeDynamics(self.board, -1, lateralFriction=0.8, physicsClientId=c)
        self.arms = {name: Arm(name, base, c) for name, base in ARM_BASES.items()}
        # hands working 3 cm apart overlap in their collision boxes; the tools are kept
        # vertical for a one-axis contact model, so the two arms do not collide
        left, right = self.arms["left"].robot, self.arms["right"].robot
        n_links = p.getNumJoints(left, physicsClientId=c)
        for i in range(-1, n_links):
            for j in range(-1, n_links):
                p.setCollisionFilterPair(left, right, i, j, 0, physicsClientId=c)
        parking = [(0.25, 0.55), (0.3, 0.55), (0.35, 0.55), (0.25, -0.55), (0.3, -0.55)]
        kinds = ["fork", "fork", "knife", "spatula", "spatula"]
        self.tools = {}
        for kind, xy in zip(kinds, parking, strict=True):
            tid = create_tool(kind, [xy[0], xy[1], 0.02], c)
            self.tools.setdefault(kind, []).append(tid)
            lying = p.getQuaternionFromEuler([math.pi / 2, 0, 0])
            p.resetBasePositionAndOrientation(tid, [xy[0], xy[1], 0.02], lying,
                                              physicsClientId=c)
            p.changeDynamics(tid, -1, mass=0.0, physicsClientId=c)
        all_tools = [t for ts in self.tools.values() for t in ts]
        for a in all_tools:
            for b in all_tools:
                if a < b:
                    p.setCollisionFilterPair(a, b, -1, -1, 0, physicsClientId=c)
        self._pads = {name: sensors.make_pad(self.robot, np.random.default_rng(s))
                      for name, s in zip(ARMS, sensor_seq.spawn(2), strict=True)}
        self._food_body: int | None = None
        # every probe starts from this snapshot, so a recording depends only on the object,
        # the action and the noise generator passed in, never on what the kitchen did before
        self._clean_state = p.saveState(physicsClientId=c)
        self._instances = 0

    # -- lifecycle -------------------------------------------------------------------
    def close(self) -> None:
        """Disconnect the physics client."""
        if getattr(self, "client", None) is not None and p.isConnected(self.client):
            p.disconnect(self.client)
        self.client = None

    def _check_open(self, call: str) -> None:
        # PyBullet would fail on the dropped client with a bare error or a TypeError
        if getattr(self, "client", None) is None or not p.isConnected(self.client):
            raise KitchenClosedError(f"{call}() on a closed Kitchen(seed={self.seed}); "
                                     f"expected an open one (make a new Kitchen)")

    def __del__(self):  # a forgotten kitchen must not keep its physics server alive
        try:
            self.close()
        except Exception:  # interpreter shutdown: pybullet may already be gone
            pass

    def __enter__(self) -> Kitchen:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @property
    def faults(self) -> Faults:
        """The fault injection in force (:class:`~beliefplan.sim.faults.Faults`)."""
        return self._faults

    @faults.setter
    def faults(self, value) -> None:
        self._faults = Faults.coerce(value)

    # -- objects ---------------------------------------------------------------------
    def sample_object(self, category: str, rng: np.random.Generator | None = None) -> FoodObject:
        """Draw an instance of a food category.

        Parameters
        ----------
        category : str
            A name in the kitchen's :attr:`catalog` (``kitchen.catalog.names()``).
        rng : numpy.random.Generator, optional
            Defaults to the kitchen's own stream.
        """
        obj = self.catalog.sample_object(category, self.rng if rng is None else rng,
                                         self._instances)
        self._instances += 1
        return obj

    def _place(self, obj: FoodObject) -> tuple[np.ndarray, float]:
        c = self.client
        hx, hy, hz = obj.half_extents
        centre = np.array([FOOD_XY[0] + obj.offset[0], FOOD_XY[1] + obj.offset[1], BOARD_TOP + hz])
        yaw = float(obj.offset[2])
        orn = p.getQuaternionFromEuler([0, 0, yaw])
        for arm in self.arms.values():
            arm.detach()
        if self._food_body is not None:  # the previous probe's body and its hold
            p.removeConstraint(self._food_hold, physicsClientId=c)
            p.removeBody(self._food_body, physicsClientId=c)
        p.restoreState(self._clean_state, physicsClientId=c)
        for tools in self.tools.values():  # parked tools are static: no contacts to solve
            for t in tools:
                p.changeDynamics(t, -1, mass=0.0, physicsClientId=c)
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=[hx, hy, hz], physicsClientId=c)
        self._food_body = p.createMultiBody(obj.mass, shape, _food_visual(obj, c),
                                            centre.tolist(), orn, physicsClientId=c)
        p.changeDynamics(self._food_body, -1, lateralFriction=0.9, physicsClientId=c)
        # the object is steadied on the board (the paper's objects are held or rest in
        # place); the contact model assumes its frame does not tilt
        self._food_hold = p.createConstraint(self._food_body, -1, -1, -1, p.JOINT_FIXED,
                                             [0, 0, 0], [0, 0, 0], centre.tolist(),
                                             childFrameOrientation=orn, physicsClientId=c)
        p.changeConstraint(self._food_hold, maxForce=500.0, physicsClientId=c)
        for tools in self.tools.values():
            for t in tools:
                p.setCollisionFilterPair(t, self._food_body, -1, -1, 0, physicsClientId=c)
        return centre, yaw

    # -- probing ---------------------------------------------------------------------
    def probe(self, obj: FoodObject, action: str, *, rng: np.random.Generator | None = None,
              **params) -> HapticRecording:
        """Run an information-gathering action on an object and record it.

        Parameters
        ----------
        obj : FoodObject
            Its ``state`` is read and updated (holes, set, damage persist).
        action : str
            One of ``beliefplan.sim.actions.INFO_ACTIONS``.
        rng : numpy.random.Generator, optional
            Sensor noise; defaults to the kitchen's probe stream. With :attr:`faults`
            active, the faults are drawn from a child of it (it is not advanced).
        **params
            The action's parameters (speed, depth, ...), checked against safe ranges.

        Returns
        -------
        HapticRecording
            ``meta["sim_steps"]`` holds the number of physics steps taken; with
            :attr:`faults` active, ``meta["faults"]`` lists the fault events.

        Raises
        ------
        UnknownNameError, ParameterRangeError, SimulationError
        KitchenClosedError
            After :meth:`close`.
        """
        self._check_open("probe")
        noise_rng = self._probe_rng if rng is None else rng
        fault_rng = fault_generator(noise_rng) if self._faults.active else None
        raw_rec, prm, meta, slips = self._probe_physics(obj, action, params, fault_rng)
        rec = sensors.sample(raw_rec, noise_rng, action, prm, meta, self.robot)
        if fault_rng is not None:
            rec = apply_sensor_faults(rec, self._faults, fault_rng, _slip_events(slips))
        return rec

    def probe_repeats(self, obj: FoodObject, action: str, rngs, **params) -> list:
        """One probe's physics, sensed once per noise stream (without injected faults).

        The physics of a probe does not depend on its sensor noise, so ``probe_repeats(obj,
        a, [g1, g2])`` gives what ``probe`` gives on two identical copies of ``obj`` with the
        generators ``g1`` and ``g2`` (bit for bit), at the cost of one probe's physics.

        Parameters
        ----------
        obj : FoodObject
            Its ``state`` is updated once, as by one :meth:`probe`.
        action : str
        rngs : sequence of numpy.random.Generator
            One sensor-noise stream per recording.
        **params
            As :meth:`probe`.

        Returns
        -------
        list of HapticRecording
            One per generator, in order.

        Raises
        ------
        InvalidInputError
            With :attr:`faults` active (a fault changes the physics of each repeat).
        """
        self._check_open("probe_repeats")
        if self._faults.active:
            raise InvalidInputError("probe_repeats senses one probe's physics several times; "
                                    "injected faults change the physics of each probe: use "
                                    "probe() once per repeat")
        raw_rec, prm, meta, _ = self._probe_physics(obj, action, params, None)
        return [sensors.sample(raw_rec, g, action, prm, meta, self.robot) for g in rngs]

    def _probe_physics(self, obj, action, params, fault_rng):
        """Run a probe in PyBullet and commit what it did to ``obj``: the noise-free
        signals of each recorded arm, the parameters, the recording's meta and the slips."""
        manipulation.check_object(obj, "probe")
        spec = get_action(action)
        prm = resolve_params(action, params)
        plan = plan_action(action, obj, prm)
        trajs, tips, n_steps = self._stage(obj, spec, plan, action)
        contacts = _contacts(obj, spec, plan)
        link = CohesiveLink(obj, plan.gauge) if action == "split" else None
        hinge = BendHinge(obj) if action == "bend" else None
        slips = ()
        if fault_rng is not None:
            slips = draw_slips(self._faults, fault_rng, [a for a in ARMS if a in tips],
                               n_steps, DT)
        raw = self._run(action, obj, plan, trajs, tips, contacts, link, hinge, spec, n_steps,
                        slips=slips)
        for contact in contacts.values():
            contact.commit(obj)
        for model in (link, hinge):
            if model is not None:
                model.commit(obj)
        raw_rec = {arm: sensors.arm_signals(*raw[arm], self._pads[arm]) for arm in spec.recorded}
        meta = {"kitchen_seed": self.seed, "sim_steps": n_steps, "category": obj.category,
                "instance_id": obj.instance_id, "depth_used": plan.depth}
        if not self.robot.is_default:
            meta["robot"] = self.robot.to_dict()
        return raw_rec, prm, meta, slips

    # -- task actions ----------------------------------------------------------------
    def execute(self, obj: FoodObject, action: str) -> Outcome:
        """Run a task action (cut, split, flip or move) on an object as it is now.

        Parameters
        ----------
        obj : FoodObject
            As left by the probes (holes, cracks and pieces count).
        action : str
            One of ``beliefplan.sim.manipulation.TASK_ACTIONS``.

        Returns
        -------
        Outcome
            ``success``, the deciding ``reason`` and every phase's demand/capacity ratio.
            Deterministic in the object.

        Raises
        ------
        UnknownNameError, InvalidInputError, SimulationError
        KitchenClosedError
            After :meth:`close`.
        """
        self._check_open("execute")
        return manipulation.execute(self, obj, action)

    def press_knife(self, obj: FoodObject, steady: bool) -> tuple[float, bool]:
        """Press the knife straight down through the object to the board in PyBullet.

        Returns the peak blade force (N) and whether the cut reached the board. The
        object's state is not changed (the task action's outcome decides). With a
        :attr:`faults` ``tool_slip``, the tools may slip (drawn from the kitchen's fault
        stream keyed by the object, so the press stays deterministic in the object).
        """
        self._check_open("press_knife")
        manipulation.check_object(obj, "press_knife")
        if not isinstance(steady, bool | np.bool_):
            raise InvalidInputError(f"steady must be True or False; got {steady!r}")
        spec = ActionSpec("press", {"right": "knife", **({"left": "fork"} if steady else {})},
                          ("right",), {}, "task knife press")
        plan = manipulation.press_plan(obj, steady)
        trajs, tips, n_steps = self._stage(obj, spec, plan, "cut")
        state = copy.deepcopy(obj.state)  # the contact models write holes into it
        contacts = _contacts(obj, spec, plan)
        blade = manipulation._PeakForce(contacts["right"])
        contacts["right"] = blade
        slips = ()
        if self._faults.tool_slip > 0.0:
            slips = draw_slips(self._faults, object_generator(
                self._fault_seq, obj, f"press steady={steady}"), [a for a in ARMS if a in tips],
                n_steps, DT)
        knife, touched = self._tool_for("right", "knife"), [False]

        def watch(k):  # the blade's edge meeting the board, checked every few steps
            if not touched[0] and k % 4 == 0 and p.getContactPoints(
                    bodyA=knife, bodyB=self.board, physicsClientId=self.client):
                touched[0] = True

        try:
            # the press leans on the board, whose soft contact gives a few millimetres
            self._run("cut", obj, plan, trajs, tips, contacts, None, None, spec, n_steps,
                      floor_z=BOARD_TOP - 0.006, slips=slips, on_step=watch)
        finally:
            obj.state = state
        # at the board the crushed layer under the edge severs. The compliant wrist tilts a
        # loaded blade by several degrees, so its edge can meet the board while the point
        # the one-axis contact model follows (the blade's middle) is still a few
        # millimetres up: the edge at the board counts when the middle is that close.
        depth, thick = blade.deepest, blade.contact.thickness
        reached = depth >= thick - 0.002 or (touched[0] and depth >= thick - TILT_ALLOWANCE)
        return blade.peak, bool(reached)

    def _stage(self, obj: FoodObject, spec, plan, ik_action: str):
        """Place the object, plan every arm's joint trajectory along the plan (the idle arm
        holds its rest pose), put the arms at their start and hand them their tools.

        Returns the trajectories, the tool-tip lengths of the working arms and the number
        of physics steps. ``ik_action`` selects the IK settings (see :meth:`Arm.plan`).
        """
        centre, yaw = self._place(obj)  # also lets go of every tool
        n_steps = int(math.ceil(plan.duration / DT)) + 1
        times, poses = sample_timeline(plan, KNOT_DT)
        trajs, tips = {}, {}
        for name, arm in self.arms.items():
            kind = spec.tools.get(name)
            if kind is None:
                trajs[name] = _hold(arm, n_steps)
                continue
            tips[name] = SPECS[kind].tip
            hand_pos, hand_orn = _hand_path(poses[name], centre, yaw, tips[name])
            trajs[name] = arm.plan(times, hand_pos, hand_orn, DT, n_steps, ik_action)
        for name, arm in self.arms.items():
            arm.reset(trajs[name].q[0])
            if name in spec.tools:
                kind = spec.tools[name]
                tool = self._tool_for(name, kind)
                p.changeDynamics(tool, -1, mass=SPECS[kind].mass, physicsClientId=self.client)
                arm.attach(tool)
        return trajs, tips, n_steps

    def _tool_for(self, arm: str, kind: str) -> int:
        tools = self.tools[kind]
        return tools[0] if arm == "right" or len(tools) == 1 else tools[1]

    def _run(self, action, obj, plan, trajs, tips, contacts, link, hinge, spec, n_steps,
             floor_z=BOARD_TOP - 0.002, slips=(), on_step=None):
        """The physics loop (:func:`beliefplan.sim.stepping._run_steps`): control, contact
        forces, sensing. Returns raw per-step signals; ``floor_z`` is the height below
        which a tool tip counts as tunnelled through the food."""
        return _run_steps(self, action, obj, plan, trajs, tips, contacts, link, hinge, spec,
                          n_steps, floor_z, slips, on_step)


def _slip_events(slips) -> list[dict]:
    return [{"kind": "slip", "arm": s.arm, "step": s.start, "distance": s.distance}
            for s in slips]


def _food_visual(obj: FoodObject, client: int) -> int:
    colour = [0.8, 0.6, 0.3, 1]
    if obj.shape == "sphere":
        return p.createVisualShape(p.GEOM_SPHERE, radius=obj.dims[0], rgbaColor=colour,
                                   physicsClientId=client)
    if obj.shape == "cylinder":
        return p.createVisualShape(p.GEOM_CYLINDER, radius=obj.dims[0], length=2 * obj.dims[1],
                                   rgbaColor=colour, physicsClientId=client)
    if obj.shape == "capsule":
        return p.createVisualShape(p.GEOM_CAPSULE, radius=obj.dims[0], length=2 * obj.dims[1],
                                   visualFrameOrientation=p.getQuaternionFromEuler(
                                       [0, math.pi / 2, 0]),
                                   rgbaColor=colour, physicsClientId=client)
    return p.createVisualShape(p.GEOM_BOX, halfExtents=obj.half_extents, rgbaColor=colour,
                               physicsClientId=client)


def _hand_path(poses: np.ndarray, centre: np.ndarray, yaw: float, tip: float):
    """Grasp-point positions (K, 3) and quaternions (K, 4) for tool-tip poses (K, 4)."""
    cy, sy = math.cos(yaw), math.sin(yaw)
    pos, orn = [], []
    for x, y, z, tilt in poses:
        q = p.getQuaternionFromEuler([math.pi, -tilt, yaw])
        m = p.getMatrixFromQuaternion(q)
        tip_w = centre + np.array([cy * x - sy * y, sy * x + cy * y, z])
        pos.append(tip_w - tip * np.array([m[2], m[5], m[8]]))
        orn.append(q)
    return np.array(pos), np.array(orn)


def _hold(arm: Arm, n_steps: int) -> JointTrajectory:
    """Stay at the rest pose under gravity compensation."""
    q = np.tile(REST, (n_steps, 1))
    zeros = np.zeros_like(q)
    g = p.calculateInverseDynamics(arm.robot, list(REST) + [0.006, 0.006], [0.0] * 9, [0.0] * 9,
                                   physicsClientId=arm.client)[:N_JOINTS]
    return JointTrajectory(q, zeros, zeros, np.tile(g, (n_steps, 1)))


def _contacts(obj: FoodObject, spec, plan) -> dict:
    """One axial contact model per working tool, entering at the plan's entry points."""
    out = {}
    for arm, kind in spec.tools.items():
        x, y = plan.entries[arm]
        if kind == "knife":
            _, hy, _ = obj.half_extents
            geom = knife_geometry(2.0 * min(hy, 0.05))
        else:
            geom = FORK
        contact = AxialContact(obj, geom, x, y)
        if arm in plan.preinserted:  # the steadying fork is already through the skin
            contact.punctured = True
            contact.touched = True
            contact.front = max(contact.front, plan.preinserted[arm])
        out[arm] = contact
    return out
