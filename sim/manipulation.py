"""The ten task actions: what it takes to cut, split, flip or move a food object.

Each task action is a short sequence of phases (steady the object, get a tool under or
into it, load it, carry or turn it). Every phase compares a physical demand with the
object's capacity to bear it, in newtons or as a dimensionless ratio, using the same
:class:`~beliefplan.sim.material.Material` the probes feel, the object's geometry and
mass, and what earlier probes did to it (holes, cracks, pieces). The straight knife
press runs in PyBullet: the arm drives the blade through the
:class:`~beliefplan.sim.material.AxialContact` to the board, and its peak force and
whether it reached the board decide the phase. Grasping, scooping and carrying are
quasi-static contact mechanics (Coulomb friction, Hertz flattening, bulk yield, tack):
rigid food in PyBullet cannot be crushed, and soft bodies under-report contact forces
(see the project's PyBullet facts), so these phases are computed, not stepped.

The first phase whose demand exceeds its capacity fails the action, and its ratio is
the outcome's reason; all ratios are kept in ``Outcome.details``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from beliefplan.errors import InvalidInputError, UnknownNameError
from beliefplan.sim.food.catalog import FoodObject, get_category
from beliefplan.sim.material import Material

#: The reason of a cut or split that an earlier probe already did: the object was in pieces
#: before the task action (the experiment counts such successes apart).
BY_PROBE_REASON = "already in pieces from an earlier probe"

G = 9.81
#: Panda finger pad contact patch, m^2 (2 cm x 2 cm rubber pads).
PAD_AREA = 4e-4
#: Panda hand: continuous grip force, N, and largest opening, m.
GRIP_FORCE_MAX = 70.0
GRIP_OPENING = 0.08
#: Contact area of the four fork tines, m^2 (radius 1.2 mm), the area over which the
#: material model's fork puncture and yield forces act.
TINE_AREA = 4 * math.pi * 1.2e-3**2
#: Width of the crumb band under a blade that bears its load, m.
BLADE_BAND = 0.01
#: Slice-push ratio of a sawing stroke (blade travel along the edge over travel into the
#: food); slicing lowers the force needed to cut by about 1 / sqrt(1 + xi^2) (Atkins).
SLICE_PUSH = 2.5
#: Downward force of light sawing strokes, N.
SAW_FORCE = 10.0
#: Tack stress at full adhesiveness, Pa: soft cheese on steel or wood peels at ~0.5 kPa.
TACK_STRESS = 0.6e3
#: Accelerations a carried or turned object must follow, m/s^2.
CARRY_ACCEL = 2.0
LIFT_ACCEL = 2.0
#: Safety factor on grip: the hand accelerates and the contact is not uniform.
GRIP_SAFETY = {"move": 2.0, "flip": 4.0, "hold": 1.0}
#: Fork inserted to this depth when it steadies or pulls, m.
FORK_DEPTH = 0.02
FORK_WIDTH = 0.02
#: The Panda pushes a held tool along its axis with at most this force, N, in the
#: postures used here (torque limits of joints 2 and 4 over their lever arms).
PUSH_FORCE_MAX = 60.0


@dataclass(frozen=True)
class Outcome:
    """What happened when a task action ran.

    Attributes
    ----------
    action : str
    success : bool
    reason : str
        Why it succeeded or failed, in words, with the deciding figure.
    details : dict of str to float
        Every phase's demand over capacity (above 1 fails), and measured forces.
    """

    action: str
    success: bool
    reason: str
    details: dict = field(default_factory=dict)


@dataclass(frozen=True)
class TaskActionSpec:
    """A task action: which subgoal it serves, which tools, and how it works."""

    name: str
    subgoal: str
    tools: tuple
    description: str


TASK_ACTIONS: dict[str, TaskActionSpec] = {s.name: s for s in (
    TaskActionSpec("cut_knife_fork", "cut", ("knife", "fork"),
                   "a fork pins the object; the knife presses straight down to the board"),
    TaskActionSpec("cut_saw", "cut", ("knife", "fork"),
                   "a fork pins the object; the knife saws through in strokes along its edge"),
    TaskActionSpec("cut_knife_gripper", "cut", ("knife", "gripper"),
                   "a gripper holds the object; the knife presses straight down"),
    TaskActionSpec("split_forks", "split", ("fork", "fork"),
                   "two forks pierce side by side and pull apart"),
    TaskActionSpec("split_hands", "split", ("gripper", "gripper"),
                   "two grippers grasp the halves and tear them apart"),
    TaskActionSpec("split_knife_lever", "split", ("knife", "fork"),
                   "the knife is pushed in and levered sideways to crack the object open"),
    TaskActionSpec("flip_spatula", "flip", ("spatula",),
                   "a spatula slides under, lifts and tips the object over"),
    TaskActionSpec("flip_gripper", "flip", ("gripper",),
                   "a gripper grasps, lifts, turns the object over and puts it down"),
    TaskActionSpec("move_spatula", "move", ("spatula",),
                   "a spatula slides under and carries the object across the board"),
    TaskActionSpec("move_gripper", "move", ("gripper",),
                   "a gripper grasps and carries the object across the board"),
)}


def get_task_action(name: str) -> TaskActionSpec:
    """Look a task action up; unknown names list the known ones."""
    if not isinstance(name, str) or name not in TASK_ACTIONS:
        raise UnknownNameError("task action", name, TASK_ACTIONS)
    return TASK_ACTIONS[name]


class Mechanics:
    """Forces and capacities of one object, derived from its material and geometry.

    Parameters
    ----------
    obj : FoodObject
    """

    def __init__(self, obj: FoodObject):
        self.obj = obj
        self.m = m = Material.from_properties(obj.properties)
        self.h, self.p, self.e, self.t, self.b, self.a = (float(v) for v in obj.properties)
        hx, hy, hz = obj.half_extents
        self.weight = obj.mass * G
        self.thickness = 2.0 * hz
        # the object carries its category's surface (a user catalog's too); one built by
        # hand falls back on the built-in category's
        surface = get_category(obj.category).surface if obj.surface is None else obj.surface
        # across the grasp: the narrowest part the hand can close on (a bagel's ring wall)
        self.grasp_width = 2.0 * min(hx, hy) * surface.get("grasp_span", 1.0)
        self.round = obj.shape in ("sphere", "capsule")
        # bulk compressive yield stress: the fork's yield force over its tine area
        self.yield_stress = m.puncture_stress * m.yield_ratio / TINE_AREA
        self.edge = 2.0 * min(hy, 0.05)  # blade length in the food, as in the probes
        self.cut_force = m.toughness * self.edge
        self.skin_force = m.puncture_stress * 1.6 * self.edge / 0.04
        if obj.shape == "sphere":
            self.footprint = math.pi * (0.3 * hx) ** 2  # a small flattened patch
        elif obj.shape == "capsule":
            self.footprint = 2.0 * hx * 0.2 * hy
        elif obj.shape == "cylinder":
            self.footprint = math.pi * hx * hx
        else:
            self.footprint = 4.0 * hx * hy
        self.tack = TACK_STRESS * self.a**3 * self.footprint
        # a steadying fork goes in as deep as the object allows
        self.fork_bearing = self.yield_stress * FORK_WIDTH * min(FORK_DEPTH,
                                                                 0.7 * self.thickness)
        self.grip_friction = surface["grip_friction"]

    # -- phases -------------------------------------------------------------------
    def grasp(self, mode: str, load: float = 0.0) -> dict:
        """Grip force the hand needs, against what crushes the object and what the hand
        gives; ``load`` is an extra force the grip must resist (N). Tack on the pads
        helps the friction."""
        pad_tack = 2.0 * TACK_STRESS * self.a**3 * PAD_AREA
        need = max(GRIP_SAFETY[mode] * self.weight + load - pad_tack, 0.0) / (
            2.0 * self.grip_friction)
        contact = PAD_AREA * (0.35 if self.round else 1.0)
        crush = self.yield_stress * contact
        return {"fits": self.grasp_width / GRIP_OPENING, "crush": need / crush,
                "grip": need / GRIP_FORCE_MAX, "grip_force": need}

    def scoop(self) -> dict:
        """Sliding a spatula's edge under the object. A round one rides up the edge; a
        flat bottom flush with the board gives the edge a way in only if it is soft
        enough to dent, else the blade pushes it along; tack above the object's weight
        keeps it stuck to the board."""
        flush = 0.0 if self.round else self.h / 0.6
        return {"under": flush, "stuck": self.tack / self.weight}

    def stays_on(self, accel: float) -> dict:
        """A round object on a moving spatula rolls off unless its flattened contact
        (Hertz, plus yield) or tack holds it; a flat one slides only past friction."""
        if not self.round:
            mu = self.grip_friction + self.tack / self.weight
            return {"slide": (accel / G) / mu}
        r = self.obj.dims[0]
        e_star = self.m.modulus / 0.75
        if self.obj.shape == "sphere":
            a_c = (3.0 * self.weight * r / (4.0 * e_star)) ** (1.0 / 3.0)
        else:
            length = 2.0 * self.obj.dims[1]
            a_c = math.sqrt(4.0 * self.weight * r / (math.pi * length * e_star))
        a_plastic = math.sqrt(self.weight / (math.pi * self.yield_stress))
        resist = max(a_c, a_plastic) / r + self.tack / self.weight
        return {"roll": (accel / G) / resist}

    def press_cut(self, peak: float, reached: bool) -> dict:
        """A straight blade press: the crumb under the edge must not collapse before
        the blade cuts, and the blade must reach the board."""
        bulk = self.yield_stress * self.edge * BLADE_BAND
        # an open-cell crumb (plastic and elastic: bread) compacts under the edge; a paste
        # (plastic, not elastic: cream cheese) flows aside and lets the blade through
        crumb = self.p * self.e / 0.5
        return {"squash": crumb * peak / bulk, "stall": 0.0 if reached else 2.0,
                "press_force": peak}

    def slice_force(self) -> float:
        """Force to cut while slicing at the saw's slice-push ratio, N."""
        return (self.cut_force + self.skin_force) / math.sqrt(1.0 + SLICE_PUSH**2)

    def saw_drag(self) -> float:
        """Sideways load of a stroke on the steadying fork: blade friction, N."""
        return self.m.friction * self.slice_force()

    def saw_cut(self) -> dict:
        """Sawing: slicing lowers the cutting force, but every stroke drags the
        material along the blade; weak, sticky material tears and smears."""
        slice_f = self.slice_force()
        # sticky material clings to the blade; plastic material is dragged with it
        drag = self.m.adhesion * 1.8 * self.edge / 0.04 + self.p * self.m.friction * slice_f
        cohesion = self.m.tensile_force * (1.0 + 4.0 * self.h)
        # a hard skin under light strokes lets the serrations skate
        skate = self.skin_force / (SAW_FORCE * (1.0 + SLICE_PUSH))
        return {"tear": drag / cohesion, "skate": skate}

    def fork_hold(self, load: float) -> dict:
        """A fork's bearing hold in the flesh against a sideways load (N): the crumb
        between the tines moves with the fork, so it bears over the fork's width."""
        pierce = self.m.puncture_stress / PUSH_FORCE_MAX
        return {"hold": load / self.fork_bearing, "pierce": pierce}

    def tear_force(self) -> float:
        """Force to tear the object in two from one edge (trouser tear: toughness times
        thickness over two), N."""
        return self.m.toughness * self.thickness / 2.0

    def pull_apart(self) -> dict:
        """Two forks pull the halves apart: the tear must run before either fork
        tears out of its half."""
        return {"tear_out": self.tear_force() / self.fork_bearing,
                "pierce": self.m.puncture_stress / PUSH_FORCE_MAX}

    def tear_by_hand(self) -> dict:
        """Two grippers each pinch a half's rim across the object's smallest dimension
        and tear: the pinch must hold the tear force without crushing the rim, and the
        object must tear rather than snap."""
        pad_tack = 2.0 * TACK_STRESS * self.a**3 * PAD_AREA
        need = max(self.tear_force() + 0.5 * self.weight - pad_tack, 0.0) / (
            2.0 * self.grip_friction)
        contact = PAD_AREA * (0.35 if self.round else 1.0)
        span = min(self.grasp_width, self.thickness)
        # stiff, brittle food snaps and shatters rather than tearing in the hands
        return {"fits": span / GRIP_OPENING, "crush": need / (self.yield_stress * contact),
                "grip": need / GRIP_FORCE_MAX, "snap": self.h * self.b / 0.4,
                "grip_force": need}

    def lever(self) -> dict:
        """Knife pushed in and levered: a crack must run (brittle, stiff) before the
        material flows around the blade (plastic)."""
        crack = self.m.crack_jump / 4e-4 + self.h * (1.0 - self.p)
        return {"flow": 0.5 / max(crack, 1e-6), "pierce": self.skin_force / PUSH_FORCE_MAX}


