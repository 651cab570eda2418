"""results/html/ in a real browser: every page, opened as a file:// URL in headless Chromium
(Debian's chromium and chromium-driver, driven through Selenium), shows every image (loaded and
decoded, with a real alt text), has an element for every in-page anchor, and logs no error to the
console. The static checks of tests/test_html.py read the HTML; this one sees what a reader's
browser does with it. Copies of a page with one fault each show that the check catches it.

Without Chromium the tests skip, except under CI (CI set), where they fail with what to install."""

import os
import re
import shutil
from pathlib import Path

import pytest

from replication.html_pages import DEFAULT_ALT

RESULTS = Path(__file__).resolve().parents[1] / "results"
CHROMIUM = Path("/usr/bin/chromium")
CHROMEDRIVER = Path("/usr/bin/chromedriver")
INSTALL = {"browser": "apt-get install -y --no-install-recommends chromium chromium-driver",
           "selenium": "make venv (selenium is in environment.lock)"}
# one worker starts the one browser of these tests (make test runs pytest-xdist with --dist loadgroup)
pytestmark = pytest.mark.xdist_group("browser")

PAGE_STATE = """
const unresolved = f => !(document.getElementById(f) || document.getElementsByName(f).length);
const decoded = f => { try { return decodeURIComponent(f); } catch (e) { return f; } };
return {
  loading: [...document.images].filter(i => !i.complete).length,
  images: [...document.images].filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src')),
  alts: [...document.images].filter(i => !i.alt.trim() || i.alt.trim() === arguments[0]).map(i => i.getAttribute('src')),
  anchors: [...document.querySelectorAll('a[href^="#"]')].map(a => a.getAttribute('href').slice(1))
    .filter(f => unresolved(f) && unresolved(decoded(f))),
};
"""


def _missing() -> list[str]:
    """What the browser test lacks, each with how to install it."""
    missing = [f"{p} ({INSTALL['browser']})" for p in (CHROMIUM, CHROMEDRIVER) if not p.exists()]
    try:
        import selenium  # noqa: F401
    except ImportError:
        missing.append(f"the selenium package ({INSTALL['selenium']})")
    return missing


@pytest.fixture(scope="module")
def browser():
    """Headless Chromium through /usr/bin/chromedriver, named explicitly so that Selenium Manager
    (which would try to download a driver) is never asked; its console log is kept."""
    missing = _missing()
    if missing:
        message = f"the browser test needs {'; '.join(missing)}"
        if os.environ.get("CI"):
            pytest.fail(message)
        pytest.skip(message)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for arg in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage", "--no-first-run",
                "--disable-background-networking", "--disable-component-update", "--disable-sync",
                "--window-size=1280,1000"):
        options.add_argument(arg)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)), options=options)
    driver.set_page_load_timeout(120)
    yield driver
    driver.quit()


def browser_problems(driver, folder: Path) -> dict[str, list[str]]:
    """Per page of ``folder`` (each *.html, opened as a file:// URL), what does not work in the
    browser: an image not loaded or not decoded, an image whose alt text is empty or nbconvert's
    default, an in-page anchor with no element of that id or
    name, a console message at level SEVERE. Pages with none are left out."""
    from selenium.webdriver.support.wait import WebDriverWait

    found = {}
    for page in sorted(Path(folder).glob("*.html")):
        driver.get_log("browser")  # drop what earlier pages logged
        driver.get(page.resolve().as_uri())
        WebDriverWait(driver, 60).until(lambda d: d.execute_script(PAGE_STATE, DEFAULT_ALT)["loading"] == 0)
        state = driver.execute_script(PAGE_STATE, DEFAULT_ALT)
        problems = [f"image {src} not shown" for src in state["images"]]
        problems += [f"image {src} has no alt text or nbconvert's default" for src in state["alts"]]
        problems += [f"anchor #{a} has no target" for a in state["anchors"]]
        problems += [f"console: {e['message']}" for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        if problems:
            found[page.name] = problems
    return found


def test_every_page_shows_its_images_resolves_its_anchors_and_logs_no_error(browser):
    pages = sorted((RESULTS / "html").glob("*.html"))
    assert {"index.html", "report.html"} <= {p.name for p in pages}
    assert browser_problems(browser, RESULTS / "html") == {}


# Each tamper: (pattern, replacement of its first match on a copy of main_run.html, what the check must report).
TAMPER = {
    "missing image": (r'<img([^>]*) src="[^"]*"', r'<img\1 src="../figures/gone.png"',
                      ["image ../figures/gone.png not shown", "console: ", "ERR_FILE_NOT_FOUND"]),
    "undecodable image": (r'<img([^>]*) src="[^"]*"', r'<img\1 src="../figures/not_a_png.png"',
                          ["image ../figures/not_a_png.png not shown"]),
    "default alt text": (r'<img alt="[^"]*"', f'<img alt="{DEFAULT_ALT}"', ["has no alt text or nbconvert's default"]),
    "empty alt text": (r'<img alt="[^"]*"', '<img alt=""', ["has no alt text or nbconvert's default"]),
    "dead anchor": (r'href="#[^"]+"', 'href="#nowhere"', ["anchor #nowhere has no target"]),
    "console error": ("</body>", "<script>console.error('tampered')</script></body>", ["console: ", "tampered"]),
}


@pytest.mark.parametrize("tamper", TAMPER)
def test_a_tampered_page_fails_the_check(browser, tmp_path, tamper):
    pattern, replacement, expected = TAMPER[tamper]
    html = tmp_path / "results" / "html"
    html.mkdir(parents=True)
    shutil.copytree(RESULTS / "figures", tmp_path / "results" / "figures")
    (tmp_path / "results" / "figures" / "not_a_png.png").write_bytes(b"these bytes are no PNG")
    text = (RESULTS / "html" / "main_run.html").read_text()
    tampered, n = re.subn(pattern, replacement, text, count=1)
    assert n == 1, pattern
    (html / "main_run.html").write_text(tampered)
    (html / "untouched.html").write_text(text)
    found = browser_problems(browser, html)
    assert list(found) == ["main_run.html"], found
    for part in expected:
        assert any(part in p for p in found["main_run.html"]), (part, found)
