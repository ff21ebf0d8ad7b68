"""What every section of the spec shares: strict models, the magnitude bound, and errors
reported at the field they are about."""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import BaseModel, ConfigDict, ValidationError
from pydantic_core import InitErrorDetails, PydanticCustomError

from ..vocabulary import STATE_COORDS

# No model input is anywhere near this; beyond it floats overflow in the kernel's tables
# long before they mean anything (per-parameter ranges are pgtcore's, checked by the worker).
MAX_MAGNITUDE = 1e6


def _bounded(v: float, what: str = "value") -> float:
    if abs(v) > MAX_MAGNITUDE:
        raise ValueError(f"{what} {v:g} is out of range (|x| <= {MAX_MAGNITUDE:g})")
    return v


class _At(ValueError):
    """Inside a model validator: `field` of the model is wrong, `message` says how. The
    validator turns it into pydantic's error at that field (`field_error`). api imports
    nothing of the project, so this is not pgtcore's FieldError; it never leaves api."""

    def __init__(self, field: str, message: str) -> None:
        super().__init__(f"{field}: {message}")
        self.field, self.message = field, message


def _bounded_at(field: str, v: float, what: str) -> float:
    """`_bounded` for a value of `field` (`what` names it within the field)."""
    try:
        return _bounded(v, what)
    except ValueError as err:
        raise _At(field, str(err)) from None


def field_error(title: str, loc: tuple, message: str, value: Any = None) -> ValidationError:
    """A validation error at `loc` inside the model being validated (a model validator's own
    errors are otherwise reported at the model, not at the field they are about)."""
    return ValidationError.from_exception_data(title, [InitErrorDetails(
        type=PydanticCustomError("value_error", "{message}", {"message": message}), loc=loc, input=value)])


class _Strict(BaseModel):
    # strict: no bool for a number, no "4.4" for a float, no 60.0 for a count;
    # allow_inf_nan=False: NaN and Infinity are rejected where they come in, with the field
    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)


def _bounded_or_field(title: str, name: str, value: float) -> None:
    if not np.isfinite(value) or abs(value) > MAX_MAGNITUDE:
        raise field_error(title, (name,), f"{value!r} is not a finite number with |x| <= {MAX_MAGNITUDE:g}", value)


def _is_state_coord(name: str) -> bool:
    prefix, digits = name[:3], name[3:]
    return prefix in STATE_COORDS and digits.isdigit() and int(digits) >= 1