def phases(mech: Mechanics, action: str, press: tuple | None = None) -> list[tuple[str, dict]]:
    """The phases of an action and their demand/capacity ratios, in order."""
    if action == "cut_knife_fork":
        return [("fork", mech.fork_hold(0.2 * press[0])), ("press", mech.press_cut(*press))]
    if action == "cut_saw":
        return [("fork", mech.fork_hold(mech.saw_drag())), ("saw", mech.saw_cut())]
    if action == "cut_knife_gripper":
        return [("grasp", mech.grasp("hold", load=0.2 * press[0])),
                ("press", mech.press_cut(*press))]
    if action == "split_forks":
        return [("pull", mech.pull_apart())]
    if action == "split_hands":
        return [("tear", mech.tear_by_hand())]
    if action == "split_knife_lever":
        return [("lever", mech.lever())]
    if action == "flip_spatula":
        return [("scoop", mech.scoop()), ("lift", mech.stays_on(LIFT_ACCEL))]
    if action == "move_spatula":
        return [("scoop", mech.scoop()), ("carry", mech.stays_on(CARRY_ACCEL))]
    if action == "flip_gripper":
        return [("grasp", mech.grasp("flip"))]
    if action == "move_gripper":
        return [("grasp", mech.grasp("move"))]
    raise UnknownNameError("task action", action, TASK_ACTIONS)


