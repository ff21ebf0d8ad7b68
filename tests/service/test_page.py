"""The browser page in a real headless Chromium (Debian's chromium + chromedriver, driven by
selenium): load `/`, submit a small study through the form, wait for it, see the basin map
drawn and a trajectory after a click on a cell. Screenshots go to the test's data folder."""

from __future__ import annotations

import time

import pytest
from procs import Service, wait_for

from browser import CHROMIUM, DRIVER
from pgtcore.vocabulary import MOTION_NAMES, Motion, attractor_name

# the names the page may show for a class: the vocabulary's, as the service sends them
NAMES = {*MOTION_NAMES.values(), *(attractor_name(Motion.PERIODIC, n) for n in range(1, 65))}

SPEC_YAML = """name: page test
tags: [omega, small]
params: {eps1: 0.14, eps2: 0.14, F1: 0.1, F2: 0.1}
scan: {name: omega, values: [4.4, 4.3]}
grid:
  x: {coord: x_s, num: 8}
  y: {coord: v_s, num: 6}
integration: {n_transient: 60, n_record: 16, steps_per_period: 128}
store: {chunk_scan: 1, chunk_x: 8, chunk_y: 6}
"""


@pytest.fixture(scope="module")
def service(tmp_path_factory):
    if not CHROMIUM or not DRIVER:
        pytest.skip("no chromium/chromedriver binary (apt-get install chromium chromium-driver)")
    svc = Service(tmp_path_factory.mktemp("page")).start()
    yield svc
    svc.stop()


def test_page_submits_a_study_and_shows_basin_and_trajectory(browser, service):
    from selenium.webdriver.common.by import By

    started = time.perf_counter()
    browser.get(service.url + "/")
    wait_for(lambda: browser.execute_script("return document.readyState") == "complete", 20, "page loaded")
    load_seconds = time.perf_counter() - started
    # a misspelt parameter: the error is shown at its field, with a suggestion
    area = browser.find_element(By.ID, "spec")
    area.clear()
    area.send_keys(SPEC_YAML.replace("eps1:", "esp1:"))
    browser.find_element(By.ID, "submit").click()
    err = wait_for(lambda: browser.find_elements(By.CSS_SELECTOR, "#errors li"), 20, "validation error")
    assert err[0].get_attribute("data-field") == "params.esp1" and "did you mean eps1" in err[0].text
    assert "(line 3)" in err[0].text
    browser.save_screenshot(str(service.data / "page-error.png"))
    # an error deep in the spec is reported on its own line: grid.y.num on the `y:` line (7),
    # not on the first line holding a `num:` (the `x:` line)
    area.clear()
    area.send_keys(SPEC_YAML.replace("y: {coord: v_s, num: 6}", "y: {coord: v_s, num: 0}"))
    browser.find_element(By.ID, "submit").click()
    err = wait_for(lambda: [e for e in browser.find_elements(By.CSS_SELECTOR, "#errors li")
                            if e.get_attribute("data-field") == "grid.y.num"], 20, "grid.y.num error")
    assert "(line 7)" in err[0].text, err[0].text
    # the real study
    area.clear()
    area.send_keys(SPEC_YAML)
    browser.find_element(By.ID, "submit").click()
    wait_for(lambda: "#/studies/" in browser.current_url, 20, "study page")
    wait_for(lambda: "done" in browser.find_element(By.ID, "study-status").text, 240, "study done")
    # the basin map: drawn on the canvas with the service's colours (not blank)
    # once done, the labels are matched along the scan: the legend names branches
    wait_for(lambda: "branch 0" in browser.find_element(By.ID, "basin-legend").text, 30, "basin legend")
    # each attractor by the name the service gives it (the vocabulary's: P1, chaotic, ...)
    legend = browser.find_element(By.ID, "basin-legend").text
    assert any(line.startswith("branch ") and line.split(": ", 1)[1].split(" (")[0] in NAMES
               for line in legend.splitlines() if ": " in line), legend
    painted = browser.execute_script(
        "const c = document.getElementById('basin'); const d = c.getContext('2d').getImageData(0, 0, c.width, c.height).data;"
        "let n = 0; for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++; return n / (c.width * c.height);")
    assert painted > 0.95
    canvas = browser.find_element(By.ID, "basin")
    # no broken image before a cell is clicked: the trajectory's image is hidden until it loads
    assert not browser.find_element(By.ID, "trajectory").is_displayed()
    for button in ("btn-cancel", "btn-resume", "btn-delete"):
        assert browser.find_element(By.ID, button).is_displayed()
    wait_for(lambda: "format=netcdf" in (browser.find_element(By.ID, "export-nc").get_attribute("href") or ""), 30,
             "the NetCDF download link")
    browser.execute_script("arguments[0].scrollIntoView()", canvas)
    from selenium.webdriver.common.action_chains import ActionChains

    ActionChains(browser).move_to_element_with_offset(canvas, 20, 20).click().perform()
    wait_for(lambda: browser.find_element(By.ID, "trajectory").get_attribute("data-loaded") == "1", 120,
             "trajectory image")
    assert browser.execute_script("return document.getElementById('trajectory').naturalWidth") > 300
    # the class shown is the class stored, with its evidence
    evidence = wait_for(lambda: browser.find_element(By.ID, "traj-evidence").text, 30, "stored evidence")
    assert evidence.startswith("stored: ") and evidence[len("stored: "):].split(",")[0].split(" (")[0] in NAMES, evidence
    for fig in ("bifurcation", "fractions", "rates", "branches", "survival", "lifetime"):
        wait_for(lambda: browser.find_element(By.ID, fig).get_attribute("data-loaded") == "1", 120, fig)
    browser.save_screenshot(str(service.data / "page-study.png"))
    browser.get(service.url + "/#")
    wait_for(lambda: "page test" in browser.find_element(By.ID, "studies").text, 20, "study in the list")
    browser.save_screenshot(str(service.data / "page-list.png"))
    print(f"page load {load_seconds:.2f} s; screenshots in {service.data}")


def test_docs_work_offline(browser, service):
    """Swagger UI from the package's own assets: no request leaves 127.0.0.1."""
    from selenium.webdriver.common.by import By

    browser.get(service.url + "/docs")
    ops = wait_for(lambda: browser.find_elements(By.CSS_SELECTOR, ".opblock"), 30, "swagger operations")
    assert len(ops) > 10
    urls = browser.execute_script("return performance.getEntriesByType('resource').map(e => e.name)")
    assert all(u.startswith(service.url) for u in urls), urls
