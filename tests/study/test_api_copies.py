"""api/ imports nothing of the project (the contract a client installs), so it keeps its own
copies of what pgtcore decides: the integration settings' defaults, choices and bounds, the
scan aliases and the kinds of two-parameter curve. Held equal to pgtcore's here."""

import dataclasses
import typing

import pytest

import pgtcore
from api import spec as api
from pgtcore import continuation
from pgtcore.errors import FieldError
from pgtcore.integration import DEFAULT_KERNEL, Integration

FIELDS = {f.name: f for f in dataclasses.fields(Integration)}
SPEC = api.IntegrationSpec.model_fields


def accepted(name: str, value) -> bool:
    # method "fixed" unless it is the one probed: the budget's rule (>= n_transient) is not a bound
    settings = {"method": "fixed", name: value} if name != "method" else {name: value}
    try:
        Integration(**settings)
    except FieldError:
        return False
    return True


def bounds(name: str) -> dict[str, float]:
    out = {}
    for meta in SPEC[name].metadata:
        for key in ("ge", "gt", "le", "lt"):
            if getattr(meta, key, None) is not None:
                out[key] = getattr(meta, key)
    return out


def test_every_setting_of_the_spec_is_one_of_pgtcore():
    assert set(SPEC) <= set(FIELDS), set(SPEC) - set(FIELDS)


@pytest.mark.parametrize("name", sorted(SPEC))
def test_the_defaults_are_pgtcores(name):
    default = SPEC[name].default
    if name == "kernel":  # unset: pgtcore's default, which PGT_KERNEL may change
        assert default is None and FIELDS[name].default == DEFAULT_KERNEL
    else:
        assert default == FIELDS[name].default, (name, default, FIELDS[name].default)


@pytest.mark.parametrize("name", sorted(n for n in SPEC if typing.get_origin(SPEC[n].annotation) is typing.Literal
                                        or n == "kernel"))
def test_the_choices_are_pgtcores(name):
    hints = typing.get_type_hints(Integration)
    spec_choices = {a for a in typing.get_args(SPEC[name].annotation) if a is not type(None)}
    if name == "kernel":  # Literal[...] | None
        spec_choices = {c for arg in typing.get_args(SPEC[name].annotation) for c in typing.get_args(arg)}
    assert spec_choices == set(typing.get_args(hints[name]))
    assert all(accepted(name, c) for c in spec_choices) and not accepted(name, "other")


@pytest.mark.parametrize("name", sorted(n for n in SPEC if bounds(n)))
def test_the_lower_bounds_are_pgtcores_and_every_allowed_value_is_valid_there(name):
    """The spec's lowest value is pgtcore's lowest (nothing pgtcore refuses passes the spec,
    nothing pgtcore takes is refused below); its upper bounds are pgtcore's where pgtcore has
    one, else limits of cost the service sets (pgtcore takes every value up to them)."""
    b = bounds(name)
    integer = SPEC[name].annotation is int
    if "ge" in b:
        assert accepted(name, b["ge"]) and not accepted(name, b["ge"] - 1 if integer else b["ge"] - 1e-9 * max(1, abs(b["ge"])))
    if "gt" in b:
        assert not accepted(name, b["gt"]) and accepted(name, b["gt"] + (1 if integer else 1e-12))
    if "le" in b:
        assert accepted(name, b["le"])
    if "lt" in b:
        assert accepted(name, b["lt"] - 1e-9)
    if name == "steps_per_period":  # the one upper bound pgtcore enforces itself
        assert not accepted(name, b["le"] + 1)
    if name == "verify_factor":
        assert not accepted(name, b["lt"])


def test_the_scan_aliases_are_pgtcores():
    assert api.SCAN_ALIASES == continuation.ALIASES
    fields = {f.name for f in dataclasses.fields(pgtcore.Params)}
    assert all(set(targets) <= fields for targets in api.SCAN_ALIASES.values())


def test_the_curve_kinds_are_pgtcores():
    assert api.CURVE_KINDS == continuation.CURVE_KINDS
