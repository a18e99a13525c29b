"""The four information-gathering actions as parameterized smooth motions.

Each action is a timeline of segments; a segment maps s in [0, 1] (min-jerk scaled)
to every arm's tool-tip position and tilt in the object frame. The kitchen turns the
timeline into IK knots, joint splines and contact models.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from beliefplan.errors import InvalidInputError, ParameterRangeError, UnknownNameError
from beliefplan.sim.food.catalog import FoodObject, top_height


@dataclass(frozen=True)
class Param:
    """A parameter's default and safe range."""

    default: float
    low: float
    high: float
    unit: str


@dataclass(frozen=True)
class ActionSpec:
    """What an action needs and which parameters it takes.

    Attributes
    ----------
    name : str
    tools : dict of str to str
        Tool kind per arm that works on the object.
    recorded : tuple of str
        Arms whose signals the recording holds (the vertical cut uses one gripper).
    params : dict of str to Param
    description : str
    """

    name: str
    tools: dict
    recorded: tuple
    params: dict
    description: str


ACTIONS: dict[str, ActionSpec] = {
    "pierce": ActionSpec(
        "pierce", {"right": "fork", "left": "fork"}, ("left", "right"),
        {"speed": Param(0.02, 0.005, 0.05, "m/s"), "depth": Param(0.015, 0.004, 0.03, "m")},
        "vertical pierce with a fork (down, then up); the other fork steadies the object",
    ),
    "split": ActionSpec(
        "split", {"right": "fork", "left": "fork"}, ("left", "right"),
        {"speed": Param(0.012, 0.003, 0.03, "m/s"), "depth": Param(0.012, 0.004, 0.025, "m"),
         "gap": Param(0.02, 0.005, 0.04, "m")},
        "lateral split with two forks (pierce, pull apart, reverse)",
    ),
    "bend": ActionSpec(
        "bend", {"right": "fork", "left": "fork"}, ("left", "right"),
        {"angle": Param(0.25, 0.05, 0.5, "rad"), "speed": Param(0.4, 0.1, 1.0, "rad/s"),
         "depth": Param(0.01, 0.004, 0.02, "m")},
        "circular bend about the middle with two forks, and back",
    ),
    "cut": ActionSpec(
        "cut", {"right": "knife"}, ("right",),
        {"speed": Param(0.015, 0.005, 0.04, "m/s"), "depth": Param(0.02, 0.005, 0.04, "m")},
        "vertical cut with a knife (one arm, down, then up)",
    ),
}
INFO_ACTIONS = tuple(ACTIONS)
APPROACH = 0.005  # start this far above the surface, m
CLEARANCE = 0.004  # never closer than this to the board, m
INSERT_SPEED = 0.02  # m/s, for inserting forks before a split or bend
SPLIT_GAUGE = 0.03  # m between the two forks of a split


def get_action(name: str) -> ActionSpec:
    """Look an action up; unknown names list the known ones."""
    if not isinstance(name, str) or name not in ACTIONS:
        raise UnknownNameError("action", name, ACTIONS)
    return ACTIONS[name]


def resolve_params(action: str, params: dict) -> dict:
    """Fill defaults and check every parameter against its safe range."""
    spec = get_action(action)
    unknown = set(params) - set(spec.params)
    if unknown:
        raise UnknownNameError(f"parameter of action {action!r}", sorted(unknown)[0], spec.params)
    out = {}
    for name, prm in spec.params.items():
        value = params.get(name, prm.default)
        try:
            value = float(value)
        except (TypeError, ValueError):
            raise InvalidInputError(
                f"parameter {name!r} of action {action!r} must be a number; got {value!r}"
            ) from None
        if not (prm.low <= value <= prm.high):
            raise ParameterRangeError(name, value, prm.low, prm.high, f"action {action!r}")
        out[name] = value
    return out


@dataclass
class Segment:
    """Motion of every working arm over ``duration`` seconds."""

    duration: float
    path: Callable[[float], dict]  # s -> {arm: (x, y, z, tilt) of the tip, object frame}


@dataclass
class Plan:
    """An action laid out on one object.

    Attributes
    ----------
    segments : list of Segment
    entries : dict of str to (float, float)
        Each fork's or the knife's entry point (x, y) in the object frame.
    preinserted : dict of str to float
        Arms whose tool starts inside the object, with the depth.
    depth : float
        The depth actually used (the requested one, limited by the object's height).
    hinge : tuple of float or None
        (x, z) of the bend's hinge in the object frame.
    hinge_angle : float
        Angle of the bending fork's inserted tip about the hinge before the arc, rad.
    gauge : float
        Distance between the forks of a split when inserted, m.
    """

    segments: list
    entries: dict
    preinserted: dict = field(default_factory=dict)
    depth: float = 0.0
    hinge: tuple | None = None
    hinge_angle: float = 0.0
    gauge: float = 0.0

    @property
    def duration(self) -> float:
        """Total length, s."""
        return sum(s.duration for s in self.segments)


def _surface(food: FoodObject, x: float, y: float) -> float:
    z = top_height(food.shape, food.dims, x, y)
    if not np.isfinite(z):
        raise InvalidInputError(f"entry point ({x:.3f}, {y:.3f}) misses the {food.category}")
    return z


def _line(a: dict, b: dict) -> Callable[[float], dict]:
    return lambda s: {arm: tuple(pa + s * (pb - pa) for pa, pb in
                                 zip(a[arm], b[arm], strict=True)) for arm in a}


def _move(a: dict, b: dict, speed: float, hold: float = 0.0) -> list:
    dist = max(math.dist(a[k][:3], b[k][:3]) for k in a)
    segs = [Segment(max(dist / speed, 0.05), _line(a, b))]
    if hold > 0:
        segs.append(Segment(hold, _line(b, b)))
    return segs


