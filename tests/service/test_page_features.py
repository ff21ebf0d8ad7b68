"""The page's panels for what a spec adds (issue 29, item 3), in a real headless Chromium:
an orbit continuation with two-parameter curves and physical units, a compare pair, the
fates of chaotic transients, and the trajectory view over 64 periods. Every new panel's
image loads (naturalWidth > 0; its URL answers 200) and is screenshot to PGT_SCREENSHOTS
(default: the service's data folder)."""

from __future__ import annotations

import copy
import os
from pathlib import Path

import httpx
import pytest

from api.client import Client
from browser import CHROMIUM, DRIVER
from procs import Service, wait_for

pytestmark = pytest.mark.slow  # a service, four small studies and a browser: ~2 min here

OC_PHYSICAL = {  # tests/study/test_orbit_continuation.py's spec, with physical scales
    "name": "page: continuation, physical",
    "model": "harmonic-frictionless-phase-0",
    "params": {"omega": 2.7},
    "scan": {"name": "eps", "values": [0.02, 0.025, 0.03, 0.035]},
    "grid": {"x": {"coord": "x_s", "start": 1.0, "stop": 1.1, "num": 2},
             "y": {"coord": "v_s", "start": -0.05, "stop": 0.05, "num": 2}},
    "store": {"chunk_scan": 2, "chunk_x": 2, "chunk_y": 2},
    "physical": {"D0_um": 10.0, "omega_n_hz": 1000.0},
    "orbit_continuation": {"starts": [{"at": 0.02, "period": 1}], "ds": 0.002, "ds_max": 0.01, "max_points": 40,
                           "curves": [{"kind": "period-doubling", "second": "F", "start": 0.17, "stop": 0.19,
                                       "max_points": 4, "max_curves": 1}]},
}
FATES = {  # tests/study/test_transient_views.py's Sect. 4.2 spec: cells wander before capture
    "name": "page: fates A",
    "params": {"eps1": 0.14, "eps2": 0.14, "F1": 0.1, "F2": 0.1},
    "scan": {"name": "omega", "values": [4.4, 4.08]},
    "grid": {"x": {"coord": "x_s", "num": 5}, "y": {"coord": "v_s", "num": 4}},
    "integration": {"transient_budget": 3000},
    "store": {"chunk_scan": 1, "chunk_x": 5, "chunk_y": 4},
}
OTHER = {**copy.deepcopy(FATES), "name": "page: fates B", "params": {**FATES["params"], "eps1": 0.16}}


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    if not CHROMIUM or not DRIVER:
        pytest.skip("no chromium/chromedriver binary (apt-get install chromium chromium-driver)")
    svc = Service(tmp_path_factory.mktemp("page-features")).start()
    yield svc
    svc.stop()


@pytest.fixture(scope="module")
def studies(service):
    client = Client(service.url)
    ids = {name: client.submit(spec, key=f"page-{name}")
           for name, spec in (("oc", OC_PHYSICAL), ("a", FATES), ("b", OTHER))}
    for sid in ids.values():
        assert client.wait(sid, timeout=300, progress=False)["state"] == "done"
    return ids


@pytest.fixture(scope="module")
def shots(service) -> Path:
    where = Path(os.environ.get("PGT_SCREENSHOTS") or service.data)
    where.mkdir(parents=True, exist_ok=True)
    return where


def open_study(browser, service, sid: str, suffix: str = "") -> None:
    browser.get("about:blank")  # a whole load: a hash change alone would find the last study's panels
    browser.get(f"{service.url}/#/studies/{sid}{suffix}")
    wait_for(lambda: sid in browser.find_element("id", "study-title").text, 60, "the study's page")
    wait_for(lambda: "done" in browser.find_element("id", "study-status").text, 120, "study done")
    wait_for(lambda: browser.execute_script("return document.getElementById('features').dataset.ready") == "1",
             120, "feature panels")


def loaded(browser, service, img_id: str, timeout: float = 120) -> str:
    """Waits for an image of the page; checks it decoded and that its URL answers 200 with a
    PNG; gives the URL the page asked for (units included)."""
    from selenium.webdriver.common.by import By

    img = browser.find_element(By.ID, img_id)
    wait_for(lambda: img.get_attribute("data-loaded") == "1", timeout, img_id)
    assert browser.execute_script(f"return document.getElementById('{img_id}').naturalWidth") > 0
    url = browser.execute_script(f"return document.getElementById('{img_id}').dataset.url")
    asked = browser.execute_script("return pgtFeatures.options(arguments[0])", url)
    r = httpx.get(service.url + asked, timeout=120)
    assert r.status_code == 200 and r.content.startswith(b"\x89PNG"), (asked, r.status_code, r.text[:200])
    return asked


