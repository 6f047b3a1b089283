"""``ceng2mi similarity`` on a class written for it (tests/similarity/classroom.py), with the
real detector (copydetect in its own process) on real code: our tracer and disguised copies,
independent solutions, a corpus, a template, a vendored library and submissions that cannot be
compared."""

import csv
import re
import subprocess
import sys
from html import unescape
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(REPO / "tests" / "similarity"))

import classroom  # noqa: E402
from disguise import DISGUISES  # noqa: E402

INDEPENDENT = ["original", "procedural", "objects", "corpus:public-tracer"]


def similarity(cmd, submissions, out, *extra):
    return subprocess.run([*cmd, "similarity", str(submissions), "-o", str(out), *map(str, extra)],
                          capture_output=True, text=True, timeout=600)


def read_csv(out):
    with open(out / "similarity.csv", newline="") as f:
        return {(r["a"], r["b"]): r for r in csv.DictReader(f)}


def pair(rows, a, b):
    return rows.get((a, b)) or rows[b, a]


@pytest.fixture(scope="module")
def compared(tmp_path_factory, ceng2mi_cmd):
    """The class compared once, with the corpus: (root, report folder, CSV rows, stderr)."""
    root = tmp_path_factory.mktemp("similarity")
    subs, corpus = classroom.write_class(root)
    out = root / "report"
    proc = similarity(ceng2mi_cmd, subs, out, "--corpus", corpus)
    assert proc.returncode == 0, proc.stderr
    return root, out, read_csv(out), proc.stdout


@pytest.mark.parametrize("disguise", sorted(DISGUISES))
def test_a_disguised_copy_is_flagged_against_its_original(compared, disguise):
    _, _, rows, _ = compared
    row = pair(rows, "original", disguise)
    assert row["flagged"] == "yes" and float(row["similarity"]) > 0.9, row


def test_independent_solutions_are_not_flagged(compared):
    _, _, rows, _ = compared
    for i, a in enumerate(INDEPENDENT):
        for b in INDEPENDENT[i + 1:]:
            row = pair(rows, a, b)
            assert row["flagged"] == "no" and float(row["similarity"]) < 0.2, row


def test_a_copy_of_a_corpus_entry_is_flagged_and_the_corpus_is_not_compared_with_itself(compared):
    _, _, rows, _ = compared
    assert pair(rows, "from-corpus", "corpus:public-tracer")["flagged"] == "yes"
    assert not [k for k in rows if k[0].startswith("corpus:") and k[1].startswith("corpus:")]
    assert all(not k[0].startswith("corpus:") for k in rows)  # the class member comes first
    flagged_with_corpus = {k for k, r in rows.items() if r["flagged"] == "yes"
                           and "corpus:public-tracer" in k}
    assert flagged_with_corpus == {("from-corpus", "corpus:public-tracer")}


def test_students_sharing_only_a_vendored_eigen_are_not_flagged(compared):
    _, out, rows, _ = compared
    assert pair(rows, "eigen-a", "eigen-b")["flagged"] == "no"
    # The same code outside any library is flagged: it is the recognition that keeps it out.
    assert pair(rows, "shares-code-a", "shares-code-b")["flagged"] == "yes"
    notes = _notes(out)
    assert "Eigen (3 files, e.g. Eigen/Dense)" in notes["eigen-a"], notes["eigen-a"]
    assert "Eigen (4 files, e.g. Eigen/Dense)" in notes["eigen-b"], notes["eigen-b"]


def test_submissions_that_cannot_be_compared_get_a_reason(compared):
    _, out, rows, _ = compared
    notes = _notes(out)
    assert "no C or C++ source files" in notes["no-cpp"]
    assert "empty: no files" in notes["empty"]
    assert f"table.cpp: {classroom.HUGE_BYTES} bytes, more than" in notes["huge"]
    assert "blob.cpp: binary" in notes["odd-files"]
    assert "latin1.cpp: not UTF-8" in notes["odd-files"]
    assert "leak.cpp: a link, not followed" in notes["odd-files"]
    assert "others: a link, not followed" in notes["odd-files"]
    assert "../escape.cpp: a path outside the submission" in notes["hostile"]
    assert "src/secret.cpp: a link, not followed" in notes["hostile"]
    compared_names = {n for k in rows for n in k}
    assert {"huge", "odd-files", "hostile"} <= compared_names  # their other files are compared
    assert not {"no-cpp", "empty"} & compared_names


