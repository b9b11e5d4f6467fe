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
    opts.add_argument("--window-size=1400,1000")
    driver = webdriver.Chrome(service=Service(executable_path=DRIVER), options=opts)
    driver.set_page_load_timeout(60)
    driver.set_script_timeout(30)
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


READER_CHECK = r"""
const done = arguments[arguments.length - 1];
const ready = (window.MathJax && MathJax.startup) ? MathJax.startup.promise : Promise.resolve();
ready.then(() => {
  const main = document.querySelector('main') || document.body;
  const copy = main.cloneNode(true);  // the text a reader sees: no code, no typeset maths
  copy.querySelectorAll('pre, code, mjx-container, .cell_input, script, style, .toggle-details,'
                        + ' details.hide, .headerlink').forEach(e => e.remove());
  const shown = [...main.querySelectorAll('.cell_output img, figure img')].filter(
      i => i.getBoundingClientRect().width > 0);
  done(JSON.stringify({
    maths: main.querySelectorAll('.math').length,
    typeset: main.querySelectorAll('mjx-container').length,
    text: copy.textContent,
    reprs: (main.textContent.match(/<[A-Za-z_][\w.]* object( at 0x[0-9a-f]+)?>/g) || []),
    figures: shown.map(i => ({src: i.src.slice(0, 60), width: i.getBoundingClientRect().width,
                              zoom: i.classList.contains('bcda-zoom'), alt: i.alt || ''})),
    downloads: [...main.querySelectorAll('a[download]')].map(a => ({name: a.download,
        href: a.getAttribute('href').slice(0, 40), size: a.href.length})),
    code_shown: [...main.querySelectorAll('.cell_input')].filter(e => e.checkVisibility()).length,
    table_rules: [...main.querySelectorAll('table.dataframe thead tr:first-child')].map(
        r => getComputedStyle(r).borderBottomWidth),
    wide_prints: [...main.querySelectorAll('.cell_output .output.stream pre')].filter(
        e => e.scrollWidth > e.clientWidth + 1).map(e => e.textContent.slice(0, 60)),
    sidebar: (document.querySelector('.bd-sidebar-primary') || document.body).textContent,
  }));
});
"""


def _visible_problems(text: str) -> list[str]:
    """Words a reader must not meet: missing values, and TeX left unrendered."""
    import re
    found = re.findall(r"\bNaN\b|\bNone\b|\\\(|\$[^$\s][^$]*\$|\\(?:lambda|partial|times)\b",
                       text)
    return sorted(set(found))[:10]


@pytest.mark.parametrize("page", _toc_files())
def test_page_reads_as_a_reader_expects(built, browser, page):
    """Issue 38's promises, per page: no NaN/None or raw TeX in the rendered text or the
    sidebar, no object's repr (a glue the page could not render), tables in one style, no
    printed line that scrolls sideways, code hidden, every figure shown at 1000 px or
    enlargeable (with alt text), and every download link carrying a file."""
    browser.get((built / f"{page}.html").as_uri())
    got = json.loads(browser.execute_async_script(READER_CHECK))
    assert got["typeset"] >= got["maths"], f"{page}: maths left untypeset (MathJax missing?)"
    assert not _visible_problems(got["text"]), f"{page}: {_visible_problems(got['text'])}"
    side = _visible_problems(got["sidebar"])
    assert not side, f"{page}: sidebar {side}"
    assert got["code_shown"] == 0, f"{page}: {got['code_shown']} code cells shown"
    assert not got["reprs"], f"{page}: an object's repr where its output belongs: {got['reprs']}"
    # a table glued into a Markdown page is styled as a cell's table: the header's rule
    assert set(got["table_rules"]) <= {"2px"}, f"{page}: unstyled tables {got['table_rules']}"
    assert not got["wide_prints"], f"{page}: printed lines scroll sideways: {got['wide_prints']}"
    small = [f for f in got["figures"] if f["width"] < 1000 and not f["zoom"]]
    assert not small, f"{page}: figures under 1000 px that do not enlarge: {small}"
    assert all(f["alt"] for f in got["figures"]), f"{page}: a figure without alt text"
    bad = [d for d in got["downloads"] if not d["href"].startswith("data:") or d["size"] < 40]
    assert not bad, f"{page}: download links that carry no file: {bad}"