def shot(browser, element_id: str, path: Path) -> None:
    from selenium.webdriver.common.by import By

    el = browser.find_element(By.ID, element_id)
    browser.execute_script("arguments[0].scrollIntoView()", el)
    el.screenshot(str(path))


def test_continuation_units_and_the_long_trajectory(browser, service, studies, shots):
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import Select

    sid = studies["oc"]
    status = httpx.get(f"{service.url}/studies/{sid}").json()
    assert set(status["features"]) == {"orbit_continuation", "physical"}
    open_study(browser, service, sid)
    loaded(browser, service, "oc-branches")
    loaded(browser, service, "oc-curves")
    kinds = browser.find_element(By.CSS_SELECTOR, "table.oc-bifurcations").text
    assert "period-doubling" in kinds
    assert "P2" in browser.find_element(By.CSS_SELECTOR, "table.oc-branches-table").text
    shot(browser, "f-continuation", shots / "features-continuation.png")
    # units: physical by default (the spec has the scales), dimensionless when chosen
    units = Select(browser.find_element(By.ID, "units"))
    assert units.first_selected_option.get_attribute("value") == "physical"
    wait_for(lambda: browser.find_element(By.ID, "fractions").get_attribute("data-loaded") == "1", 120, "fractions")
    shot(browser, "fractions", shots / "features-fractions-physical.png")
    units.select_by_value("dimensionless")
    assert "units=dimensionless" in loaded(browser, service, "fractions")
    assert "units=dimensionless" in loaded(browser, service, "oc-branches")
    shot(browser, "fractions", shots / "features-fractions-dimensionless.png")
    units.select_by_value("physical")
    assert "units=physical" in loaded(browser, service, "oc-branches")
    # the trajectory of a cell: 64 periods, a 2 x 2 figure shown large
    canvas = browser.find_element(By.ID, "basin")
    browser.execute_script("arguments[0].scrollIntoView()", canvas)
    ActionChains(browser).move_to_element_with_offset(canvas, 20, 20).click().perform()
    asked = loaded(browser, service, "trajectory")
    assert "periods=64" in asked
    assert browser.execute_script("return document.getElementById('trajectory').naturalWidth") >= 1200
    assert browser.execute_script("return document.getElementById('trajectory').clientWidth") >= 700
    shot(browser, "traj-figure", shots / "features-trajectory.png")
    body = httpx.get(service.url + asked.replace("&format=png", ""), timeout=120).json()
    f = body["spectrum"]["frequency"]
    assert abs((f[1] - f[0]) - 1 / 64) < 1e-12  # the resolution the figure states: f_mesh / 64


def test_compare_pair_and_fates(browser, service, studies, shots):
    from selenium.webdriver.common.by import By

    a, b = studies["a"], studies["b"]
    open_study(browser, service, a, f"/compare/{b}")
    assert browser.find_elements(By.ID, "units") == []  # no physical section: no units control
    assert browser.find_elements(By.ID, "f-continuation") == []
    for img in ("cmp-fractions", "cmp-bifurcation", "cmp-basin"):
        loaded(browser, service, img)
    shot(browser, "f-compare", shots / "features-compare.png")
    fates = httpx.get(f"{service.url}/studies/{a}/fates", timeout=60).json()
    assert fates["sets"], "the Sect. 4.2 study has chaotic sets past the horizon"
    table = wait_for(lambda: browser.find_elements(By.CSS_SELECTOR, "table.fates-table"), 60, "fates table")
    assert len(table[0].find_elements(By.CSS_SELECTOR, "tbody tr")) == len(fates["sets"])
    browser.find_element(By.ID, "fates-at-go").click()
    wait_for(lambda: browser.find_elements(By.CSS_SELECTOR, "#fates-at-out tbody tr"), 60, "fractions at a time")
    loaded(browser, service, "survival")
    shot(browser, "f-fates", shots / "features-fates.png")
    browser.save_screenshot(str(shots / "features-page.png"))
