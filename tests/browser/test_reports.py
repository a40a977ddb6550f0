"""report.html of `lqc experiment paper|model-free|anneal` and `lqc sweep`
(LQC_CLI: the binary) in headless Chromium: the page loads with nothing fetched from the
network, every figure loads (one per PNG the run drew), every claim row of summary.md
has its row on the page, and a sweep's page has every job of jobs.csv."""
import csv
import os
import re
import subprocess
from pathlib import Path

import pytest

from pages import check_page

ROOT = Path(__file__).resolve().parents[2]
LQC = os.environ.get("LQC_CLI", str(ROOT / "target" / "release" / "lqc"))


def run(*args):
    if not Path(LQC).exists():
        pytest.fail(f"no lqc binary at {LQC}: cargo build --release -p lqc-cli (or set LQC_CLI)")
    subprocess.run([LQC, *args, "--quiet"], check=True, timeout=600)


def markdown_rows(summary: str):
    """The body rows of the Markdown tables of `summary` as lists of cell texts (escaped
    pipes kept inside a cell; code and bold marks dropped, as the page shows them)."""
    rows, lines = [], summary.splitlines()
    for i, line in enumerate(lines):
        if not line.startswith("|") or re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", line.strip()):
            continue
        if i + 1 < len(lines) and re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", lines[i + 1].strip()):
            continue  # a header row
        cells = re.split(r"(?<!\\)\|", line.strip())[1:-1]
        rows.append([plain(c.replace("\\|", "|")) for c in cells])
    return rows


def plain(text):
    """Text without Markdown's code and emphasis marks, whitespace collapsed: how a cell
    reads in Markdown and on the page alike."""
    return " ".join(re.sub(r"[`*_]", "", text).split())


def page_rows(browser):
    rows = browser.execute_script(
        "return Array.from(document.querySelectorAll('table tbody tr'))"
        ".map(r => Array.from(r.cells).map(c => c.textContent));")
    return [[plain(c) for c in r] for r in rows]


def figure_count(browser):
    return browser.execute_script("return document.querySelectorAll('figure img').length")


@pytest.mark.parametrize("experiment", ["paper", "model-free", "anneal"])
def test_an_experiment_report_has_every_figure_and_every_claim(browser, tmp_path, experiment):
    out = tmp_path / experiment
    run("experiment", experiment, "--quick", "--output", str(out))
    report = out / "report.html"
    assert report.exists()
    assert not check_page(browser, report, out)
    pngs = sorted(out.glob("*.png"))
    assert pngs and figure_count(browser) == len(pngs), (figure_count(browser), pngs)
    claims = markdown_rows((out / "summary.md").read_text())
    assert claims, "summary.md has a table"
    shown = page_rows(browser)
    for claim in claims:
        assert claim in shown, (claim, shown)
    assert len(shown) == len(claims)
    assert "wall time" in browser.execute_script("return document.body.innerText")
    assert "spec.json" in report.read_text() or "Specification" in browser.execute_script(
        "return document.body.innerText")


def test_a_sweep_report_has_every_job_and_plot(browser, tmp_path):
    spec = tmp_path / "spec.toml"
    spec.write_text('name = "browser"\n[problem]\nn = [3, 4]\nk = 2\nseed = [1, 2]\n'
                    '[[run]]\nalgorithm = "ipo"\niterations = 6\n')
    out = tmp_path / "sweep"
    run("sweep", str(spec), "--output", str(out))
    report = out / "report.html"
    assert not check_page(browser, report, out)
    assert figure_count(browser) == len(list((out / "plots").glob("*.png"))) > 0
    with open(out / "jobs.csv", newline="") as f:
        jobs = [row["id"] for row in csv.DictReader(f)]
    assert len(jobs) == 4
    shown = [r[0] for r in page_rows(browser)]
    assert sorted(shown) == sorted(jobs)
    text = browser.execute_script("return document.body.innerText")
    assert "4 of 4 jobs done" in text and '"name": "browser"' in text


HOSTILE = ('x` [click me](javascript:alert(document.cookie)) <javascript:alert(2)> '
           '![t](http://127.0.0.1:9/t.png) <script>alert(3)</script> <img src=x onerror=alert(4)> `y')


def test_a_report_made_from_hostile_names_runs_no_script_and_fetches_nothing(browser, tmp_path):
    # A sweep name and a problem file name carrying Markdown links, autolinks, a remote
    # image, raw HTML and a quoted line break: the page shows them as text.
    spec = tmp_path / "spec.toml"
    name = HOSTILE.replace("\\", "\\\\").replace('"', '\\"')
    problem = tmp_path / 'p [x](javascript:alert(5)) "q"\nz.json'
    subprocess.run([LQC, "generate", "--n", "2", "--k", "1", "--seed", "1", "--output", str(problem)], check=True,
                   capture_output=True)
    files = str(problem).replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n")
    spec.write_text(f'name = "{name}"\n[problem]\nfiles = ["{files}"]\n[[run]]\nalgorithm = "ipo"\n'
                    'iterations = 3\n')
    out = tmp_path / "hostile"
    run("sweep", str(spec), "--output", str(out))
    report = out / "report.html"
    html = report.read_text()
    for bad in ('href="javascript', "href='javascript", 'src="http', "<script"):
        assert bad not in html.lower(), bad
    assert not re.search(r"<[a-z]+[^<>]*\son[a-z]+=", html, re.I), "an element with an event handler"
    assert not check_page(browser, report, out)
    alerts = browser.execute_script(
        "let n = 0; window.alert = () => { n += 1 }; "
        "document.querySelectorAll('a').forEach(a => { if (a.protocol === 'javascript:') n += 100 }); return n")
    assert alerts == 0
    refs = browser.execute_script(
        "return Array.from(document.querySelectorAll('a[href], img[src]')).map(e => e.getAttribute('href') || "
        "e.getAttribute('src'))")
    assert all(r.startswith(("#", "data:")) for r in refs), refs
    assert browser.execute_script("return document.scripts.length") == 0
    text = browser.execute_script("return document.body.innerText")
    assert "click me" in text and "javascript:alert(document.cookie)" in text
    # Every job keeps its cells (the file name's quote and line break stay in its cell).
    rows = browser.execute_script(
        "return Array.from(document.querySelectorAll('table.jobs tbody tr')).map(r => r.cells.length)")
    header = browser.execute_script("return document.querySelectorAll('table.jobs thead th').length")
    assert rows == [header], (rows, header)
