"""The documentation site (mkdocs.yml, `make docs`) builds offline with --strict: a broken
link, a missing page or an API reference that no longer resolves fails here, not in a
reader's browser."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]

# the `docs` extra; `make test` installs it (Makefile), so a skip means a hand-made environment
needs_mkdocs = pytest.mark.skipif(
    importlib.util.find_spec("mkdocs") is None or importlib.util.find_spec("mkdocstrings_handlers") is None,
    reason="mkdocs-material and mkdocstrings[python] are not installed (pip install -e '.[docs]')")


@pytest.fixture(scope="module")
def site(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("site")
    env = {**os.environ, "NO_MKDOCS_2_WARNING": "1"}
    done = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "--config-file",
                           str(ROOT / "mkdocs.yml"), "--site-dir", str(out)],
                          cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-4000:]
    return out


@needs_mkdocs
def test_site_builds_with_every_page(site: Path) -> None:
    for page in ("index.html", "guide/index.html", "model/index.html", "campaign/index.html",
                 "reproduction/index.html", "performance/index.html", "kernel/index.html",
                 "reference/client/index.html", "reference/spec/index.html",
                 "reference/queries/index.html", "reference/pgtcore/index.html"):
        assert (site / page).is_file(), page
    # the reproduction's figures are copied with it
    assert (site / "reproduction" / "fig14-bifurcation.png").is_file()


@needs_mkdocs
def test_api_reference_from_the_docstrings(site: Path) -> None:
    client = (site / "reference/client/index.html").read_text()
    assert 'id="api.client.Client.submit"' in client
    assert "returns its id" in client  # submit's docstring, rendered
    assert 'id="api.spec.StudySpec"' in (site / "reference/spec/index.html").read_text()
    assert 'id="worker.queries.basin"' in (site / "reference/queries/index.html").read_text()
    core = (site / "reference/pgtcore/index.html").read_text()
    for name in ("pgtcore.evaluate.evaluate", "pgtcore.Params", "pgtcore.Integration"):
        assert f'id="{name}"' in core, name


@needs_mkdocs
def test_site_reads_offline(site: Path) -> None:
    # no web fonts or scripts from elsewhere: the pages work from the file system alone
    for page in site.rglob("*.html"):
        text = page.read_text()
        assert "fonts.googleapis" not in text and "fonts.gstatic" not in text, page


def guide_table(heading: str) -> dict[str, str]:
    """The first column of the table under `heading` in docs/guide.md (name -> its row)."""
    text = (ROOT / "docs" / "guide.md").read_text()
    assert heading in text, f"docs/guide.md has no section {heading!r}"
    rows: dict[str, str] = {}
    body = False  # past the header row
    for line in text.split(heading, 1)[1].splitlines()[1:]:
        if line.startswith("#"):
            break
        body = body or line.startswith("| ---")
        if body and line.startswith("| `"):
            for name in line.split("|")[1].replace("`", "").split(","):
                rows[name.strip()] = line
    return rows


def test_operator_guide_names_every_setting() -> None:
    # the table is written by hand: a field added to Settings without a row fails here
    from service.settings import Settings

    table = guide_table("### Settings of the service")
    fields = {f"PGT_{name.upper()}" for name in Settings.model_fields}
    assert fields - table.keys() == set(), "settings missing from docs/guide.md"
    assert table.keys() - fields == set(), "rows in docs/guide.md for settings that do not exist"


def test_operator_guide_names_every_port_variable() -> None:
    from service import __main__ as main

    source = Path(main.__file__).read_text()
    others = guide_table("### Other variables")
    for name in ("PGT_HOST", "PGT_PORT", "PGT_STATUS_PORT"):
        assert f'"{name}"' in source and name in others, name


def test_the_fetch_table_names_every_result_pgt_fetches() -> None:
    from service.cli.remote import FETCHABLE, ON_SLICE

    table = guide_table("### Every result with `pgt fetch`")
    assert set(FETCHABLE) == table.keys()
    # a map's slice or point: the row of every result that takes --value2 says so, no other does
    assert {name for name, row in table.items() if "--value2" in row} == set(ON_SLICE)
