"""The study floor's error: a spec structurally valid but wrong for the model."""

from __future__ import annotations

from pgtcore.errors import FieldError


class SpecError(FieldError):
    """A study spec that is structurally valid but wrong for the model; `field` is its path
    in the spec, `errors` every (field, message) found (the first is `field`'s)."""

    location = ("body", "spec")
