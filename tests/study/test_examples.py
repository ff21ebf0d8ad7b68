"""Every study spec in examples/ (the guide's and the paper's) loads with `api.spec.load_spec`,
becomes a Study and passes a default service's cost limits: an example a reader submits is
never refused. Which of them run in tests: orbit_continuation.yaml
(tests/study/test_orbit_continuation.py), basin_and_bifurcation.yaml and its notebook
(tests/service/test_client.py); first_study.yaml and two_parameter_map.yaml are 3,200 cells
each (their times: docs/performance.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from api.spec import load_spec
from service import limits
from service.settings import Settings
from worker.study import Study

ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = sorted((ROOT / "examples").rglob("*.yaml"))
# what an example needs of a service beyond its defaults, as docs/guide.md says it
# ("Reproducing the paper"): the full Fig. 14 scan reaches omega = 0.01, 7,283 steps a period
RAISED = {"paper/full/fig14_omega.yaml": {"max_steps_per_cell": 5e7, "max_total_steps": 4e12}}


def test_the_guides_examples_are_all_here() -> None:
    names = {p.name for p in EXAMPLES}
    assert {"first_study.yaml", "basin_and_bifurcation.yaml", "two_parameter_map.yaml",
            "orbit_continuation.yaml"} <= names
    assert (ROOT / "examples" / "basin_and_bifurcation.ipynb").is_file()


@pytest.mark.parametrize("path", EXAMPLES, ids=lambda p: str(p.relative_to(ROOT / "examples")))
def test_example_spec_loads_and_is_within_the_default_limits(path: Path, tmp_path: Path) -> None:
    spec = load_spec(path)
    study = Study.from_spec(spec)
    assert min(study.shape) > 0
    raised = RAISED.get(str(path.relative_to(ROOT / "examples")), {})
    limits.check(study, Settings(data_root=tmp_path, **raised))  # raises the service's 422 if over a limit


def test_the_guide_names_every_example() -> None:
    guide = (ROOT / "docs" / "guide.md").read_text()
    for path in EXAMPLES:
        if path.parent == ROOT / "examples":
            assert f"examples/{path.name}" in guide, path.name
