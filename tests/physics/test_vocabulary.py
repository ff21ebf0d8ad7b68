"""One vocabulary (pgtcore/vocabulary.py): the kernel's constants, api's copy and the code
tables in stores already written agree with it, nothing else declares it, and nothing else
spells its names (the page takes them from the service's answers)."""

from __future__ import annotations

import ast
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


# Every spelling of a motion, a reserved label or a response, and the old ones that must not
# come back: the stores' machine names (`quasiperiodic`) belong in the stored code tables only
NAMES = ({*V.MOTION_NAMES.values(), *V.LABEL_NAMES.values(), *V.RESPONSE_NAMES.values(),
          *V.stored_codes(V.Motion).values()}
         | {"period-", "chaotic transient", "not converged (undetermined)", "undetermined (not converged)"})
# the layers that answer, draw and show; paper/ and bench/ are left out: their tables quote
# the paper's claims and a benchmark's own summary fields
SPEAKERS = ("pgtcore", "worker", "service", "api", "figures")
OWN_COPIES = {"pgtcore/vocabulary.py", "api/vocabulary.py"}


def python_names(source: str) -> list[tuple[int, str]]:
    """String literals of a module that are a vocabulary name: not docstrings, not a dict's
    keys or a subscript (a field named "periodic" is a field, not a class's name)."""
    tree = ast.parse(source)
    skip: set[int] = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and node.body:
            first = node.body[0]
            if isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant):
                skip.add(id(first.value))
        if isinstance(node, ast.Dict):
            skip |= {id(k) for k in node.keys if k is not None}
        if isinstance(node, ast.Subscript):
            skip.add(id(node.slice))
    return sorted((node.lineno, node.value) for node in ast.walk(tree)
                  if isinstance(node, ast.Constant) and isinstance(node.value, str) and id(node) not in skip
                  and node.value.strip() in NAMES)


def js_names(source: str) -> list[tuple[int, str]]:
    """String literals of a script ("..", '..', and the text between a template's ${})
    that are a vocabulary name."""
    pieces = [(m.start(), m.group(1) if m.group(1) is not None else m.group(2))
              for m in re.finditer(r'"([^"\\\n]*)"|\'([^\'\\\n]*)\'', source)]
    for m in re.finditer(r"`([^`]*)`", source):
        pieces += [(m.start(), piece) for piece in re.split(r"\$\{[^}]*\}", m.group(1))]
    return [(source[:at].count("\n") + 1, text) for at, text in pieces if text.strip() in NAMES]


def test_the_scan_finds_a_name_spelled_out():
    """The scan below can fail: each way a name was spelled before is found."""
    assert python_names('x = "quasiperiodic"\ny = f"period-{n}"\nz = {"a": "chaotic transient"}\n') == [
        (1, "quasiperiodic"), (2, "period-"), (3, "chaotic transient")]
    assert python_names('"""chaotic"""\nd = {"periodic": 1}\nv = p["chaotic"]\n') == []
    js = 'const n = ["undetermined", "periodic"][m];\nif (t.motion === "quasiperiodic") {}\nq = `${a}quasi-periodic${b}`;'
    assert js_names(js) == [(1, "undetermined"), (1, "periodic"), (2, "quasiperiodic"), (3, "quasi-periodic")]


def test_nothing_else_spells_the_names():
    """No module but the vocabulary (and api's tested copy) spells a motion's, a reserved
    label's or a response's name: they take it from there, the page from the service."""
    found = []
    for package in SPEAKERS:
        for path in sorted((ROOT / package).rglob("*.py")) + sorted((ROOT / package).rglob("*.js")):
            rel = path.relative_to(ROOT).as_posix()
            if rel in OWN_COPIES or ".venv" in rel:
                continue
            scan = js_names if path.suffix == ".js" else python_names
            found += [f"{rel}:{line}: {name!r}" for line, name in scan(path.read_text())]
    assert not found, "names spelled outside pgtcore/vocabulary.py:\n" + "\n".join(found)


def test_response_codes_and_their_names():
    assert V.RESPONSE_NAMES[V.QUASIPERIODIC_RESPONSE] == V.MOTION_NAMES[V.Motion.QUASIPERIODIC] == "quasi-periodic"
    assert V.RESPONSE_NAMES[V.CHAOTIC_RESPONSE] == "chaotic" and V.CHAOTIC_RESPONSE == -5
    assert V.QUASIPERIODIC_RESPONSE == -4
    for label in (V.NOT_COMPUTED_LABEL, V.UNBOUNDED_LABEL, V.UNDETERMINED_LABEL):
        assert V.RESPONSE_NAMES[label] == V.LABEL_NAMES[label]
    assert V.name_of_response(3) == "P3" and V.name_of_response(-6) == "transient chaotic set"
    for code in [*V.RESPONSE_NAMES, 1, 12]:
        assert V.response_of_name(V.name_of_response(code)) == code
    assert V.response_of_name("P0") is None and V.response_of_name("unlabelled") is None
    assert V.response_code(V.Motion.PERIODIC, 4) == 4 and V.response_code(V.Motion.CHAOTIC, 0) == -5
    ranked = sorted([-6, -1, -2, -3, -5, -4, 7, 1], key=V.response_rank)
    assert [V.name_of_response(c) for c in ranked] == ["P1", "P7", "quasi-periodic", "chaotic", "undetermined",
                                                       "unbounded", "not computed", "transient chaotic set"]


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
