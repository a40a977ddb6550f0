"""What every page of the site and every report must satisfy in the browser."""
import os
import re
from pathlib import Path
from urllib.parse import unquote, urlsplit

# Every <img> has loaded with a size.
BROKEN_IMAGES = """return Array.from(document.images)
    .filter(i => !(i.complete && i.naturalWidth > 0)).map(i => i.getAttribute('src').slice(0, 120));"""
# Every reference a page makes: links, stylesheets, scripts, images (attribute values as written).
REFERENCES = """return Array.from(document.querySelectorAll('a[href], link[href], script[src], img[src], iframe[src]'))
    .map(e => e.getAttribute('href') || e.getAttribute('src'));"""
# Every resource the page fetched (scripts, styles, fonts, images, ...).
FETCHED = "return performance.getEntriesByType('resource').map(r => r.name);"


def load(browser, path: Path):
    """Open `path` and wait for it (and MathJax, if the page has math) to finish."""
    browser.get(path.resolve().as_uri())
    browser.execute_script("return document.readyState")
    assert browser.execute_script("return document.readyState") == "complete", path
    has_math = browser.execute_script("return document.querySelectorAll('.math').length > 0")
    if has_math:
        done = browser.execute_async_script(
            "const cb = arguments[arguments.length - 1]; const until = Date.now() + 20000;"
            "const wait = () => (window.MathJax && MathJax.startup && MathJax.startup.promise)"
            "  ? MathJax.startup.promise.then(() => cb(true), e => cb(String(e)))"
            "  : (Date.now() > until ? cb('MathJax did not load in 20 s') : setTimeout(wait, 50));"
            "wait();")
        assert done is True, f"{path}: MathJax did not finish: {done}"
    return has_math


def local_target(page: Path, ref: str):
    """The file and fragment a relative reference of `page` points to; None for an
    external (http, mailto, data) reference or a fragment of the page itself."""
    parts = urlsplit(ref)
    if parts.scheme or ref.startswith("//"):
        return None
    if not parts.path:
        return (page, unquote(parts.fragment)) if parts.fragment else None
    return (page.parent / unquote(parts.path)).resolve(), unquote(parts.fragment)


def ids_of(html_file: Path):
    text = html_file.read_text(encoding="utf-8", errors="replace")
    return set(re.findall(r'\bid="([^"]+)"', text)) | set(re.findall(r'\bname="([^"]+)"', text))


def check_page(browser, path: Path, root: Path, ids_cache=None):
    """Load `path`; return a list of what is wrong with it (empty: nothing)."""
    ids_cache = {} if ids_cache is None else ids_cache
    problems = []
    has_math = load(browser, path)
    broken = browser.execute_script(BROKEN_IMAGES)
    if broken:
        problems.append(f"images that did not load: {broken}")
    for ref in browser.execute_script(REFERENCES):
        target = local_target(path, ref)
        if target is None:
            continue
        file, fragment = target
        if file.is_dir():
            file = file / "index.html"
        if not file.exists():
            problems.append(f"broken link {ref!r} -> {file}")
            continue
        # rustdoc's source pages take line ranges (#1-81) by script, not by id.
        if fragment and re.fullmatch(r"\d+(-\d+)?", fragment):
            continue
        if fragment and file.suffix == ".html" and os.path.commonpath([file, root]) == str(root):
            if file not in ids_cache:
                ids_cache[file] = ids_of(file)
            if fragment not in ids_cache[file]:
                problems.append(f"link {ref!r}: no id {fragment!r} in {file.name}")
    remote = [u for u in browser.execute_script(FETCHED) if not u.startswith(("file:", "data:", "blob:", "about:"))]
    if remote:
        problems.append(f"fetched from the network: {remote}")
    if has_math:
        unrendered = browser.execute_script(
            "return Array.from(document.querySelectorAll('.math'))"
            ".filter(m => !m.querySelector('mjx-container')).map(m => m.textContent.slice(0, 80));")
        if unrendered:
            problems.append(f"formulas not rendered: {unrendered}")
    text = browser.execute_script("return document.body.innerText")
    raw = [t for t in ("\\(", "\\)", "\\[", "\\]", "$$") if t in text]
    if raw:
        problems.append(f"raw TeX left in the text: {raw}")
    return problems
