"""One vocabulary (pgtcore/vocabulary.py): the kernel's constants, api's copy, the page's
names and the code tables in stores already written agree with it, and nothing else declares it."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

import api.vocabulary
import pgtcore
from pgtcore import _kernel as K
from pgtcore import vocabulary as V

ROOT = next(p for p in Path(__file__).resolve().parents if (p / "pyproject.toml").exists())


def test_the_kernel_constants_are_the_vocabulary():
    for m in V.Motion:
        assert getattr(K, f"M_{m.name}") == m and type(getattr(K, f"M_{m.name}")) is int
    for r in V.Reason:
        assert getattr(K, f"R_{r.name}") == r and type(getattr(K, f"R_{r.name}")) is int
    assert pgtcore.Motion is V.Motion and pgtcore.Reason is V.Reason


def test_stores_already_written_stay_readable():
    """The names the store writes are those of every store so far (they are its format)."""
    assert V.stored_codes(V.Motion) == {"0": "undetermined", "1": "periodic", "2": "quasiperiodic", "3": "chaotic",
                                        "4": "unbounded"}
    assert V.stored_codes(V.Reason) == {"0": "none", "1": "contracting", "2": "inconclusive", "3": "unstable_only",
                                        "5": "early", "6": "transient", "7": "past_horizon"}
    assert V.stored_codes(V.Fate) == {"0": "predictable", "1": "followed", "2": "stopped"}


def test_api_keeps_an_equal_copy():
    assert api.vocabulary.STATE_COORDS == V.STATE_COORDS
    assert api.vocabulary.RESERVED_LABELS == V.LABEL_NAMES


def test_the_page_names_the_motions_as_the_vocabulary():
    js = (ROOT / "service" / "web" / "app.js").read_text()
    names = re.search(r'\["undetermined", [^\]]*\]', js)
    assert names, "app.js no longer lists the motion names"
    assert eval(names.group(0)) == [V.MOTION_NAMES[m] for m in sorted(V.Motion)]  # noqa: S307 -- a JS array literal


def test_attractor_names():
    assert V.attractor_name(V.Motion.PERIODIC, 3) == "P3"
    assert V.attractor_name(V.Motion.CHAOTIC, 0) == "chaotic"
    assert V.attractor_name(V.Motion.QUASIPERIODIC, 0) == "quasi-periodic"


def test_state_layout_and_constraint():
    n = 3
    assert V.state_names(n)[:4] == ["x_s1", "x_s2", "x_s3", "v_s1"] and len(V.state_names(n)) == 4 * n
    assert [V.state_index(name, n) for name in V.state_names(n)] == list(range(4 * n))
    p = pgtcore.Params()
    good = pgtcore.initial_states(p, x_s=np.linspace(-1, 1, 4), v_s=np.zeros(4))
    assert V.constraint_violation(good, p.n_planets).size == 0
    bad = good.copy()
    bad[2, 0] += 1e-3
    assert V.constraint_violation(bad, p.n_planets).tolist() == [2]
    with pytest.raises(ValueError, match="cell 2 violates the kinematic constraint"):
        pgtcore.check_states(p, bad)


def test_nothing_else_declares_the_vocabulary():
    declared = re.compile(r"^(STATE_INDEX|[A-Z_]*_LABEL|MOTION_(?:UNDETERMINED|PERIODIC|QUASIPERIODIC|CHAOTIC|UNBOUNDED))\s*=|^\s*\{0: \"undetermined\"", re.M)
    for package in ("pgtcore", "worker", "service", "api", "paper", "bench"):
        for path in (ROOT / package).rglob("*.py"):
            if path.name == "vocabulary.py":
                continue
            hits = declared.findall(path.read_text())
            assert not hits, f"{path.relative_to(ROOT)} declares {hits}"