_WHY = {
    "fits": "too wide for the gripper", "crush": "crushed by the grip",
    "grip": "slips: needs more grip than the hand gives", "under": "the spatula edge "
    "cannot get under its flat, firm bottom and pushes it along", "stuck": "stuck to the board: "
    "the spatula cannot lift it", "roll": "rolls off the spatula", "slide": "slides off the "
    "spatula",
    "squash": "squashed by the blade instead of cut", "stall": "the blade stalls before the board",
    "tear": "torn and smeared by the saw strokes", "skate": "the saw skates on the hard skin",
    "hold": "the steadying fork tears out", "pierce": "the tool cannot get into it",
    "tear_out": "the forks tear out of the halves", "snap": "snaps and shatters in the hands",
    "flow": "the material flows around the knife instead of cracking",
}
#: Ratios that are measurements, not demand/capacity checks.
_INFO = {"grip_force", "tack", "press_force"}


def judge(action: str, steps: list[tuple[str, dict]]) -> Outcome:
    """The outcome of an action from its phases' ratios (the first above 1 fails)."""
    details = {}
    for phase, ratios in steps:
        for key, value in ratios.items():
            details[f"{phase}.{key}"] = float(value)
    for phase, ratios in steps:
        for key, value in ratios.items():
            if key not in _INFO and not value <= 1.0:
                return Outcome(action, False, f"{_WHY[key]} ({phase} {key} ratio {value:.2f})",
                               details)
    worst = max((v for k, v in details.items() if k.split(".")[1] not in _INFO), default=0.0)
    return Outcome(action, True, f"done (largest demand/capacity {worst:.2f})", details)


