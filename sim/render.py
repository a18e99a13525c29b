"""Headless snapshots of the kitchen with PyBullet's TinyRenderer (CPU, no display).

:func:`camera_image` renders whatever the kitchen holds now; :func:`knife_press_snapshot`
poses the scene of a task action first: the object on the board, the left fork pinning it
and the knife part-way down through it, as in ``cut_knife_fork`` (or, without the fork,
``cut_knife_gripper``). The pose is set by inverse kinematics and teleporting, not by
simulating: the picture shows where the press puts the tools, no physics step is taken, and
the object's state is left as it was.

TinyRenderer is a software rasteriser: the same kitchen, pose and camera give the same
pixels on every run and machine with the same PyBullet build.
"""

from __future__ import annotations

import math

import numpy as np

from beliefplan.errors import InvalidInputError, ParameterRangeError
from beliefplan.sim._bullet import p
from beliefplan.sim.food.catalog import FoodObject
from beliefplan.validation import check_scalar

__all__ = ["FOOD_COLOURS", "camera_image", "knife_press_snapshot"]

#: Display colour (RGBA) of each catalog category in snapshots; others keep the kitchen's.
FOOD_COLOURS = {
    "tomato": (0.85, 0.15, 0.1, 1.0),
    "cucumber": (0.25, 0.55, 0.2, 1.0),
    "apple": (0.75, 0.2, 0.15, 1.0),
    "bread": (0.85, 0.65, 0.35, 1.0),
    "banana": (0.95, 0.85, 0.3, 1.0),
    "soft_bun": (0.9, 0.7, 0.45, 1.0),
    "peeled_banana": (0.97, 0.93, 0.75, 1.0),
    "bagel": (0.75, 0.5, 0.25, 1.0),
    "cream_cheese": (0.97, 0.96, 0.9, 1.0),
    "tofu": (0.95, 0.95, 0.88, 1.0),
    "lettuce": (0.45, 0.75, 0.3, 1.0),
    "cheddar": (0.98, 0.75, 0.2, 1.0),
}

_MAX_PIXELS = 4096  # per side; TinyRenderer's cost grows with the pixel count


def _check_size(width, height) -> tuple[int, int]:
    out = []
    for name, v in (("width", width), ("height", height)):
        out.append(check_scalar(v, name, low=16, high=_MAX_PIXELS, context="the snapshot"))
    return out[0], out[1]


def camera_image(kitchen, *, width: int = 640, height: int = 480,
                 target=(0.5, 0.0, 0.07), distance: float = 0.6, yaw: float = 15.0,
                 pitch: float = -22.0, fov: float = 50.0) -> np.ndarray:
    """Render the kitchen as it is now with TinyRenderer.

    Parameters
    ----------
    kitchen : Kitchen
        Its physics client is rendered (a DIRECT client is enough).
    width, height : int
        Image size in pixels, 16..4096 each.
    target : sequence of float, length 3
        The point the camera looks at, m (default: above the food on the board).
    distance : float
        Camera distance from ``target``, m (> 0).
    yaw, pitch : float
        Camera angles about ``target``, degrees (PyBullet's convention: yaw about +z,
        negative pitch looks down).
    fov : float
        Vertical field of view, degrees, in (0, 180).

    Returns
    -------
    numpy.ndarray, shape (height, width, 3), dtype uint8
        RGB pixels.

    Raises
    ------
    InvalidInputError
        For a closed kitchen or bad camera settings.
    """
    w, h = _check_size(width, height)
    client = getattr(kitchen, "client", None)
    if client is None or not p.isConnected(client):
        raise InvalidInputError("the kitchen is closed; render an open Kitchen")
    tgt = np.asarray(target, dtype=float)
    if tgt.shape != (3,) or not np.all(np.isfinite(tgt)):
        raise InvalidInputError(f"target must be 3 finite numbers; got {target!r}")
    if not (math.isfinite(distance) and distance > 0):
        raise InvalidInputError(f"distance must be a positive number of metres; got {distance!r}")
    if not (math.isfinite(fov) and 0 < fov < 180):
        raise ParameterRangeError("fov", fov, 0, 180, "the snapshot")
    view = p.computeViewMatrixFromYawPitchRoll(tgt.tolist(), float(distance), float(yaw),
                                               float(pitch), 0.0, 2, physicsClientId=client)
    proj = p.computeProjectionMatrixFOV(float(fov), w / h, 0.02, 5.0, physicsClientId=client)
    _, _, rgba, _, _ = p.getCameraImage(w, h, view, proj, shadow=1,
                                        lightDirection=[0.6, -0.4, 1.0],
                                        renderer=p.ER_TINY_RENDERER,
                                        physicsClientId=client)
    # getCameraImage returns a flat tuple or an array depending on the numpy build
    return np.asarray(rgba, dtype=np.uint8).reshape(h, w, 4)[:, :, :3].copy()


