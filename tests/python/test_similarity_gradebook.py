"""``ceng2mi grade --similarity`` on a small class: the report lands in the gradebook, each
student's page links the pairs it is in, and the pages load in headless Chromium (Debian's,
driven by Playwright, as test_grade_browser.py does) with every link leading to a file and no
console errors. The tracers are a fake that writes no image: only the code matters here."""

import csv
import re
import shutil
import subprocess
import sys
from pathlib import Path
from urllib.parse import unquote, urlsplit

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests" / "similarity"))

import classroom  # noqa: E402
from compare_scenes import LIT_SPHERE  # noqa: E402
from disguise import all_disguises  # noqa: E402
from test_grade_browser import open_page  # noqa: E402 (one page loader for both)

FAKE = REPO / "tests" / "fake_tracers" / "writes_nothing.sh"

pytestmark = pytest.mark.slow  # a real grade (Dask, the sandbox, ceng2mi's render): 53 s at load 8
MAKEFILE = "Raytracer: fake.sh\n\tcp fake.sh Raytracer\n\tchmod +x Raytracer\n"


@pytest.fixture(scope="module")
def gradebook(tmp_path_factory, ceng2mi_cmd):
    root = tmp_path_factory.mktemp("similarity_gradebook")
    subs, corpus = root / "submissions", root / "corpus"
    native = classroom.native_files()
    for name, files in (("original", native), ("disguised", all_disguises(native)),
                        ("objects", classroom.solution("objects")),
                        ("from corpus", classroom.solution("modern")), ("no-code", {})):
        folder = classroom.write(subs / name, {**files, "Makefile": MAKEFILE})
        shutil.copy(FAKE, folder / "fake.sh")
    classroom.write(corpus / "public-tracer", classroom.solution("modern"))
    (root / "sphere.txt").write_text(LIT_SPHERE)
    out = root / "gradebook"
    proc = subprocess.run([*ceng2mi_cmd, "grade", str(subs), "--scenes", str(root / "sphere.txt"),
                           "-o", str(out), "--timeout", "5", "--threads", "1", "--workers", "1",
                           "--similarity", "--corpus", str(corpus)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return out


def test_the_gradebook_holds_the_report_and_links_each_students_pairs(gradebook):
    with open(gradebook / "similarity.csv", newline="") as f:
        rows = {(r["a"], r["b"]): r["flagged"] for r in csv.DictReader(f)}
    assert rows[("disguised", "original")] == "yes"
    assert rows[("from corpus", "corpus:public-tracer")] == "yes"
    assert rows[("objects", "original")] == "no"
    assert not any("no-code" in k for k in rows)
    original = (gradebook / "students" / "original.html").read_text()
    assert re.search(r'href="../similarity/pair-\d+\.html">with disguised: \d+\.\d %', original)
    objects = (gradebook / "students" / "objects.html").read_text()
    assert "No pair with this submission is flagged" in objects
    assert 'href="similarity.html"' in (gradebook / "index.html").read_text()


def test_grade_refuses_similarity_options_without_similarity(tmp_path, ceng2mi_cmd):
    (tmp_path / "subs" / "a").mkdir(parents=True)
    (tmp_path / "s.txt").write_text(LIT_SPHERE)
    proc = subprocess.run([*ceng2mi_cmd, "grade", str(tmp_path / "subs"), "--scenes",
                           str(tmp_path / "s.txt"), "-o", str(tmp_path / "out"),
                           "--corpus", str(tmp_path)], capture_output=True, text=True)
    assert proc.returncode == 2 and "--corpus is an option of --similarity" in proc.stderr
    assert not (tmp_path / "out").exists()


def _visit(browser, path):
    """The page's links as (file, fragment), after checking it loads with no console error."""
    page, errors = open_page(browser, path)
    links = page.eval_on_selector_all("a", "els => els.map(e => e.href)")
    marks = page.locator("mark").count()
    page.close()
    assert not errors, f"{path}: {errors}"
    targets = []
    for href in links:
        url = urlsplit(href)
        assert url.scheme == "file", f"{path}: {href} is not a file on disk"
        target = Path(unquote(url.path))
        assert target.is_file(), f"{path}: link {href} leads nowhere"
        targets.append(target)
    return targets, marks


def test_the_similarity_pages_load_with_every_link_and_no_console_error(browser, gradebook):
    targets, _ = _visit(browser, gradebook / "similarity.html")
    pairs = sorted({t for t in targets if t.parent.name == "similarity"})
    assert len(pairs) == 2  # disguised/original and from corpus/public-tracer
    for page in pairs:
        links, marks = _visit(browser, page)
        assert marks > 2  # the matched fragments, highlighted on both sides
        assert gradebook / "similarity.html" in links
    for student in (gradebook / "students").glob("*.html"):
        links, _ = _visit(browser, student)
        assert gradebook / "similarity.html" in links
