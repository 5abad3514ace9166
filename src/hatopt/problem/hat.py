"""The hat of a problem file: its shape (brim and crown) and its mass properties.

A hat is a brim (a disc of ``radius_m`` and ``thickness_m``; in the arm's plane a bar of that
half-width) and a crown on it (an opening of ``radius_m``, ``height_m`` above the brim's
mid-plane, walls and top of ``wall_m``: hollow, so in the plane two walls and a top). The
gripper holds the brim's edge: the brim lies along the gripper's +x axis from the grip, the
crown's axis is at x = brim radius, the crown is on the gripper's -y side.

Mass properties are either given (``mass_kg``, ``com_m``, ``inertia_kg_m2``) or derived from
the shape as thin shells of ``areal_density_kg_m2`` (:func:`shell_mass_properties`).

The older flat keys stay valid: ``brim_width_m`` (= 2 x brim radius), ``crown_width_m`` (the
crown's outer width) and ``crown_height_m``; a hat written that way has a *solid* crown, as
before (no ``crown.wall_m``). Cross-field checks are :func:`hat_issues`, called by the problem.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from pydantic import field_validator, model_serializer

from hatopt.problem.messages import Issue
from hatopt.problem.types import Length, MassOrNone, Moment, Offset, Positive, Strict

DEFAULT_BRIM_RADIUS_M = 0.15
DEFAULT_BRIM_THICKNESS_M = 0.01  # also the scene's old brim_thickness_m default
DEFAULT_CROWN_OUTER_HALF_WIDTH_M = 0.08
DEFAULT_CROWN_HEIGHT_M = 0.1
DEFAULT_MASS_KG = 0.1
DEFAULT_COM_M = (0.15, -0.03, 0.0)
DEFAULT_INERTIA_KG_M2 = (2e-4, 8e-4, 8e-4)


class _Optional(Strict):
    """A section whose optional keys are absent or a value, never null: ``null`` is refused as the
    typo it is, and what is not given stays out of the dump (which then reads back the same)."""

    @field_validator("*", mode="before")
    @classmethod
    def _no_null(cls, value):
        if value is None:
            raise ValueError("expected a value, got null (an empty value); leave the key out for its default")
        return value

    @model_serializer(mode="wrap")
    def _without_absent(self, handler):
        return {key: value for key, value in handler(self).items() if value is not None}


class Brim(_Optional):
    """The brim: a disc (in the plane, a bar) of ``radius_m`` from its centre to the gripped edge."""

    radius_m: Positive = DEFAULT_BRIM_RADIUS_M  # in the planar section: the half-width
    thickness_m: Positive | None = None  # default: the scene's brim_thickness_m, else 1 cm


class Crown(Strict):
    """The crown: hollow, open at the brim (the opening's ``radius_m``, inside the walls), ``height_m``
    from the brim's mid-plane to the top's outside, walls and top ``wall_m`` thick."""

    radius_m: Positive  # the opening's radius (in the planar section: its half-width)
    height_m: Positive
    wall_m: Positive = 0.005


class Hat(_Optional):
    """The payload held at the brim's edge; the brim lies along the gripper's x axis."""

    brim: Brim | None = None
    crown: Crown | None = None
    # mass properties: given (in the gripper frame, inertia diagonal about the COM) ...
    mass_kg: MassOrNone | None = None  # default 0.1 kg
    com_m: tuple[Offset, Offset, Offset] | None = None
    # principal moments about the COM (a diagonal tensor); a rigid body's obey the triangle
    # inequality (each at most the sum of the other two), checked in hat_issues
    inertia_kg_m2: tuple[Moment, Moment, Moment] | None = None
    # ... or derived from the shape: thin shells of this surface density
    areal_density_kg_m2: Positive | None = None
    # the older flat keys (solid crown)
    brim_width_m: Length | None = None
    crown_width_m: Length | None = None
    crown_height_m: Length | None = None

    # --- the shape, resolved

    def section(self, scene_brim_thickness: float | None = None) -> HatSection:
        """The resolved dimensions (defaults filled in). The brim's thickness is the hat's, else the
        scene's ``brim_thickness_m`` (where older files give it), else 1 cm."""
        brim = self.brim or Brim()
        radius = self.brim_width_m / 2 if self.brim_width_m is not None else brim.radius_m
        thickness = brim.thickness_m or scene_brim_thickness or DEFAULT_BRIM_THICKNESS_M
        if self.crown is not None:
            c = self.crown
            return HatSection(radius, thickness, c.radius_m, c.height_m, c.wall_m)
        outer = self.crown_width_m / 2 if self.crown_width_m is not None else DEFAULT_CROWN_OUTER_HALF_WIDTH_M
        height = self.crown_height_m if self.crown_height_m is not None else DEFAULT_CROWN_HEIGHT_M
        return HatSection(radius, thickness, outer, height, None)

    # --- mass properties, resolved

    def mass_properties(self, scene_brim_thickness: float | None = None) -> tuple[float, np.ndarray, np.ndarray]:
        """``(mass, com (3,), inertia (3, 3) about the COM)`` in the gripper frame: given, or derived
        from the shape (thin shells of ``areal_density_kg_m2``)."""
        if self.areal_density_kg_m2 is not None:
            return shell_mass_properties(self.section(scene_brim_thickness), self.areal_density_kg_m2)
        mass = DEFAULT_MASS_KG if self.mass_kg is None else self.mass_kg
        com = np.asarray(DEFAULT_COM_M if self.com_m is None else self.com_m, float)
        inertia = np.diag(DEFAULT_INERTIA_KG_M2 if self.inertia_kg_m2 is None else self.inertia_kg_m2)
        return float(mass), com, np.asarray(inertia, float)

    def mass(self) -> float:
        return self.mass_properties()[0]


@dataclass(frozen=True)
class Part:
    """A rectangle of the hat's planar section in the gripper frame: x in [x0, x1], y in [y0, y1]."""

    name: str
    x0: float
    x1: float
    y0: float
    y1: float

    @property
    def centre(self) -> tuple[float, float]:
        return (self.x0 + self.x1) / 2, (self.y0 + self.y1) / 2

    @property
    def half_sizes(self) -> tuple[float, float]:
        return (self.x1 - self.x0) / 2, (self.y1 - self.y0) / 2

    def corners(self) -> np.ndarray:
        return np.array([[self.x0, self.y0], [self.x1, self.y0], [self.x1, self.y1], [self.x0, self.y1]])


HULL_PARTS = ("brim_hull", "crown_hull")  # a hollow hat's hull (the optimiser's, away from the head)
CONTACT_PARTS = ("crown_inside", "crown_inside_far", "crown_inside_top")  # may touch the head it rests on


@dataclass(frozen=True)
class HatSection:
    """The hat's dimensions, resolved (m). ``wall`` None: a solid crown of outer half-width
    ``crown_radius`` (the older flat keys); else a hollow crown whose opening is ``crown_radius``."""

    brim_radius: float
    brim_thickness: float
    crown_radius: float
    crown_height: float
    wall: float | None

    @property
    def hollow(self) -> bool:
        return self.wall is not None

    @property
    def axis_x(self) -> float:
        """The crown's axis in the gripper frame (x; it is parallel to the gripper's y)."""
        return self.brim_radius

    @property
    def outer_half_width(self) -> float:
        return self.crown_radius + (self.wall or 0.0)

    @property
    def inside_height(self) -> float:
        """From the opening (the brim's underside) up to the inside of the top."""
        return self.crown_height - (self.wall or 0.0) + self.brim_thickness / 2

    def hull(self) -> list[Part]:
        """Two rectangles containing the hat: the whole brim bar and the crown's outline (solid).
        For a solid crown this is the hat itself (``brim``, ``crown``); for a hollow one they are
        named ``brim_hull`` and ``crown_hull`` (:data:`HULL_PARTS`)."""
        c, t, o, h = self.axis_x, self.brim_thickness, self.outer_half_width, self.crown_height
        names = HULL_PARTS if self.hollow else ("brim", "crown")
        return [Part(names[0], 0.0, 2 * self.brim_radius, -t / 2, t / 2), Part(names[1], c - o, c + o, -h, 0.0)]

    def parts(self) -> list[Part]:
        """The hat's planar section as rectangles (gripper frame; up at the goal is -y).

        Solid crown: :meth:`hull`. Hollow: the brim either side of the opening, and the crown's
        walls and top, each split in an outer half (``crown_wall``, ``crown_wall_far``,
        ``crown_top``, which must clear the head) and an inner half (:data:`CONTACT_PARTS`, which
        may touch it). The walls reach down to the brim's underside; "far" is away from the grip.
        """
        if not self.hollow:
            return self.hull()
        c, t, r, h, w = self.axis_x, self.brim_thickness, self.crown_radius, self.crown_height, self.wall
        b, m = t / 2, w / 2
        return [
            Part("brim", 0.0, c - r - w, -b, b),
            Part("brim_far", c + r + w, 2 * self.brim_radius, -b, b),
            Part("crown_wall", c - r - w, c - r - m, -h, b),
            Part("crown_wall_far", c + r + m, c + r + w, -h, b),
            Part("crown_top", c - r - m, c + r + m, -h, -h + m),
            Part("crown_inside", c - r - m, c - r, -h + m, b),
            Part("crown_inside_far", c + r, c + r + m, -h + m, b),
            Part("crown_inside_top", c - r, c + r, -h + m, -h + w),
        ]


def shell_mass_properties(section: HatSection, density: float) -> tuple[float, np.ndarray, np.ndarray]:
    """Mass, COM and inertia about the COM (gripper frame) of the hat as thin shells of areal
    ``density`` (kg/m²), at the walls' mid-surfaces: the brim an annulus from the crown's wall to the
    brim's edge, the crown a cylinder and a disc (its top). The hat is axisymmetric about the crown's
    axis (gripper -y through x = brim radius), so the inertia is diagonal, equal about x and z.

    Closed forms (u along the axis, up from the brim's mid-plane): annulus (a..R): axial m(R²+a²)/2,
    about a diameter m(R²+a²)/4; cylinder (radius a, height H): axial m a², transverse m(a²/2 + H²/12)
    about its centre; disc: axial m a²/2, transverse m a²/4; then parallel axes to the COM.
    """
    R = section.brim_radius
    w = section.wall or 0.0
    a = section.crown_radius + w / 2  # the walls' mid-surface (a solid crown: its outline)
    top = section.crown_height - w / 2
    rho = density
    m_brim = rho * math.pi * (R**2 - a**2)
    m_wall = rho * 2 * math.pi * a * top
    m_top = rho * math.pi * a**2
    pieces = [  # (mass, u of its COM, axial, transverse about its own COM)
        (m_brim, 0.0, m_brim * (R**2 + a**2) / 2, m_brim * (R**2 + a**2) / 4),
        (m_wall, top / 2, m_wall * a**2, m_wall * (a**2 / 2 + top**2 / 12)),
        (m_top, top, m_top * a**2 / 2, m_top * a**2 / 4),
    ]
    mass = sum(p[0] for p in pieces)
    u_c = sum(p[0] * p[1] for p in pieces) / mass
    axial = sum(p[2] for p in pieces)
    transverse = sum(p[3] + p[0] * (p[1] - u_c) ** 2 for p in pieces)
    com = np.array([section.axis_x, -u_c, 0.0])
    return mass, com, np.diag([transverse, axial, transverse])


def hat_issues(hat: Hat | None, scene_brim_thickness: float | None) -> list[Issue]:
    """Cross-field problems of a ``hat:`` section (each naming its field): the shape's two spellings
    mixed, mass given twice, a crown that does not fit on its brim."""
    if hat is None:
        return []
    issues = []
    at = lambda *loc: ("hat", *loc)  # noqa: E731
    old = [k for k in ("brim_width_m", "crown_width_m", "crown_height_m") if getattr(hat, k) is not None]
    if hat.brim is not None and hat.brim_width_m is not None:
        issues.append(Issue(at("brim_width_m"), "the brim is given twice; keep hat.brim.radius_m", see=(at("brim"),)))
    if hat.crown is not None and {"crown_width_m", "crown_height_m"} & set(old):
        key = "crown_width_m" if hat.crown_width_m is not None else "crown_height_m"
        issues.append(Issue(at(key), "the crown is given twice; keep hat.crown", see=(at("crown"),)))
    given = [k for k in ("mass_kg", "com_m", "inertia_kg_m2") if getattr(hat, k) is not None]
    if hat.areal_density_kg_m2 is not None and given:
        issues.append(Issue(at(given[0]), "mass properties are given and also derived from areal_density_kg_m2; "
                                          "give one of the two", see=(at("areal_density_kg_m2"),)))
    thickness = hat.brim.thickness_m if hat.brim is not None else None
    if thickness is not None and scene_brim_thickness is not None and thickness != scene_brim_thickness:
        issues.append(Issue(at("brim", "thickness_m"), f"{thickness:g} m, but scene.brim_thickness_m says "
                                                       f"{scene_brim_thickness:g} m; give it once, here",
                            see=(("scene", "brim_thickness_m"),)))
    if hat.inertia_kg_m2 is not None:
        issues += _triangle_issues(hat.inertia_kg_m2)
    if issues:
        return issues
    s = hat.section()
    if s.outer_half_width >= s.brim_radius:
        loc = at("crown", "radius_m") if hat.crown is not None else at("crown_width_m")
        issues.append(Issue(loc, f"the crown ({s.outer_half_width:g} m from its axis to the outside of its wall) "
                                 f"does not fit on a brim of radius {s.brim_radius:g} m",
                            see=(at("brim", "radius_m") if hat.brim is not None else at("brim_width_m"),)))
    if s.hollow and s.wall >= s.crown_height:
        issues.append(Issue(at("crown", "wall_m"), f"walls {s.wall:g} m thick leave no room inside a crown "
                                                   f"{s.crown_height:g} m high", see=(at("crown", "height_m"),)))
    return issues


def _triangle_issues(moments) -> list[Issue]:
    """Principal moments that no rigid body has: one larger than the other two together."""
    for i, moment in enumerate(moments):
        others = [j for j in range(3) if j != i]
        rest = sum(moments[j] for j in others)
        if moment > rest * (1 + 1e-9) + 1e-300:
            return [Issue(("hat", "inertia_kg_m2", i), f"{moment:g} kg m^2 is more than the other two principal "
                          f"moments together ({moments[others[0]]:g} + {moments[others[1]]:g}): no rigid body "
                          f"has such an inertia (triangle inequality)",
                          see=tuple(("hat", "inertia_kg_m2", j) for j in others))]
    return []