def plan_action(action: str, food: FoodObject, params: dict) -> Plan:
    """Lay an action out on an object.

    Parameters
    ----------
    action : str
    food : FoodObject
    params : dict
        Resolved parameters (see :func:`resolve_params`).

    Returns
    -------
    Plan
    """
    hx, _, hz = food.half_extents
    bottom = -hz + CLEARANCE

    def depth_at(x, y):
        top = _surface(food, x, y)
        return top, min(params["depth"], top - bottom)

    if action in ("pierce", "cut"):
        x0 = 0.25 * hx if action == "pierce" else 0.2 * hx
        top, d = depth_at(x0, 0.0)
        start = {"right": (x0, 0.0, top + APPROACH, 0.0)}
        down = {"right": (x0, 0.0, top - d, 0.0)}
        up = {"right": (x0, 0.0, top + 0.015, 0.0)}
        segs = [Segment(0.15, _line(start, start))]
        segs += _move(start, down, params["speed"], 0.3)
        segs += _move(down, up, params["speed"], 0.25)
        entries = {"right": (x0, 0.0)}
        pre = {}
        if action == "pierce":  # the left fork steadies the object, already in it
            xl = -0.6 * hx
            top_l, _ = depth_at(xl, 0.0)
            hold_depth = min(0.004, top_l - bottom)
            for seg in segs:
                seg.path = _with_static(seg.path, "left", (xl, 0.0, top_l - hold_depth, 0.0))
            entries["left"] = (xl, 0.0)
            pre["left"] = hold_depth
        return Plan(segs, entries, pre, d)

    if action == "split":
        g = 0.5 * SPLIT_GAUGE
        top_r, d_r = depth_at(-g, 0.0)
        top_l, d_l = depth_at(g, 0.0)
        d = min(d_r, d_l)
        half = 0.5 * params["gap"]
        p0 = {"right": (-g, 0.0, top_r + APPROACH, 0.0), "left": (g, 0.0, top_l + APPROACH, 0.0)}
        p1 = {"right": (-g, 0.0, top_r - d, 0.0), "left": (g, 0.0, top_l - d, 0.0)}
        p2 = {"right": (-g - half, 0.0, top_r - d, 0.0), "left": (g + half, 0.0, top_l - d, 0.0)}
        p3 = {"right": (-g, 0.0, top_r + 0.01, 0.0), "left": (g, 0.0, top_l + 0.01, 0.0)}
        rel = 0.5 * params["speed"]  # each fork moves half the opening
        segs = [Segment(0.15, _line(p0, p0))]
        segs += _move(p0, p1, INSERT_SPEED, 0.1) + _move(p1, p2, rel, 0.2)
        segs += _move(p2, p1, rel, 0.1) + _move(p1, p3, INSERT_SPEED, 0.2)
        return Plan(segs, {"right": (-g, 0.0), "left": (g, 0.0)}, {}, d, gauge=2 * g)

    if action == "bend":
        xa = 0.55 * hx
        top_r, d_r = depth_at(xa, 0.0)
        top_l, d_l = depth_at(-xa, 0.0)
        d = min(d_r, d_l)
        p0 = {"right": (xa, 0.0, top_r + APPROACH, 0.0), "left": (-xa, 0.0, top_l + APPROACH, 0.0)}
        p1 = {"right": (xa, 0.0, top_r - d, 0.0), "left": (-xa, 0.0, top_l - d, 0.0)}
        hinge = (0.0, 0.0)
        rx, rz = xa - hinge[0], top_r - d - hinge[1]
        angle = params["angle"]

        def arc(sign):
            def f(s):
                th = angle * (s if sign > 0 else 1.0 - s)
                c, sn = math.cos(th), math.sin(th)
                tip = (hinge[0] + c * rx - sn * rz, 0.0, hinge[1] + sn * rx + c * rz, th)
                return {"right": tip, "left": p1["left"]}
            return f

        t_arc = angle / params["speed"]
        p3 = {"right": (xa, 0.0, top_r + 0.01, 0.0), "left": (-xa, 0.0, top_l + 0.01, 0.0)}
        segs = [Segment(0.15, _line(p0, p0))] + _move(p0, p1, INSERT_SPEED, 0.1)
        segs += [Segment(t_arc, arc(+1)), Segment(0.2, lambda s: arc(+1)(1.0)),
                 Segment(t_arc, arc(-1)), Segment(0.1, _line(p1, p1))]
        segs += _move(p1, p3, INSERT_SPEED, 0.2)
        return Plan(segs, {"right": (xa, 0.0), "left": (-xa, 0.0)}, {}, d, hinge,
                    hinge_angle=math.atan2(rz, rx))

    raise UnknownNameError("action", action, ACTIONS)


def _with_static(path, arm, pose):
    return lambda s: {**path(s), arm: pose}


def min_jerk(s):
    """Minimum-jerk time scaling of s in [0, 1]."""
    return s**3 * (10.0 - 15.0 * s + 6.0 * s * s)


def sample_timeline(plan: Plan, knot_dt: float) -> tuple[np.ndarray, dict]:
    """Knot times (K,) and per-arm poses (K, 4) along a plan, min-jerk within segments."""
    times, poses, t0 = [], {}, 0.0
    for i, seg in enumerate(plan.segments):
        n = max(2, int(math.ceil(seg.duration / knot_dt)) + 1)
        ss = np.linspace(0.0, 1.0, n)[(1 if i else 0):]
        for s in ss:
            times.append(t0 + s * seg.duration)
            for arm, pose in seg.path(float(min_jerk(s))).items():
                poses.setdefault(arm, []).append(pose)
        t0 += seg.duration
    return np.array(times), {k: np.array(v) for k, v in poses.items()}
