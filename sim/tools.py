"""Household tools built from PyBullet primitives, and attaching them to a hand.

Tool frame = the Panda grasp-target frame when held: +z runs from the fingers
towards the working end, so with the hand pointing down the tip is below the hand.
"""

from __future__ import annotations

from dataclasses import dataclass

from beliefplan.errors import UnknownNameError
from beliefplan.sim._bullet import p

HANDLE_RADIUS = 0.006
HANDLE = (-0.03, 0.06)  # z range of the handle in the tool frame, m


@dataclass(frozen=True)
class ToolSpec:
    """Geometry of a tool.

    Attributes
    ----------
    kind : str
        "fork", "knife" or "spatula".
    tip : float
        Distance from the grasp point to the working end along +z, m.
    mass : float
        kg.
    """

    kind: str
    tip: float
    mass: float


SPECS = {
    "fork": ToolSpec("fork", tip=0.11, mass=0.045),
    "knife": ToolSpec("knife", tip=0.11, mass=0.07),
    "spatula": ToolSpec("spatula", tip=0.12, mass=0.06),
}


def _parts(kind: str):
    """(shape type, kwargs, position) of each primitive of a tool."""
    h_len = HANDLE[1] - HANDLE[0]
    parts = [(p.GEOM_CYLINDER, {"radius": HANDLE_RADIUS, "length": h_len},
              (0.0, 0.0, 0.5 * (HANDLE[0] + HANDLE[1])))]
    tip = SPECS[kind].tip
    if kind == "fork":
        length = tip - HANDLE[1]
        for dx in (-0.0075, -0.0025, 0.0025, 0.0075):  # 4 tines of 1.2 mm radius
            parts.append((p.GEOM_CYLINDER, {"radius": 0.0012, "length": length},
                          (dx, 0.0, HANDLE[1] + 0.5 * length)))
    elif kind == "knife":
        half = 0.5 * (tip - HANDLE[1])
        parts.append((p.GEOM_BOX, {"halfExtents": (0.0006, 0.05, half)},
                      (0.0, 0.0, HANDLE[1] + half)))
    else:
        shank = 0.5 * (tip - 0.002 - HANDLE[1])  # a thin neck from the handle to the plate
        parts.append((p.GEOM_BOX, {"halfExtents": (0.004, 0.001, shank)},
                      (0.0, 0.0, HANDLE[1] + shank)))
        parts.append((p.GEOM_BOX, {"halfExtents": (0.04, 0.05, 0.001)},
                      (0.0, 0.0, tip - 0.001)))
    return parts


def create_tool(kind: str, position, client: int) -> int:
    """Create a tool's multibody at a parking position; returns its body id."""
    if kind not in SPECS:
        raise UnknownNameError("tool", kind, SPECS)
    shapes = _parts(kind)
    types = [s[0] for s in shapes]
    radii = [s[1].get("radius", 0.0) for s in shapes]
    lengths = [s[1].get("length", 0.0) for s in shapes]
    halves = [s[1].get("halfExtents", (0, 0, 0)) for s in shapes]
    frames = [s[2] for s in shapes]
    col = p.createCollisionShapeArray(types, radii=radii, halfExtents=halves, lengths=lengths,
                                      collisionFramePositions=frames, physicsClientId=client)
    colour = {"fork": (0.75, 0.75, 0.78, 1), "knife": (0.85, 0.85, 0.9, 1),
              "spatula": (0.3, 0.3, 0.3, 1)}[kind]
    vis = p.createVisualShapeArray(types, radii=radii, halfExtents=halves, lengths=lengths,
                                   visualFramePositions=frames,
                                   rgbaColors=[colour] * len(shapes), physicsClientId=client)
    return p.createMultiBody(SPECS[kind].mass, col, vis, basePosition=position,
                             physicsClientId=client)
