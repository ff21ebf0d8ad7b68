"""One FieldError: parameter, spec, grid and integration errors carry their field and
message as attributes (nobody parses "field: message" back), survive pickling across
processes, and stay ValueErrors for code that catches those."""

from __future__ import annotations

import pickle

import numpy as np
import pytest

import pgtcore
from pgtcore import FieldError
from worker.queries import OutOfGrid, nearest_index
from worker.study import SpecError, Study


def test_every_field_error_is_one():
    with pytest.raises(FieldError) as err:
        pgtcore.Params(omega=-1.0)
    assert isinstance(err.value, pgtcore.ParameterError) and err.value.field == "omega"
    assert str(err.value) == f"omega: {err.value.message}"
    with pytest.raises(FieldError) as err:
        pgtcore.Integration(n_record=0)
    assert err.value.field == "n_record"
    with pytest.raises(FieldError) as err:
        pgtcore.check_states(pgtcore.Params(), np.zeros((2, 3)))
    assert err.value.field == "y0"
    with pytest.raises(OutOfGrid) as err:
        nearest_index(np.array([1.0, 2.0]), 5.0, "value")
    assert isinstance(err.value, FieldError) and isinstance(err.value, LookupError) and err.value.field == "value"


def test_a_spec_error_names_every_bad_field():
    spec = {"params": {"omega": -1.0, "eps1": -5.0, "F9": 1.0}, "scan": {"name": "F", "values": [0.1]},
            "grid": {"x": {"coord": "x_s", "num": 2}, "y": {"coord": "v_s", "num": 2}}}
    with pytest.raises(SpecError) as err:
        Study.from_spec(spec)
    fields = [f for f, _ in err.value.errors]
    assert fields[0] == err.value.field and "params.F9" in fields
    assert all(not m.startswith(f) for f, m in err.value.errors)  # messages without their field


@pytest.mark.parametrize("err", [pgtcore.ParameterError("omega", "must be > 0"), OutOfGrid("x", "off the grid"),
                                 SpecError("params.omega", "bad", [("model", "unknown")])])
def test_field_errors_cross_processes_whole(err):
    back = pickle.loads(pickle.dumps(err))
    assert type(back) is type(err) and back.errors == err.errors and str(back) == str(err)
