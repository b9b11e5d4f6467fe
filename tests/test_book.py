"""The book builds from committed data, and its pages load in headless Chromium.

Chromium and its driver are Debian's (``.ci/run`` installs them); nothing is downloaded:
the driver path is given, so Selenium Manager never runs.
"""

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

import nbformat
import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
CHROMIUM, DRIVER = shutil.which("chromium"), shutil.which("chromedriver")

pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("book")]  # one build, one worker


def _toc_files() -> list[str]:
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    files = [toc["root"]]
    for part in toc["parts"]:
        files += [c["file"] for c in part["chapters"]]
    return files


@pytest.fixture(scope="module")
def built(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("book")
    jb = Path(sys.executable).with_name("jupyter-book")
    p = subprocess.run([str(jb), "build", str(ROOT), "--path-output", str(out), "--all", "-W",
                        "--keep-going"], capture_output=True, text=True, timeout=900)
    assert p.returncode == 0, (p.stdout + p.stderr)[-4000:]
    return out / "_build" / "html"


def test_book_builds_every_page_of_the_toc(built):
    assert (built / "index.html").is_file()
    for f in _toc_files():
        assert (built / f"{f}.html").is_file(), f


def _expects_figure(f: str) -> bool:
    """A notebook page whose committed outputs hold a PNG must show it."""
    path = ROOT / f"{f}.ipynb"
    if not path.exists():
        return False
    nb = nbformat.read(path, as_version=4)
    return any("image/png" in o.get("data", {}) for c in nb.cells if c.cell_type == "code"
               for o in c.outputs)


@pytest.fixture(scope="module")
def browser():
    assert CHROMIUM and DRIVER, "Debian's chromium and chromium-driver are needed (.ci/run)"
    os.environ["SE_OFFLINE"] = "true"  # never let Selenium Manager reach the network
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    opts = webdriver.ChromeOptions()
    opts.binary_location = CHROMIUM
    for a in ("--headless=new", "--no-sandbox", "--disable-gpu", "--disable-dev-shm-usage",
              "--allow-file-access-from-files"):
        opts.add_argument(a)
    driver = webdriver.Chrome(service=Service(executable_path=DRIVER), options=opts)
    driver.set_page_load_timeout(60)
    yield driver
    driver.quit()


PAGE_CHECK = """
const imgs = [...document.querySelectorAll('main img, article img')];
return JSON.stringify({
  images: imgs.map(i => ({src: i.src, ok: i.complete && i.naturalWidth > 0,
                          output: !!i.closest('.cell_output')})),
  tracebacks: document.querySelectorAll('.output.traceback, .output.error').length,
  stderr: [...document.querySelectorAll('.output.stderr')].map(e => e.innerText)
            .filter(t => /Error|Traceback/.test(t)),
  title: document.title,
});
"""


@pytest.mark.parametrize("page", _toc_files())
def test_page_loads_its_images_and_shows_no_error(built, browser, page):
    browser.get((built / f"{page}.html").as_uri())
    figure = _expects_figure(page)
    deadline = time.monotonic() + 20  # under load (CI: learning runs on the other core) a
    while True:  # page's images may still be decoding when get() returns: poll, then judge
        got = json.loads(browser.execute_script(PAGE_CHECK))
        settled = all(i["ok"] for i in got["images"]) and (
            not figure or any(i["output"] for i in got["images"]))
        if settled or time.monotonic() > deadline:
            break
        time.sleep(0.25)
    broken = [i["src"] for i in got["images"] if not i["ok"]]
    assert not broken, f"{page}: images that did not load: {broken}"
    assert got["tracebacks"] == 0 and not got["stderr"], f"{page}: error output {got['stderr']}"
    if figure:
        assert any(i["output"] and i["ok"] for i in got["images"]), f"{page}: no figure shown"
