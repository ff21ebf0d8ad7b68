"""Imports point one way: service -> api, worker; worker -> pgtcore, api; pgtcore and api
import nothing of the project. `paper/` (the reproduction, a research artefact of the checkout,
not installed) may use all of them, and nothing installed imports it."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {"pgtcore", "worker", "service", "api", "paper"}
ALLOWED = {"pgtcore": set(), "api": set(), "worker": {"pgtcore", "api"}, "service": {"api", "worker"},
           "paper": {"pgtcore", "api", "worker", "service"}}


def imported_packages(path: Path) -> set[str]:
    found = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            found |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            found.add(node.module.split(".")[0])
    return found & PACKAGES


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_dependency_direction(package):
    for path in (ROOT / package).rglob("*.py"):
        wrong = imported_packages(path) - ALLOWED[package] - {package}
        assert not wrong, f"{path.relative_to(ROOT)} imports {wrong}"


def test_the_installed_packages_are_the_layers():
    """What pip installs is the four layers; the reproduction stays in the checkout."""
    import tomllib

    found = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"]["find"]
    assert {name.rstrip("*") for name in found["include"]} == PACKAGES - {"paper"}


def test_the_readme_layout_table_names_every_package():
    readme = (ROOT / "README.md").read_text()
    table = readme.split("## Layout", 1)[1].split("\n## ", 1)[0]
    rows = {line.split("|")[1].strip(" `/"): line.split("|")[3] for line in table.splitlines()
            if line.startswith("| `")}
    for package in PACKAGES:
        assert package in rows, f"README's layout table has no row for {package}/"
        said = {word.strip(" ,") for word in rows[package].split()} & PACKAGES
        assert said == ALLOWED[package], f"README says {package}/ imports {said}, the rule {ALLOWED[package]}"


def test_every_test_moved_to_test_slow_exists():
    """tests/conftest.py names the drills that `make test` leaves to `make test-slow`: a
    misspelt name would quietly keep a 3-minute drill in the fast loop."""
    import conftest

    for node in conftest.SLOW:
        path, name = node.split("::")
        source = (ROOT / path).read_text()
        assert f"def {name.split('[')[0]}(" in source, node
