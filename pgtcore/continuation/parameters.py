"""The continued parameter: the Params fields it may set and the aliases that set a pair alike."""

from __future__ import annotations

from typing import Sequence

from ..errors import FieldError
from ..params import _DYNAMIC_FIELDS

CONTINUABLE = tuple(sorted(_DYNAMIC_FIELDS))  # fields that leave the mesh tables alone
ALIASES = {"eps": ("eps1", "eps2"), "F": ("F1", "F2"), "zeta": ("zeta_s", "zeta_r"), "D": ("D1", "D2"),
           "mu": ("mu_s", "mu_r")}


def targets_of(parameter: str | Sequence[str]) -> tuple[str, ...]:
    """The Params fields a continuation parameter sets (an alias sets its pair alike)."""
    names = ALIASES.get(parameter, (parameter,)) if isinstance(parameter, str) else tuple(parameter)
    for name in names:
        if name not in CONTINUABLE:
            raise FieldError("parameter", f"{name!r} cannot be continued; one of {', '.join(CONTINUABLE)} or an "
                             f"alias ({', '.join(ALIASES)})")
    if not names:
        raise FieldError("parameter", "no parameter given")
    return tuple(names)