def check_object(obj, what: str = "execute") -> FoodObject:
    """Check that ``obj`` is a FoodObject with physical numbers (a NaN property could
    otherwise slip through every demand/capacity comparison as a success)."""
    from beliefplan.sim.food.catalog import SHAPES

    if not isinstance(obj, FoodObject):
        raise InvalidInputError(
            f"{what} needs a FoodObject (see Kitchen.sample_object); got {type(obj).__name__}")
    try:
        props = np.asarray(obj.properties, dtype=float)
    except (TypeError, ValueError):
        raise InvalidInputError(f"{what}: the object's properties are not numeric") from None
    if props.shape != (6,) or not np.all(np.isfinite(props)):
        raise InvalidInputError(f"{what}: the object's properties must be 6 finite numbers; "
                                f"got {obj.properties!r}")
    if np.any(props < 0.0) or np.any(props > 1.0):
        raise InvalidInputError(f"{what}: the object's properties must lie in [0, 1]; "
                                f"got {props.round(3).tolist()}")
    if obj.shape not in SHAPES:
        raise InvalidInputError(f"{what}: the object's shape {obj.shape!r} is not one of "
                                f"{SHAPES}")
    mass = obj.mass
    dims = np.asarray(obj.dims, dtype=float) if isinstance(obj.dims, tuple | list) else None
    if (isinstance(mass, bool) or not isinstance(mass, int | float | np.floating)
            or not np.isfinite(mass) or mass <= 0):
        raise InvalidInputError(f"{what}: the object's mass must be a positive number of kg; "
                                f"got {mass!r}")
    if dims is None or not np.all(np.isfinite(dims)) or np.any(dims <= 0):
        raise InvalidInputError(f"{what}: the object's dims must be positive numbers of metres; "
                                f"got {obj.dims!r}")
    return obj


