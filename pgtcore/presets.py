"""Named model variants for what the paper leaves open (docs/model.md, "Model presets").

A preset is a set of Params fields; a study spec selects one with `model:` and may still
override any field in `params:`. `table1` is the project's reading of the paper; the others
change one choice each (or, for `harmonic-frictionless-phase-0`, the combination that
follows Fig. 10's A -> D sequence most closely), so that a disagreement with the paper can be
traced to the choice that moves it (docs/reproduction.md, sensitivity table).
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass
from typing import Any

from .params import ParameterError


@dataclass(frozen=True)
class Preset:
    name: str
    description: str
    fields: dict[str, Any]


_PRESETS = (
    Preset("table1", "Table 1 with the project's readings: analytic stiffness (Eqs. 26-36) with the internal ring "
           "tooth's own geometry, ring mesh phase from the involute construction, temperature effect and friction "
           "on", {}),
    Preset("paper-literal-stiffness", "Eq. (26) read literally, K_r(t) = K_s(t): the planet-ring mesh has the "
           "sun-planet stiffness as the same function of time", {"ring_mesh_stiffness": "sun"}),
    Preset("external-ring-tooth", "the ring tooth as the external tooth of equal tooth count rooted at the base "
           "circle (the project's model before the internal tooth model)", {"ring_tooth": "external-equivalent"}),
    Preset("ring-phase-0", "analytic stiffness with the ring mesh in phase with the sun mesh (ring_mesh_phase 0)",
           {"ring_mesh_phase": 0.0}),
    Preset("no-temperature", "analytic stiffness without the temperature stiffness (Eqs. 32-36 off)",
           {"temperature_effect": False}),
    Preset("no-friction", "frictionless meshes (mu_s = mu_r = 0: all engagement functions h = 1)",
           {"mu_s": 0.0, "mu_r": 0.0}),
    Preset("rectangular", "square-wave stiffness, double/single ratio 1.5, ring mean = sun mean",
           {"stiffness": "rectangular"}),
    Preset("harmonic", "harmonic stiffness 1 + 0.2 cos(w t), ring at the derived phase", {"stiffness": "harmonic"}),
    Preset("harmonic-frictionless-phase-0", "harmonic stiffness, no friction, ring mesh in phase",
           {"stiffness": "harmonic", "mu_s": 0.0, "mu_r": 0.0, "ring_mesh_phase": 0.0}),
)
PRESETS: dict[str, Preset] = {p.name: p for p in _PRESETS}
DEFAULT_PRESET = "table1"


def preset_fields(name: str) -> dict[str, Any]:
    """The Params fields of preset `name` (ParameterError on the field `model` otherwise)."""
    try:
        return dict(PRESETS[name].fields)
    except KeyError:
        close = difflib.get_close_matches(name, list(PRESETS), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise ParameterError("model", f"unknown model preset {name!r}{hint}; known: {', '.join(PRESETS)}") from None