def test_landing_page_leads_with_the_verdicts_and_a_figure_that_enlarges(built, browser,
                                                                          tmp_path_factory):
    """The landing page shows every claim's verdict above the fold, then the headline
    figure, which enlarges on a click; screenshots of it, Fig. 3 and the scorecard go to
    the test's temporary directory for a person to look at."""
    from selenium.webdriver.common.by import By

    from bcda.scorecard import CLAIMS

    shots = tmp_path_factory.mktemp("screenshots")
    browser.get((built / "book/intro.html").as_uri())
    rows = browser.find_elements(By.CSS_SELECTOR, "table.bcda-verdicts tbody tr")
    assert len(rows) == len(CLAIMS)
    assert all(r.find_elements(By.CSS_SELECTOR, "span.bcda-verdict") for r in rows)
    top = browser.execute_script("return document.querySelector('table.bcda-verdicts tbody tr')"
                                 ".getBoundingClientRect().bottom")
    assert top < 1000, f"the first verdict ends {top:.0f} px down the page, below the fold"
    bar, fields = browser.execute_script(  # no header bar that holds only a second search
        "const h = document.querySelector('#pst-header');"
        "return [h ? h.getBoundingClientRect().height : 0, [...document.querySelectorAll("
        "'.bd-sidebar-primary .search-button-field')].filter(e => e.checkVisibility()).length]")
    assert bar == 0 and fields == 1, f"header bar {bar:.0f} px high, {fields} sidebar searches"
    for r in rows:  # each claim links to its evidence, and the page exists
        href = r.find_element(By.CSS_SELECTOR, "a").get_attribute("href")
        assert Path(href.removeprefix("file://")).is_file(), href
    browser.save_screenshot(str(shots / "landing.png"))
    img = browser.find_element(By.CSS_SELECTOR, "img.bcda-zoom")
    before = img.size["width"]
    browser.execute_script("arguments[0].scrollIntoView(); arguments[0].click();", img)
    zoomed = browser.find_elements(By.CSS_SELECTOR, "figure.bcda-zoomed")
    assert zoomed, "the headline figure does not enlarge on a click"
    browser.save_screenshot(str(shots / "landing_figure_enlarged.png"))
    assert img.size["width"] >= before
    for page in ("notebooks/fig3_ddpg", "notebooks/scorecard", "book/intro"):
        browser.get((built / f"{page}.html").as_uri())
        browser.save_screenshot(str(shots / f"{page.split('/')[-1]}.png"))
        browser.set_window_size(1280, 1000)  # a laptop's width: every column in view
        wide = browser.execute_script(
            "const t = document.querySelector('table.bcda-verdicts');"
            "return t ? t.parentElement.scrollWidth - t.parentElement.clientWidth : 0")
        browser.set_window_size(1400, 1000)
        assert wide <= 1, f"{page}: the verdicts table scrolls sideways by {wide} px"
        if page != "notebooks/fig3_ddpg":  # each verdict names its broad critic
            assert browser.find_elements(By.CSS_SELECTOR, "table.bcda-verdicts td small code")
    print(f"screenshots in {shots}")


def _paragraphs(text: str) -> list[str]:
    """A page's prose paragraphs and list items: code, display maths and tables left out,
    a glued number counted as one word."""
    import re

    text = re.sub(r"```.*?```|\$\$.*?\$\$", "", text, flags=re.S)
    items = [i for block in re.split(r"\n\s*\n", text)
             for i in re.split(r"\n(?=\s*(?:[-*]|\d+\.) )", block)]
    return [re.sub(r"\{glue:\w+\}`[^`]*`", "N", i) for i in items
            if not i.strip().startswith("|")]


@pytest.mark.parametrize("page", sorted(p.name for p in (ROOT / "book").glob("*.md")))
def test_no_paragraph_of_the_prose_runs_over_130_words(page):
    long = [p[:70] for p in _paragraphs((ROOT / "book" / page).read_text())
            if len(p.split()) > 130]
    assert not long, long


def test_fig3_draws_every_seed_interactively_offline(built, browser, tmp_path_factory):
    """plotly.js comes from the book's own _static (no network), and draws one line per run."""
    from selenium.webdriver.common.by import By

    browser.get((built / "notebooks/fig3_ddpg.html").as_uri())
    scripts = [s.get_attribute("src") for s in browser.find_elements(By.TAG_NAME, "script")]
    assert any(s and s.startswith("file:") and s.endswith("_static/plotly.min.js")
               for s in scripts), scripts
    div = browser.find_element(By.ID, "fig3-seeds")
    browser.execute_script("arguments[0].scrollIntoView();", div)
    traces = div.find_elements(By.CSS_SELECTOR, ".scatterlayer .trace")
    from bcda.results import SpecResults
    stored = len(SpecResults("fig3").runs())  # what the page was executed on
    assert stored >= 7 * 5 and len(traces) >= stored, (len(traces), stored)  # a line per run
    browser.save_screenshot(str(tmp_path_factory.mktemp("screenshots") / "fig3_seeds.png"))
