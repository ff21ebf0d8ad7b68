"""Imports point one way, between packages, between the floors of worker/, and between files.

Packages: service -> api, worker, figures; worker -> pgtcore, api; figures -> pgtcore (its
vocabulary; the figures are drawn from plain arrays and dicts, not from stores); pgtcore and
api import nothing of the project. `paper/` (the reproduction, a research artefact of the checkout, not installed)
may use all of them, and nothing installed imports it.

Floors of worker/: `study/` (a spec made a Study: the initial-value layout, units, cost; no
I/O, no Dask) and `attractors/` (labelling, matching, events on pgtcore alone) at the bottom,
`store/` (the Zarr store) above them, and on top `run/` (the campaign on a Dask cluster) and
`queries/` (reads a store), neither of which imports the other.

Files: no import circle among the project's modules, counting the imports inside functions
as well as those at module level (an import under `if TYPE_CHECKING:` runs never and is not
counted)."""

import ast
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = {"pgtcore", "worker", "service", "api", "figures", "paper"}
ALLOWED = {"pgtcore": set(), "api": set(), "worker": {"pgtcore", "api"}, "figures": {"pgtcore"},
           "service": {"api", "worker", "figures"}, "paper": {"pgtcore", "api", "worker", "service", "figures"}}
# worker's rooms and their floors: a room imports rooms of lower floors only
FLOORS = {"worker.study": 0, "worker.attractors": 0, "worker.store": 1, "worker.run": 2, "worker.queries": 2}


def modules() -> dict[str, Path]:
    """Every module of the project's packages by its dotted name (a package by its own)."""
    out = {}
    for package in sorted(PACKAGES):
        for path in sorted((ROOT / package).rglob("*.py")):
            parts = list(path.relative_to(ROOT).with_suffix("").parts)
            out[".".join(parts[:-1] if parts[-1] == "__init__" else parts)] = path
    return out


class _Imports(ast.NodeVisitor):
    """The project's modules one file imports, at module level or inside functions: `from a
    import b` names the module a.b where there is one, else a (a package's name)."""

    def __init__(self, name: str, is_package: bool, known: dict[str, Path]) -> None:
        self.name, self.is_package, self.known = name, is_package, known
        self.found: set[str] = set()

    def visit_If(self, node: ast.If) -> None:
        test = node.test
        if (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
                isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING"):
            for child in node.orelse:
                self.visit(child)
        else:
            self.generic_visit(node)

    def _add(self, name: str) -> None:
        while name and name not in self.known:
            name = name.rpartition(".")[0]
        if name and name != self.name:
            self.found.add(name)

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(alias.name)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level:
            base = self.name.split(".") if self.is_package else self.name.split(".")[:-1]
            base = base[:len(base) - (node.level - 1)]
            prefix = ".".join(base + ([node.module] if node.module else []))
        else:
            prefix = node.module or ""
        for alias in node.names:
            full = f"{prefix}.{alias.name}"
            self._add(full if full in self.known else prefix)


def import_graph() -> dict[str, set[str]]:
    known = modules()
    graph = {}
    for name, path in known.items():
        visitor = _Imports(name, path.name == "__init__.py", known)
        visitor.visit(ast.parse(path.read_text()))
        graph[name] = visitor.found
    return graph


def circles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def room(module: str) -> str | None:
    return next((r for r in FLOORS if module == r or module.startswith(r + ".")), None)


@pytest.mark.parametrize("package", sorted(PACKAGES))
def test_dependency_direction(package):
    for name, imported in import_graph().items():
        if name.split(".")[0] == package:
            wrong = {m.split(".")[0] for m in imported} - ALLOWED[package] - {package}
            assert not wrong, f"{name} imports {wrong}"


def test_no_import_circle_among_the_projects_files():
    assert circles(import_graph()) == []


def test_the_circle_finder_finds_a_circle():
    assert circles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


def test_every_module_of_worker_is_in_a_room():
    stray = [name for name in modules() if name.startswith("worker.") and room(name) is None]
    assert not stray, f"modules of worker/ outside its rooms {sorted(FLOORS)}: {stray}"


def test_the_floors_of_worker_point_one_way():
    for name, imported in import_graph().items():
        here = room(name)
        if here is None:
            continue
        for target in imported:
            there = room(target)
            if there is None or there == here:
                continue
            assert FLOORS[there] < FLOORS[here], f"{name} ({here}, floor {FLOORS[here]}) imports {target} " \
                                                 f"({there}, floor {FLOORS[there]})"


def test_the_installed_packages_are_the_layers():
    """What pip installs is the five layers; the reproduction stays in the checkout."""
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
