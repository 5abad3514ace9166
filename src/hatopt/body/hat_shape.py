"""The hat in 3-D: its planar section (``problem.hat.HatSection``) revolved about the crown's axis.

In the gripper frame the crown's axis is the line x = brim radius, z = 0, parallel to y, and
the crown is on the gripper's -y side ("up" at the goal). Every part of the planar section is
a rectangle on one side of that axis, so revolving it gives an axisymmetric solid, a
:class:`Ring` (radial extent [r0, r1] from the axis, axial extent [u0, u1], u = -y):

========================  ======================  ===================================
piece                     radial (m)              axial (m), u up from the brim's mid-plane
========================  ======================  ===================================
``hat/brim``              r + w .. R              -t/2 .. t/2
``hat/crown_wall``        r + w/2 .. r + w        -t/2 .. h   (the wall's outer half)
``hat/crown_top``         0 .. r + w/2            h - w/2 .. h
``hat/crown_inside``      r .. r + w/2            -t/2 .. h - w/2  (may touch the head)
``hat/crown_inside_top``  0 .. r                  h - w .. h - w/2  (may touch the head)
========================  ======================  ===================================

(R brim radius, t brim thickness, r the opening's radius, h the crown's height, w the walls.)
:func:`hat_meshes` gives each as a closed coal triangle mesh for the gate (the hat itself, a
:data:`SIDES`-gon); :func:`hat_capsules` gives capsules that contain them, for the optimiser:
rings of capsules over chords.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import coal
import numpy as np

from hatopt.body.capsules import Capsule

SIDES = 64  # polygon of the revolved meshes (the inscribed 64-gon is within 0.12 % of the circle)
PREFIX = "hat/"
CONTACT_PIECES = ("crown_inside", "crown_inside_top")  # may touch the head the hat is put on
BRIM_CHORDS = 12  # capsules per ring of the brim's cover
BRIM_RINGS = 2
CROWN_CHORDS = 10
CROWN_LEVELS = 2


@dataclass(frozen=True)
class Ring:
    """An axisymmetric solid about the crown's axis: radius r0..r1, axial u0..u1 (up = gripper -y)."""

    name: str
    r0: float
    r1: float
    u0: float
    u1: float


def rings(section) -> list[Ring]:
    """The hollow hat of ``section`` as solids of revolution (module docstring's table)."""
    if not section.hollow:
        raise ValueError("a hat in 3-D needs a hollow crown (hat.crown: radius_m, height_m, wall_m)")
    R, t, r, h, w = section.brim_radius, section.brim_thickness, section.crown_radius, section.crown_height, section.wall
    b, m = t / 2, w / 2
    return [
        Ring("brim", r + w, R, -b, b),
        Ring("crown_wall", r + m, r + w, -b, h),
        Ring("crown_top", 0.0, r + m, h - m, h),
        Ring("crown_inside", r, r + m, -b, h - m),
        Ring("crown_inside_top", 0.0, r, h - w, h - m),
    ]


def to_gripper(section, points_axis: np.ndarray) -> np.ndarray:
    """Points (n, 3) in the crown's axis frame (x, y radial, z = u up) -> the gripper frame."""
    p = np.atleast_2d(points_axis)
    return np.column_stack([section.axis_x + p[:, 0], -p[:, 2], p[:, 1]])


