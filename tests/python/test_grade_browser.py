"""The gradebook opened from disk in headless Chromium (Debian's, driven by Playwright): it
renders, every picture loads, every link leads to a file (and anchor) that exists, and the
console stays free of errors."""

import io
from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np
import pytest

CHROMIUM = Path("/usr/bin/chromium")

pytestmark = pytest.mark.skipif(not CHROMIUM.exists(),
                                reason="no /usr/bin/chromium (make test installs it)")


def open_page(browser, path):
    """A page loaded in ``browser``, and the list its console errors, page errors and failed
    requests go to."""
    page = browser.new_page(viewport={"width": 1200, "height": 900})
    errors = []
    page.on("console", lambda m: errors.append(m.text) if m.type == "error" else None)
    page.on("pageerror", lambda e: errors.append(str(e)))
    page.on("requestfailed", lambda r: errors.append(f"failed: {r.url}"))
    page.goto(path.as_uri(), wait_until="load")
    return page, errors


def _check_page(page, errors, path):
    images = page.eval_on_selector_all(
        "img", "els => els.map(e => [e.getAttribute('src'), e.complete, e.naturalWidth])")
    assert images, path
    for src, complete, width in images:
        assert complete and width > 0, f"{path}: image {src} did not load"
    links = page.eval_on_selector_all("a", "els => els.map(e => e.href)")
    assert links, path
    targets = set()
    for href in links:
        url = urlsplit(href)
        assert url.scheme == "file", f"{path}: {href} is not a file on disk"
        target = Path(unquote(url.path))
        assert target.is_file(), f"{path}: link {href} leads nowhere"
        targets.add((target, unquote(url.fragment)))
    assert not errors, f"{path}: {errors}"
    return targets


def _distinct_colours(png):
    import matplotlib.image

    pixels = matplotlib.image.imread(io.BytesIO(png), format="png")
    return len(np.unique(pixels.reshape(-1, pixels.shape[-1]), axis=0))


@pytest.mark.slow  # the graded class (one grade of 9 students, 44 s cold, shared)
def test_index_renders_with_every_image_and_link(browser, graded_class):
    _, _, out, _ = graded_class
    page, errors = open_page(browser, out / "index.html")
    targets = _check_page(page, errors, out / "index.html")
    # The class at a glance: 9 students, thumbnails of 2 scenes, a page and a log each.
    assert page.locator("#class tr").count() == 1 + 9
    assert page.locator("#mistakes tr").count() > 1
    assert _distinct_colours(page.screenshot(full_page=True)) > 100  # not a blank page
    pages = {t for t, _ in targets if t.suffix == ".html"}
    assert len(pages) == 9
    page.close()
    # Every student's page, and every anchor a cell points at.
    anchors = {}
    for target, fragment in targets:
        if fragment:
            anchors.setdefault(target, set()).add(fragment)
    for student_page in sorted(pages):
        page, errors = open_page(browser, student_page)
        _check_page(page, errors, student_page)
        for fragment in anchors.get(student_page, ()):
            assert page.locator(f"[id='{fragment}']").count() == 1, (student_page, fragment)
        page.close()


@pytest.mark.slow  # the graded class (one grade of 9 students, 44 s cold, shared)
def test_student_page_shows_side_by_side_heat_map_and_diagnosis(browser, graded_class):
    _, _, out, _ = graded_class
    path = out / "students" / "rounds.html"
    page, errors = open_page(browser, path)
    _check_page(page, errors, path)
    alts = page.eval_on_selector_all("img", "els => els.map(e => e.alt)")
    assert {"expected image", "student's image", "heat map",
            "pixels off by more than 1"} <= set(alts)
    # The check-up's finding, its picture beside the sentence (loaded: _check_page).
    assert "check-up picture: output, probe output-fractions" in alts
    assert page.get_by_text("Diagnosis").count() >= 1
    assert _distinct_colours(page.screenshot(full_page=True)) > 100
    page.close()
