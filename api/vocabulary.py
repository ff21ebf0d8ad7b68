"""api's copy of the words in pgtcore/vocabulary.py that a reader of the data needs without
the model: api imports nothing of the project, so it cannot import them; a test
(tests/physics/test_vocabulary.py) holds this copy equal to pgtcore's. The motion and reason
names are not copied: the store writes its code tables (`motion_codes`, `reason_codes`) into
its attrs and `api.views` reads them from there."""

from __future__ import annotations

STATE_COORDS = ("x_s", "v_s", "x_r", "v_r")  # the 4N state: x_s1..x_sN, v_s1..v_sN, x_r1..x_rN, v_r1..v_rN
RESERVED_LABELS = {-4: "transient chaotic set", -3: "undetermined", -2: "unbounded", -1: "not computed"}  # pgtcore's LABEL_NAMES

__all__ = ["RESERVED_LABELS", "STATE_COORDS"]
