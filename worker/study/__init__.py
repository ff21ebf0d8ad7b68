"""The study floor of worker/: a spec made a `Study` (its parameters at every scan value, its
block layout, its cost), the layout of its initial values (`initial_values`, with the
deterministic draws of `sampling`) and physical units (`units`). Pure: no I/O, no Dask; it
imports pgtcore and api only, and every floor above imports it."""

from pgtcore.errors import FieldError

from .errors import SpecError
from .study import MAX_STEPS_PER_PERIOD, Study, parameter_table, register_section_check

__all__ = ["MAX_STEPS_PER_PERIOD", "FieldError", "SpecError", "Study", "parameter_table", "register_section_check"]