def ring_mesh(ring: Ring, sides: int = SIDES) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (axis frame) and outward-oriented triangles of ``ring`` as a closed mesh."""
    angle = 2 * np.pi * np.arange(sides) / sides
    c, s = np.cos(angle), np.sin(angle)
    radii = [ring.r1] if ring.r0 == 0 else [ring.r1, ring.r0]
    vertices, index = [], {}
    for k, radius in enumerate(radii):
        for j, u in enumerate((ring.u0, ring.u1)):
            index[(k, j)] = len(vertices)
            vertices += [(radius * ci, radius * si, u) for ci, si in zip(c, s)]
    triangles = []

    def quad(a, b, c_, d):  # a-b-c-d counter-clockwise seen from outside
        triangles.extend([(a, b, c_), (a, c_, d)])

    outer0, outer1 = index[(0, 0)], index[(0, 1)]
    for i in range(sides):
        n = (i + 1) % sides
        quad(outer0 + i, outer0 + n, outer1 + n, outer1 + i)  # outer wall, normal outward
    if ring.r0 == 0:  # a disc: caps
        centre0, centre1 = len(vertices), len(vertices) + 1
        vertices += [(0.0, 0.0, ring.u0), (0.0, 0.0, ring.u1)]
        for i in range(sides):
            n = (i + 1) % sides
            triangles.append((centre0, outer0 + n, outer0 + i))  # bottom, normal -u
            triangles.append((centre1, outer1 + i, outer1 + n))  # top, normal +u
    else:  # a tube: inner wall and two annular caps
        inner0, inner1 = index[(1, 0)], index[(1, 1)]
        for i in range(sides):
            n = (i + 1) % sides
            quad(inner0 + n, inner0 + i, inner1 + i, inner1 + n)  # inner wall, normal towards the axis
            quad(inner0 + i, inner0 + n, outer0 + n, outer0 + i)  # bottom
            quad(outer1 + i, outer1 + n, inner1 + n, inner1 + i)  # top
    return np.asarray(vertices, float), np.asarray(triangles, int)


def hat_meshes(section, sides: int = SIDES) -> list[tuple[str, coal.BVHModelOBBRSS, np.ndarray, np.ndarray]]:
    """``(name, coal mesh, vertices, triangles)`` per piece, vertices in the gripper frame."""
    out = []
    for ring in rings(section):
        vertices, triangles = ring_mesh(ring, sides)
        vertices = to_gripper(section, vertices)
        mesh = coal.BVHModelOBBRSS()
        mesh.beginModel(len(triangles), len(vertices))
        mesh.addVertices(vertices)
        mesh.addTriangles(triangles)
        mesh.endModel()
        out.append((PREFIX + ring.name, mesh, vertices, triangles))
    return out


def ring_capsules(ring: Ring, chords: int, bands: int = 1, levels: int = 1) -> list[Capsule]:
    """Capsules (axis frame) containing ``ring``, split in ``bands`` radially and ``levels``
    axially: per cell a ring of ``chords`` capsules, each around the chord of the cell's
    mid-circle (radius m) across its sector (half-angle a), at the cell's mid-height.

    The radius: the farthest point of the cell's sector from its chord. In the ring's plane that
    is max(r1 - m cos a, (m - r0) cos a) (the outer arc's middle, or the inner corners: a
    distance to a segment is convex, so its maximum over the sector is on the arcs, where it is
    largest there), combined with the cell's half-height.
    """
    out = []
    half = math.pi / chords
    heights = np.linspace(ring.u0, ring.u1, levels + 1)
    edges = np.linspace(ring.r0, ring.r1, bands + 1)
    for u0, u1 in zip(heights[:-1], heights[1:]):
        u, half_u = (u0 + u1) / 2, (u1 - u0) / 2
        for lo, hi in zip(edges[:-1], edges[1:]):
            mid = (lo + hi) / 2
            radius = math.hypot(max(hi - mid * math.cos(half), (mid - lo) * math.cos(half)), half_u)
            for i in range(chords):
                a0, a1 = 2 * half * i, 2 * half * (i + 1)
                out.append(Capsule(np.array([mid * math.cos(a0), mid * math.sin(a0), u]),
                                   np.array([mid * math.cos(a1), mid * math.sin(a1), u]), radius))
    return out


def hat_capsules(section) -> dict[str, list[Capsule]]:
    """Capsules in the gripper frame per proxy body, each 2-4 cm thick: ``hat/crown`` (its walls,
    inside and out, in :data:`CROWN_LEVELS` rings of chords, and its top in two) and ``hat/brim``
    (:data:`BRIM_RINGS` rings). A single capsule around the crown would bulge its radius below
    the brim, so that the hat could come near the head only from far above it."""
    R, t, r, h, w = section.brim_radius, section.brim_thickness, section.crown_radius, section.crown_height, section.wall
    walls = Ring("walls", r, r + w, -t / 2, h - w)
    top = Ring("top", 0.0, r + w, h - w, h)
    brim = Ring("brim", r + w, R, -t / 2, t / 2)

    def placed(capsules):
        return [Capsule(to_gripper(section, c.a)[0], to_gripper(section, c.b)[0], c.radius) for c in capsules]

    crown = ring_capsules(walls, CROWN_CHORDS, levels=CROWN_LEVELS) + ring_capsules(top, CROWN_CHORDS, bands=2)
    return {PREFIX + "crown": placed(crown), PREFIX + "brim": placed(ring_capsules(brim, BRIM_CHORDS, BRIM_RINGS))}
