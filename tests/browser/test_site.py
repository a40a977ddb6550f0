"""The documentation site (bash docs/build.sh OUTDIR; LQC_SITE=OUTDIR) in headless
Chromium: every page loads, every image loads, no local link is broken (fragments
included), nothing is fetched from the network, formulas are rendered (no raw TeX), and
the Python API page documents every public name of lqc and lqc.gym."""
import os
from pathlib import Path

import pytest

from pages import check_page, load

SITE = Path(os.environ.get("LQC_SITE", "site")).resolve()


@pytest.fixture(scope="module")
def site():
    if not (SITE / "index.html").exists():
        pytest.fail(f"no site at {SITE}: run bash docs/build.sh {SITE} (or set LQC_SITE)")
    return SITE


def guide_pages(root):
    """Every page of the Sphinx site (the Rust API under rust/ is checked by its entry pages)."""
    return sorted(p for p in root.rglob("*.html") if "rust" not in p.relative_to(root).parts[:1]
                  and "_static" not in p.relative_to(root).parts)


def test_every_page_loads_with_its_images_links_and_formulas(browser, site):
    pages = guide_pages(site)
    assert len(pages) >= 12, [p.name for p in pages]
    ids = {}
    problems = {}
    for page in pages:
        wrong = check_page(browser, page, site, ids)
        if wrong:
            problems[str(page.relative_to(site))] = wrong
    assert not problems, problems


def test_the_math_page_renders_its_formulas(browser, site):
    load(browser, site / "guide" / "math.html")
    count = browser.execute_script("return document.querySelectorAll('mjx-container').length")
    assert count >= 40, count  # the page has about 60 formulas


def test_the_python_api_has_every_public_name(browser, site):
    import lqc
    import lqc.gym

    load(browser, site / "api" / "python.html")
    ids = set(browser.execute_script("return Array.from(document.querySelectorAll('[id]')).map(e => e.id)"))
    gym_names = getattr(lqc.gym, "__all__", None) or [n for n in vars(lqc.gym) if not n.startswith("_")
                                                       and getattr(vars(lqc.gym)[n], "__module__", "") == "lqc.gym"]
    missing = [f"lqc.{n}" for n in lqc.__all__ if f"lqc.{n}" not in ids]
    missing += [f"lqc.gym.{n}" for n in gym_names if f"lqc.gym.{n}" not in ids]
    assert not missing, missing


def test_the_rust_api_is_linked_and_loads(browser, site):
    load(browser, site / "api" / "rust.html")
    hrefs = browser.execute_script("return Array.from(document.querySelectorAll('a[href*=\"rust/\"]')).map(a => a.getAttribute('href'))")
    assert len(hrefs) >= 4, hrefs
    for crate in ("lqc", "lqc_sim", "lqc_io", "lqc_study"):
        page = site / "rust" / crate / "index.html"
        problems = check_page(browser, page, site / "rust")
        assert not problems, (crate, problems)
        assert crate in browser.title, browser.title
