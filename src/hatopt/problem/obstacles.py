"""Obstacles of a problem file's ``scene:`` section: shapes in the arm's plane and the clearance to keep.

The shapes are read here and nowhere else; ``checks.geometry`` turns them into the optimiser's
smooth clearance constraints and into coal shapes for the verification.
"""

from __future__ import annotations

import re
from typing import Annotated, Literal

from pydantic import Field, field_validator

from hatopt.problem.types import NonNegative, Number, Positive, Strict

_Point = tuple[Number, Number]
_NAME = re.compile(r"^[A-Za-z0-9_.-]+$")


class Circle(Strict):
    """A disc in the world xy-plane (e.g. the head)."""

    type: Literal["circle"] = "circle"
    center_m: _Point
    radius_m: Positive


class Box(Strict):
    """A rectangle ``size_m = (width along x, height along y)`` turned by ``angle_deg`` about z."""

    type: Literal["box"] = "box"
    center_m: _Point
    size_m: tuple[Positive, Positive]
    angle_deg: Number = 0.0


class Capsule(Strict):
    """All points within ``radius_m`` of the segment from ``a_m`` to ``b_m``."""

    type: Literal["capsule"] = "capsule"
    a_m: _Point
    b_m: _Point
    radius_m: Positive


Shape = Annotated[Circle | Box | Capsule, Field(discriminator="type")]


class Scene(Strict):
    """Fixed obstacles and the clearance the robot and hat must keep from them."""

    obstacles: dict[str, Shape] = Field(default_factory=dict)  # e.g. {"head": circle, "torso": box}
    margin_m: NonNegative = 0.02  # required clearance between any moving body and any obstacle
    link_radius_m: Positive = 0.025  # links are capsules of this radius
    brim_thickness_m: Positive | None = None  # older files: the brim's thickness (now hat.brim.thickness_m; 1 cm)

    @field_validator("obstacles")
    @classmethod
    def _names(cls, value):
        for name in value:
            if not _NAME.match(name):
                raise ValueError(f"obstacle name {name!r}: use letters, digits, '_', '-' or '.' only")
        return value