def test_a_flagged_pair_shows_its_fragments_with_files_and_lines(compared):
    root, out, rows, _ = compared
    page = _page_of(out, "original", "merged-split")
    html = page.read_text()
    heads = re.findall(r"<h3>([^:<]+): ([^,<]+), lines (\d+)-(\d+)</h3>", html)
    assert len(heads) >= 10 and len(heads) % 2 == 0
    sides = html.split('<div class="side">')[1:]
    for (who, path, first, last), side in zip(heads, sides):
        source = (root / "submissions" / who / path).read_text().splitlines()
        numbered = re.findall(r'<span class="n">(\d+)</span>(.*)', side)
        assert int(numbered[0][0]) == int(first) and int(numbered[-1][0]) == int(last)
        for n, text in numbered:  # every line shown is that line of that file
            assert unescape(re.sub(r"</?mark>", "", text)) == source[int(n) - 1]
        assert "<mark>" in side
    # Across the fragments, both files of the merged-and-split copy appear.
    assert {p for w, p, _, _ in heads if w == "merged-split"} == {"raytracer.cpp",
                                                                  "raytracer_part2.cpp"}


@pytest.mark.slow  # three runs of the detector: 32 s at load 15
def test_the_template_is_subtracted(tmp_path, ceng2mi_cmd):
    root = tmp_path
    template, given = classroom.write_template_class(root)
    plain = similarity(ceng2mi_cmd, given, root / "plain")
    assert plain.returncode == 0, plain.stderr
    assert all(r["flagged"] == "yes" for r in read_csv(root / "plain").values())
    based = similarity(ceng2mi_cmd, given, root / "based", "--template", template)
    again = similarity(ceng2mi_cmd, given, root / "again", "--template", template)
    assert based.returncode == 0, based.stderr
    rows = read_csv(root / "based")
    assert len(rows) == 3 and all(r["flagged"] == "no" for r in rows.values()), rows
    # No clock and a fixed hash seed: the same class gives the same report.
    for name in ("similarity.csv", "similarity.html"):
        assert (root / "based" / name).read_bytes() == (root / "again" / name).read_bytes()


@pytest.mark.parametrize("extra, message", [
    (["--corpus", "/nonexistent"], "--corpus /nonexistent: not a folder"),
    (["--threshold", "0"], "must be in (0, 1]"),
    (["--template", "/nonexistent"], "--template /nonexistent: no such folder"),
])
def test_bad_usage_is_one_line_and_writes_nothing(tmp_path, ceng2mi_cmd, extra, message):
    (tmp_path / "subs" / "a").mkdir(parents=True)
    proc = similarity(ceng2mi_cmd, tmp_path / "subs", tmp_path / "out", *extra)
    assert proc.returncode == 2 and message in proc.stderr, proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and not (tmp_path / "out").exists()


def _notes(out):
    """{submission: the text of its row in similarity.html's table of what was left out}."""
    html = (out / "similarity.html").read_text()
    table = html.split('id="notes"')[1].split("</table>")[0]
    rows = {}
    for row in table.split("<tr>")[2:]:
        cells = re.findall(r"<td>(.*?)</td>", row, re.S)
        rows[unescape(re.sub("<[^>]+>", " ", cells[0])).strip()] = unescape(
            re.sub("<[^>]+>", " ", " ".join(cells[1:])))
    return rows


def _page_of(out, a, b):
    html = (out / "similarity.html").read_text()
    for row in html.split("<tr>"):
        if f"<td>{a}</td>" in row and f"<td>{b}</td>" in row or \
                f"<td>{b}</td>" in row and f"<td>{a}</td>" in row:
            return out / re.search(r'href="(similarity/pair-\d+\.html)"', row).group(1)
    raise AssertionError(f"no row for {a}, {b}")


@pytest.mark.parametrize("limit, value, message", [
    ("TIMEOUT_S", 0.2, "ran past its 0.2 s limit"),
    ("MEMORY_BYTES", 64 << 20, "failed (exit status 1; a MemoryError means past its 64 MiB"),
])
def test_the_detectors_process_is_held_to_its_limits(monkeypatch, limit, value, message):
    from ceng2mi.similarity import detect
    from ceng2mi.similarity.sources import SourceFile, Submission

    monkeypatch.setattr(detect, limit, value)
    docs = {n: detect.Document(Submission(n, [SourceFile("a.cpp", "int main() { return 0; }")]))
            for n in ("a", "b")}
    with pytest.raises(detect.DetectorError, match=re.escape(message)):
        detect.run_engine(docs, "", [("a", "b")], 0.3)


@pytest.mark.slow  # builds a wheel
def test_the_wheel_carries_the_similarity_templates(tmp_path):
    import zipfile

    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                           str(tmp_path), str(REPO)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr
    names = zipfile.ZipFile(next(tmp_path.glob("ceng2mi-*.whl"))).namelist()
    for template in ("base.html", "similarity.html", "pair.html"):
        assert f"ceng2mi/similarity/templates/{template}" in names
    assert "ceng2mi/similarity/engine.py" in names