class _PeakForce:
    """Wraps a contact model and keeps the largest force it returned and the deepest
    point the tool reached."""

    def __init__(self, contact):
        self.contact, self.peak, self.deepest = contact, 0.0, 0.0

    def force(self, depth: float, rate: float, dt: float) -> float:
        f = self.contact.force(depth, rate, dt)
        self.peak = max(self.peak, f)
        self.deepest = max(self.deepest, depth)
        return f


#: Speed of the task knife press, m/s, and how long it keeps pressing at the bottom, s.
PRESS_SPEED = 0.03
PRESS_HOLD = 2.0
#: How far below the board the press aims, m (about 0.8 N/mm of Cartesian stiffness).
PRESS_OFFSET = 0.05


def press_plan(obj: FoodObject, steady: bool):
    """A knife pressed straight down to just above the board at the probes' cut point,
    with (``steady``) the left fork pinning the object as in a pierce."""
    from beliefplan.sim.actions import APPROACH, Plan, Segment, _line, _move, _with_static
    from beliefplan.sim.food.catalog import top_height

    hx, _, hz = obj.half_extents
    x0 = 0.2 * hx
    top = top_height(obj.shape, obj.dims, x0, 0.0)
    # the arm presses through joint impedance: force needs a position error, so the path
    # aims below the board, which stops the blade
    bottom = -hz - PRESS_OFFSET
    start = {"right": (x0, 0.0, top + APPROACH, 0.0)}
    down = {"right": (x0, 0.0, bottom, 0.0)}
    up = {"right": (x0, 0.0, top + 0.015, 0.0)}
    segs = [Segment(0.15, _line(start, start))]
    # the hold lets a compliant arm that lags its path keep pressing before it lifts
    segs += _move(start, down, PRESS_SPEED, PRESS_HOLD) + _move(down, up, 2 * PRESS_SPEED, 0.1)
    entries, pre = {"right": (x0, 0.0)}, {}
    if steady:
        xl = -0.6 * hx
        top_l = top_height(obj.shape, obj.dims, xl, 0.0)
        hold = min(0.004, top_l + hz - 0.004)
        for seg in segs:
            seg.path = _with_static(seg.path, "left", (xl, 0.0, top_l - hold, 0.0))
        entries["left"] = (xl, 0.0)
        pre["left"] = hold
    return Plan(segs, entries, pre, top - bottom)


def execute(kitchen, obj: FoodObject, action: str) -> Outcome:
    """Run a task action on an object in a kitchen (see :meth:`Kitchen.execute`)."""
    obj = check_object(obj)
    get_task_action(action)
    mech = Mechanics(obj)
    if obj.state.pieces > 1 and TASK_ACTIONS[action].subgoal in ("cut", "split"):
        return Outcome(action, True, BY_PROBE_REASON, {})
    press = None
    if action in ("cut_knife_fork", "cut_knife_gripper"):
        peak, reached = kitchen.press_knife(obj, steady=action == "cut_knife_fork")
        press = (peak, reached)
    return judge(action, phases(mech, action, press))
