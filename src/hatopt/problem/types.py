"""Building blocks of hatopt's typed configuration, shared by every schema section.

Numbers must be YAML numbers (``StrictValue``: no strings, no booleans), every section
refuses unknown keys (:class:`Strict`), and a per-joint value is one number for all joints
or a list with one per joint (:func:`PerJoint`).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, BeforeValidator, ConfigDict, Discriminator, Field, Tag
from pydantic import Strict as StrictValue

MAX_INTERVALS = 5000  # beyond this the NLP would not fit the 2-core machines this runs on
MAX_LINKS = 12  # the planar arms hatopt builds; more is a typo, not a robot

# Physically meaningful ranges (beyond them a value is a typo or a unit slip, and the model's
# arithmetic overflows): lengths of an arm or a hat up to 100 m, masses up to 10 t, inertias up to
# 1e4 kg m^2, gravity up to 1000 m/s^2 along each axis.
MAX_LENGTH_M = 100.0
MAX_MASS_KG = 1e4
MAX_INERTIA_KG_M2 = 1e4
MAX_GRAVITY_M_S2 = 1000.0

Number = Annotated[float, StrictValue(), Field(allow_inf_nan=False)]
Positive = Annotated[float, StrictValue(), Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, StrictValue(), Field(ge=0, allow_inf_nan=False)]
Fraction = Annotated[float, StrictValue(), Field(ge=0, le=1, allow_inf_nan=False)]
Finite = Number
Length = Annotated[float, StrictValue(), Field(gt=0, le=MAX_LENGTH_M, allow_inf_nan=False)]
Offset = Annotated[float, StrictValue(), Field(ge=-MAX_LENGTH_M, le=MAX_LENGTH_M, allow_inf_nan=False)]
Mass = Annotated[float, StrictValue(), Field(gt=0, le=MAX_MASS_KG, allow_inf_nan=False)]
MassOrNone = Annotated[float, StrictValue(), Field(ge=0, le=MAX_MASS_KG, allow_inf_nan=False)]
Moment = Annotated[float, StrictValue(), Field(ge=0, le=MAX_INERTIA_KG_M2, allow_inf_nan=False)]
Gravity = Annotated[float, StrictValue(), Field(ge=-MAX_GRAVITY_M_S2, le=MAX_GRAVITY_M_S2, allow_inf_nan=False)]


def _number_or_list(value: Any) -> str | None:
    if isinstance(value, (list, tuple)):
        return "<list>"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return "<number>"
    return None  # neither: one clear "per_joint" error instead of one per union member


def PerJoint(item):  # noqa: N802 - a type factory, used like a type
    """One value for every joint, or a list with one value per joint (lengths checked by ``Problem``)."""
    return Annotated[
        Union[Annotated[item, Tag("<number>")], Annotated[list[item], Tag("<list>")]],
        Discriminator(_number_or_list, custom_error_type="per_joint",
                      custom_error_message="expected a number (for every joint) or a list with one per joint"),
    ]


def _ipopt_kind(value: Any) -> str | None:
    if isinstance(value, bool):
        return None
    if isinstance(value, int):
        return "<integer>"
    if isinstance(value, float):
        return "<number>"
    if isinstance(value, str):
        return "<string>"
    return None


IpoptValue = Annotated[
    Union[Annotated[Annotated[int, StrictValue()], Tag("<integer>")], Annotated[Number, Tag("<number>")],
          Annotated[Annotated[str, StrictValue()], Tag("<string>")]],
    Discriminator(_ipopt_kind, custom_error_type="ipopt_value",
                  custom_error_message="expected a number or a string (an Ipopt option value)"),
    BeforeValidator(lambda v: ("yes" if v else "no") if isinstance(v, bool) else v),
]


def _duration_kind(value: Any) -> str | None:
    if isinstance(value, str) and value == "free":
        return "<free>"
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return "<number>"
    return None


Duration = Annotated[
    Union[Annotated[Positive, Tag("<number>")], Annotated[Literal["free"], Tag("<free>")]],
    Discriminator(_duration_kind, custom_error_type="duration",
                  custom_error_message="expected a number of seconds or 'free'"),
]


class Strict(BaseModel):
    """Base for every section: unknown keys are errors, values are not coerced from strings."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)
