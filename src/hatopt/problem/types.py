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

Number = Annotated[float, StrictValue(), Field(allow_inf_nan=False)]
Positive = Annotated[float, StrictValue(), Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, StrictValue(), Field(ge=0, allow_inf_nan=False)]
Fraction = Annotated[float, StrictValue(), Field(ge=0, le=1, allow_inf_nan=False)]
Finite = Number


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
