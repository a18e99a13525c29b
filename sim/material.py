"""Tool–food contact model evaluated every physics step.

Rigid food in PyBullet cannot be pierced, cut, bent or pulled apart (soft bodies are
30-100x slower and under-report contact forces; see the project's PyBullet facts), so
the food's mechanics live here, in plain Python floats (numpy's per-call overhead would
dominate at this size), and the kitchen applies the resulting forces with
``applyExternalForce`` to the tool and their reaction to the food.

Magnitudes are calibrated against literature figures: Young's modulus from ~16 kPa
(cream cheese) to ~4 MPa (apple; tomato ~0.4 MPa, cucumber ~2.5 MPa), fork puncture
from a fraction of a newton to ~16 N (tomato skin ~5 N, ripe banana ~13 N), fracture
toughness 30-400 J/m^2, bread-like crumb separating over tens of millimetres, brittle
produce at strains of a few percent.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from beliefplan.sim.food.catalog import FoodObject, top_height


def _logerp(lo: float, hi: float, x: float) -> float:
    """Log-linear interpolation: lo at x=0, hi at x=1."""
    return lo * (hi / lo) ** x


@dataclass(frozen=True)
class Material:
    """Physical parameters derived from a property vector (SI units).

    Attributes
    ----------
    modulus : float
        Young's modulus, Pa (hardness).
    puncture_stress : float
        Scales the force at which a tool breaks the surface, N (hardness).
    yield_ratio : float
        Yield force over puncture force before puncture; below 1 the surface flows
        plastically before it breaks (plasticity).
    permanent : float
        Fraction of plastic set that stays after unloading (plasticity).
    recovery_time : float
        Time constant of elastic recovery, s (elasticity).
    hc_damping : float
        Hunt–Crossley damping coefficient, s/m (elasticity: restitution).
    toughness : float
        Fracture toughness, J/m^2 (tensile strength).
    tensile_force : float
        Peak cohesive force between two forks pulled apart, N (tensile strength).
    fracture_strain : float
        Strain at the cohesive peak (brittleness: small for brittle food).
    softening : float
        Post-peak softening length over the peak opening (brittleness).
    crack_jump : float
        Length a crack runs ahead when a brittle front breaks, m (brittleness).
    adhesion : float
        Pull-off force scale on withdrawal, N (adhesiveness).
    stretch : float
        Length over which adhesion acts before the bond breaks, m (adhesiveness).
    friction : float
        Coefficient of tool friction (adhesiveness and plasticity).
    """

    modulus: float
    puncture_stress: float
    yield_ratio: float
    permanent: float
    recovery_time: float
    hc_damping: float
    toughness: float
    tensile_force: float
    fracture_strain: float
    softening: float
    crack_jump: float
    adhesion: float
    stretch: float
    friction: float

    @classmethod
    def from_properties(cls, y) -> Material:
        """Map a property vector (6,) in [0, 1] to physical parameters."""
        h, p, e, t, b, a = (float(v) for v in y)
        restitution = 0.1 + 0.85 * e
        return cls(
            modulus=_logerp(1.6e4, 4.0e6, h),
            puncture_stress=_logerp(0.4, 16.0, h),
            yield_ratio=1.25 - 1.1 * p,
            permanent=0.05 + 0.9 * p,
            recovery_time=0.06 + 1.2 * (1.0 - e),
            hc_damping=1.5 * (1.0 - restitution) / 0.05,
            toughness=_logerp(30.0, 400.0, t),
            tensile_force=_logerp(0.2, 14.0, t),
            fracture_strain=0.02 + 0.35 * (1.0 - b),
            softening=0.15 + 3.0 * (1.0 - b) ** 2,
            crack_jump=0.0015 * b * b,
            adhesion=2.5 * a**1.5,
            stretch=0.001 + 0.005 * a,
            friction=0.15 + 0.45 * a + 0.1 * p,
        )


@dataclass(frozen=True)
class ToolGeometry:
    """How a tool meets the food.

    Attributes
    ----------
    name : str
    stiffness_area : float
        Indentation stiffness over modulus, m (flat-punch: 2 a / (1 - nu^2) summed
        over the tines, or a blade's edge length).
    puncture_scale : float
        Puncture force multiplier relative to a fork.
    friction_scale : float
        Shaft/blade friction per unit depth over (friction coefficient x modulus), m.
    adhesion_scale : float
        Adhesion multiplier relative to a fork.
    edge_length : float
        Length of a blade's edge in the food, m; 0 for tines, whose cutting force
        scales with the puncture force instead.
    """

    name: str
    stiffness_area: float
    puncture_scale: float
    friction_scale: float
    adhesion_scale: float
    edge_length: float = 0.0


FORK = ToolGeometry("fork", stiffness_area=4 * 2 * 1.2e-3 / 0.8, puncture_scale=1.0,
                    friction_scale=8e-5, adhesion_scale=1.0)


def knife_geometry(edge_length: float) -> ToolGeometry:
    """A knife whose edge meets ``edge_length`` metres of food."""
    s = edge_length / 0.04
    return ToolGeometry("knife", stiffness_area=0.5 * edge_length, puncture_scale=1.6 * s,
                        friction_scale=2e-4 * s, adhesion_scale=1.8 * s,
                        edge_length=edge_length)


class AxialContact:
    """A tool entering the food along the vertical axis at one surface point.

    Before puncture: Hunt–Crossley elastic indentation with plastic yield and
    recovery. At the puncture force the surface breaks; then a crack front ahead of
    the tip resists with the cutting force (steady flow for ductile food, a
    stick-slip sawtooth for brittle food), and shaft friction acts both ways. After
    the tip leaves the surface, adhesion pulls until the bond stretches out.

    Parameters
    ----------
    food : FoodObject
        Its ``state`` is read at the start and written by :meth:`commit`.
    tool : ToolGeometry
    x, y : float
        Entry point in the object frame, m.
    """

    HOLE_RADIUS = 0.004
    #: Plastic set at which tines sunk into soft food count as through its surface, m.
    FLOW_PUNCTURE = 0.003

    def __init__(self, food: FoodObject, tool: ToolGeometry, x: float, y: float):
        m = Material.from_properties(food.properties)
        self.m, self.tool, self.x, self.y = m, tool, x, y
        # every catalog shape is symmetric about its centre: local thickness is twice the top
        self.thickness = 2.0 * top_height(food.shape, food.dims, x, y)
        self.k = m.modulus * tool.stiffness_area
        self.f_puncture = m.puncture_stress * tool.puncture_scale
        if tool.edge_length > 0.0:  # a blade: toughness times the edge it drives through
            self.f_cut = m.toughness * tool.edge_length
        else:
            self.f_cut = self.f_puncture * (0.25 + 0.35 * math.log10(m.toughness / 30.0))
        self.f_yield0 = self.f_puncture * m.yield_ratio
        e = float(food.properties[2])
        # the zone ahead of the tip sits in series with the body, so it is no stiffer than
        # the flat-punch indentation; an elastic one stores a long recoverable indentation
        # that pushes the tool back on withdrawal, a plastic one keeps little
        self.k_front = (1.0 - 0.7 * e) * self.k
        # elastic flesh closes around the tines or blade and grips them
        self.shaft = (m.friction * tool.friction_scale * m.modulus * (0.4 + 1.2 * e)
                      + 20.0 * m.adhesion)
        self.f_adhesion = m.adhesion * tool.adhesion_scale
        self.punctured, self.front, self.plastic, self.peak_plastic = False, 0.0, 0.0, 0.0
        self.touched, self.adhesion_broken = False, False
        self._hole = _nearest(food.state.holes, x, y, self.HOLE_RADIUS)
        self._dent = _nearest(food.state.dents, x, y, self.HOLE_RADIUS)
        if self._hole is not None:
            self.punctured, self.front = True, self._hole[2]
        elif self._dent is not None:
            # a dent holds only the permanent set; recovery must not shrink it further
            self.plastic = self._dent[2]
            self.peak_plastic = self._dent[2] / self.m.permanent

    def force(self, depth: float, rate: float, dt: float) -> float:
        """Force resisting penetration (positive pushes the tool out), N.

        Parameters
        ----------
        depth : float
            Tip depth below the undeformed surface, m (negative above it).
        rate : float
            d depth / dt, m/s (positive going in).
        dt : float
            Physics step, s.
        """
        m = self.m
        if depth <= 0.0:
            if not self.touched or self.adhesion_broken:
                return 0.0
            s = -depth
            if s > 6.0 * m.stretch:
                self.adhesion_broken = True
                return 0.0
            return -self.f_adhesion * (s / m.stretch) * math.exp(1.0 - s / m.stretch)
        self.touched = True
        self.adhesion_broken = False
        damping = max(0.0, 1.0 + m.hc_damping * rate)
        if not self.punctured:
            elastic = depth - self.plastic
            if elastic <= 0.0:
                self._recover(dt)
                return 0.0
            f = self.k * elastic
            f_yield = self.f_yield0 * (1.0 + 60.0 * self.plastic)  # crumb densifies
            if f > f_yield:  # plastic flow: the set grows so the force stays on the yield surface
                self.plastic = depth - f_yield / self.k
                self.peak_plastic = max(self.peak_plastic, self.plastic)
                f = f_yield
            elif rate < 0.0:
                self._recover(dt)
            # skin breaks at the puncture force; soft food lets the tines sink in by flow
            if f > self.f_puncture or self.plastic > self.FLOW_PUNCTURE:
                self.punctured, self.front = True, depth
            return f * damping
        f_front = 0.0
        if depth > self.front and self.front < self.thickness:
            f_front = self.k_front * (depth - self.front)
            if f_front > self.f_cut:
                # the front moves with the tip; a brittle crack runs ahead and unloads it
                self.front = depth - self.f_cut / self.k_front + m.crack_jump
                f_front = max(0.0, self.k_front * (depth - self.front))
        inside = min(depth, self.front, self.thickness)
        # regularized Coulomb friction; a sharper switch makes the tool-food pair ring
        friction = self.shaft * inside * math.tanh(rate / 0.01)
        return f_front * damping + friction

    def _recover(self, dt: float) -> None:
        floor = self.m.permanent * self.peak_plastic
        self.plastic -= (self.plastic - floor) * min(1.0, dt / self.m.recovery_time)

    def commit(self, food: FoodObject) -> None:
        """Write the lasting damage of this contact into the food's state (in place for
        a hole or dent it reopened)."""
        if self.punctured:
            if self._hole is not None:
                self._hole[2] = max(self._hole[2], self.front)
            else:
                food.state.holes.append([self.x, self.y, self.front])
        elif self.peak_plastic > 0.0:
            dent = self.m.permanent * self.peak_plastic
            if self._dent is not None:
                self._dent[2] = max(self._dent[2], dent)
            else:
                food.state.dents.append([self.x, self.y, dent])


def _nearest(marks: list, x: float, y: float, radius: float):
    """The entry of ``marks`` ([x, y, value] lists) within ``radius`` of (x, y), if any."""
    for mark in marks:
        if (mark[0] - x) ** 2 + (mark[1] - y) ** 2 < radius * radius:
            return mark
    return None


class CohesiveLink:
    """The material between two inserted forks pulled apart (lateral split).

    A cohesive law: elastic up to the peak force, then softening over a length set by
    brittleness (abrupt for brittle food, tens of millimetres for bread crumb);
    unloading returns towards a plastic opening (large for plastic food), so the
    reverse motion meets less resistance. Fully softened means separated.

    Parameters
    ----------
    food : FoodObject
    gauge : float
        Initial distance between the forks, m.
    """

    def __init__(self, food: FoodObject, gauge: float):
        m = Material.from_properties(food.properties)
        scale = (food.half_extents[1] * food.half_extents[2]) / (0.02 * 0.015)
        self.f_peak = m.tensile_force * min(2.0, max(0.3, scale))
        self.w_peak = m.fracture_strain * gauge
        self.w_soft = self.w_peak * m.softening
        self.k = self.f_peak / self.w_peak
        self.plastic_ratio = 0.2 + 0.75 * (food.properties[1])
        self.w_max = food.state.tensile_damage * self.w_soft + (
            self.w_peak if food.state.tensile_damage > 0 else 0.0
        )
        self.separated = food.state.pieces > 1

    def _envelope(self, w: float) -> float:
        if w <= self.w_peak:
            return self.k * w
        return self.f_peak * max(0.0, 1.0 - (w - self.w_peak) / self.w_soft)

    def force(self, opening: float) -> float:
        """Cohesive force pulling the forks together (N) at an opening (m)."""
        if self.separated:
            return 0.0
        if opening >= self.w_max:
            self.w_max = opening
            f = self._envelope(opening)
            if opening > self.w_peak + self.w_soft:
                self.separated = True
            return f
        w_p = self.w_max * self.plastic_ratio if self.w_max > self.w_peak * 0.3 else 0.0
        if opening >= w_p:  # unloading line from the largest opening down to the plastic one
            f_max = self._envelope(self.w_max)
            return f_max * (opening - w_p) / max(self.w_max - w_p, 1e-6)
        return self.k * (opening - w_p)  # pushing the stretched material back together

    def commit(self, food: FoodObject) -> None:
        """Record the damage; a separated object is in two pieces."""
        if self.w_max > self.w_peak:
            food.state.tensile_damage = min(1.0, (self.w_max - self.w_peak) / self.w_soft)
        if self.separated:
            food.state.pieces = max(food.state.pieces, 2)
            food.state.tensile_damage = 1.0


class BendHinge:
    """Bending about the object's middle: elastic, then plastic yield, then fracture.

    Parameters
    ----------
    food : FoodObject
    """

    def __init__(self, food: FoodObject):
        m = Material.from_properties(food.properties)
        _, hy, hz = food.half_extents
        geom = (hz / 0.015) ** 3 * (hy / 0.02)
        self.k = 3e-7 * m.modulus * min(8.0, max(0.1, geom))
        p, e, b = food.properties[1], food.properties[2], food.properties[4]
        self.theta_yield = 0.04 + 0.4 * (1.0 - p)
        self.theta_fracture = 0.04 + 0.8 * (1.0 - b) * (0.5 + 0.5 * e)
        self.residual = 0.3 * (1.0 - b)
        self.damping = 0.05 * (1.0 - e) * self.k
        self.plastic = food.state.bend_set
        self.broken = food.state.cracked or food.state.pieces > 1

    def moment(self, theta: float, rate: float) -> float:
        """Moment resisting the bend (N m) at an angle (rad) and rate (rad/s)."""
        elastic = theta - self.plastic
        limit = self.k * self.theta_yield
        if abs(self.k * elastic) > limit:  # yield: the set follows the angle
            self.plastic = theta - math.copysign(self.theta_yield, elastic)
            elastic = theta - self.plastic
        if not self.broken and abs(theta) > self.theta_fracture:
            self.broken = True
        scale = self.residual if self.broken else 1.0
        return scale * (self.k * elastic + self.damping * rate)

    def commit(self, food: FoodObject) -> None:
        """Record the permanent bend and any fracture."""
        food.state.bend_set = self.plastic
        if self.broken:
            food.state.cracked = True
            if self.residual < 0.05:
                food.state.pieces = max(food.state.pieces, 2)