def knife_press_snapshot(kitchen, obj: FoodObject, *, steady: bool = True, phase: float = 0.5,
                         width: int = 640, height: int = 480, **camera) -> np.ndarray:
    """Render the knife press of ``cut_knife_fork`` (``steady``) or ``cut_knife_gripper``.

    Parameters
    ----------
    kitchen : Kitchen
    obj : FoodObject
        Placed on the board (its ``state`` is not changed).
    steady : bool
        Pin the object with the left fork, as ``cut_knife_fork`` does.
    phase : float
        How far the blade has gone down, in [0, 1]: 0 just above the object (the end of the
        approach), 1 at the bottom of the press.
    width, height : int
        Image size in pixels.
    **camera
        Passed to :func:`camera_image` (``target``, ``distance``, ``yaw``, ``pitch``,
        ``fov``); the default target is the object's centre.

    Returns
    -------
    numpy.ndarray, shape (height, width, 3), dtype uint8

    Raises
    ------
    InvalidInputError, ParameterRangeError
        For a bad phase or camera setting.
    SimulationError
        If an arm cannot reach the pose.
    """
    # hoisted here: the kitchen's private helpers lay the press out exactly as it runs
    from beliefplan.sim import manipulation
    from beliefplan.sim.actions import sample_timeline
    from beliefplan.sim.arm import KNOT_DT, REST
    from beliefplan.sim.kitchen import _hand_path
    from beliefplan.sim.tools import SPECS

    if not (isinstance(phase, (int, float, np.floating)) and 0.0 <= float(phase) <= 1.0):
        raise ParameterRangeError("phase", phase, 0.0, 1.0, "the knife press snapshot")
    _check_size(width, height)
    obj = manipulation.check_object(obj)
    plan = manipulation.press_plan(obj, steady)
    centre, yaw = kitchen._place(obj)
    _, poses = sample_timeline(plan, KNOT_DT)
    # the blade's depth along the plan: pick the knot nearest the asked depth on the way down
    z = poses["right"][:, 2]
    lowest = int(np.argmin(z))
    goal = z[0] + float(phase) * (z[lowest] - z[0])
    k = int(np.argmin(np.abs(z[: lowest + 1] - goal)))
    tools = {"right": "knife", **({"left": "fork"} if steady else {})}
    for name, arm in kitchen.arms.items():
        kind = tools.get(name)
        if kind is None:
            arm.reset(REST)
            continue
        tip = SPECS[kind].tip
        pos, orn = _hand_path(poses[name][k:k + 1], centre, yaw, tip)
        arm.reset(arm.ik(pos[0].tolist(), orn[0].tolist(), REST, "render", repeats=3))
        arm.attach(kitchen._tool_for(name, kind))
    colour = FOOD_COLOURS.get(obj.category)
    if colour is not None:
        p.changeVisualShape(kitchen._food_body, -1, rgbaColor=list(colour),
                            physicsClientId=kitchen.client)
    camera.setdefault("target", (float(centre[0]), float(centre[1]), float(centre[2]) + 0.03))
    return camera_image(kitchen, width=width, height=height, **camera)
