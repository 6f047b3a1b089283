"""``grade --lms moodle|canvas``: the graded test class (conftest's ``graded_class``) written as
Moodle's and Canvas's grade imports, with rosters in each site's own export format; every
expected row is written out by hand from the class's planted scores (grade_class.py)."""

import csv
import shutil

import pytest

from grade_class import grade

# Canvas's gradebook export (its five student columns and the Points Possible row), with the
# submission column added.
CANVAS_ROSTER = """Student,ID,SIS User ID,SIS Login ID,Section,submission
    Points Possible,,,,,
"Yılmaz, Ayşe",101,e100001,ayilmaz,CENG477-1,correct-folder
"Demir, Can",102,e100002,cdemir,CENG477-1,rounds
"Kaya, Deniz",103,e100003,dkaya,CENG477-2,no-build
"Öztürk, Ece",104,e100004,eozturk,CENG477-2,
"""
# Moodle's "plain text file" export columns, no submission column: matched by the email's name.
MOODLE_ROSTER = """First name,Last name,ID number,Institution,Department,Email address
Ayşe,Yılmaz,2000001,METU,CENG,correct-zip@metu.edu.tr
Bora,Ak,2000002,METU,CENG,rounds-black-miss@metu.edu.tr
Cem,Su,,METU,CENG,hangs@metu.edu.tr
Dila,Er,2000004,METU,CENG,dila@metu.edu.tr
"""


@pytest.fixture
def regrade(graded_class, ceng2mi_cmd, tmp_path):
    """grade again into a copy of the graded class's gradebook (nothing runs: a resume), with
    the given options; returns (process, gradebook)."""
    submissions, scenes, out, _ = graded_class
    copy = tmp_path / "gradebook"
    shutil.copytree(out, copy)

    def run(*options, roster=None):
        extra = list(options)
        if roster is not None:
            (tmp_path / "roster.csv").write_text(roster, encoding="utf-8")
            extra += ["--roster", str(tmp_path / "roster.csv")]
        return grade(ceng2mi_cmd, submissions, scenes, copy, *extra), copy
    return run


def _rows(path):
    with open(path, newline="", encoding="utf-8") as f:
        return list(csv.reader(f))


@pytest.mark.slow  # the graded class, then a grade again with --lms (48 s)
def test_canvas_gradebook_csv_from_a_canvas_roster(regrade):
    proc, out = regrade("--lms", "canvas", "--lms-item", "Homework 1 (4711)",
                        "--lms-points", "50", roster=CANVAS_ROSTER)
    assert proc.returncode == 0, proc.stderr
    assert _rows(out / "grades-canvas.csv") == [
        ["Student", "ID", "SIS User ID", "SIS Login ID", "Section", "Homework 1 (4711)"],
        ["Points Possible", "", "", "", "", "50"],
        ["Yılmaz, Ayşe", "101", "e100001", "ayilmaz", "CENG477-1", "50.00"],  # correct-folder
        ["Kaya, Deniz", "103", "e100003", "dkaya", "CENG477-2", "0.00"],  # no-build
        ["Demir, Can", "102", "e100002", "cdemir", "CENG477-1", "0.00"],  # rounds
    ]
    assert ("6 submissions not in the roster, left out: correct-tgz, correct-zip, crashes, "
            "hangs, other-name, rounds-black-miss") in proc.stdout
    assert ("1 roster students without a submission, no grade written: Öztürk, Ece"
            in proc.stdout)
    assert not (out / "grades-moodle.csv").exists()


@pytest.mark.slow  # the graded class, then a grade again with --lms (48 s)
def test_moodle_import_csv_from_a_moodle_roster(regrade):
    proc, out = regrade("--lms", "moodle", "--lms-item", "Homework 1", roster=MOODLE_ROSTER)
    assert proc.returncode == 0, proc.stderr
    assert _rows(out / "grades-moodle.csv") == [
        ["ID number", "Homework 1", "Homework 1 feedback"],
        ["2000001", "100.00", "2 of 2 scenes pass: sphere.txt PASS, mirror.txt PASS"],
        ["2000002", "0.00", "0 of 2 scenes pass: sphere.txt FAIL, mirror.txt FAIL"],
    ]
    assert "moodle: map 'ID number' to useridnumber" in proc.stdout
    assert "moodle: 1 students without ID number in the roster, left out: hangs" in proc.stdout
    assert "1 roster students without a submission, no grade written: dila@metu.edu.tr" \
        in proc.stdout


@pytest.mark.slow  # the graded class, then a grade again with --lms (48 s)
def test_both_sites_without_a_roster(regrade):
    proc, out = regrade("--lms", "moodle", "--lms", "canvas")
    assert proc.returncode == 0, proc.stderr
    assert "no --roster: each student is the submission's name" in proc.stdout
    moodle, canvas = _rows(out / "grades-moodle.csv"), _rows(out / "grades-canvas.csv")
    assert moodle[0] == ["Username", "gradebook", "gradebook feedback"]  # the folder's name
    assert [r[:2] for r in moodle[1:]] == [
        ["correct-folder", "100.00"], ["correct-tgz", "100.00"], ["correct-zip", "100.00"],
        ["crashes", "0.00"], ["hangs", "0.00"], ["no-build", "0.00"],
        ["other-name", "100.00"], ["rounds", "0.00"], ["rounds-black-miss", "0.00"]]
    no_build = dict((r[0], r[2]) for r in moodle[1:])["no-build"]
    assert no_build.startswith("build failed: make failed") and no_build.endswith("no scene ran")
    assert canvas[2] == ["correct-folder", "", "", "correct-folder", "", "100.00"]
    assert len(canvas) == 2 + 9
    # grades.csv, the gradebook's own, is unchanged beside them.
    assert _rows(out / "grades.csv")[0] == ["student", "scenes_passed", "scenes_total",
                                           "score_pct", "status"]


@pytest.mark.parametrize("options, roster, message", [
    (["--roster", "ROSTER"], "submission\ncorrect-zip\n", "--roster maps submissions for --lms"),
    (["--lms", "canvas"], "submission,Student\ncorrect-zip,A\ncorrect-zip,B\n",
     "roster.csv:3: submission correct-zip is also line 2's"),
    (["--lms", "canvas"], "name,mail\na,b\n", "roster.csv:1: no known column"),
])
@pytest.mark.slow  # the graded class (one grade of 9 students, 44 s cold, shared)
def test_bad_roster_usage_is_one_line_before_anything_runs(graded_class, ceng2mi_cmd, tmp_path,
                                                           options, roster, message):
    submissions, scenes, _, _ = graded_class
    (tmp_path / "roster.csv").write_text(roster)
    options = [str(tmp_path / "roster.csv") if o == "ROSTER" else o for o in options]
    if "--roster" not in options:
        options += ["--roster", str(tmp_path / "roster.csv")]
    out = tmp_path / "new-gradebook"
    proc = grade(ceng2mi_cmd, submissions, scenes, out, *options)
    assert proc.returncode == 2, proc.stderr
    assert message in proc.stderr and len(proc.stderr.strip().splitlines()) == 1
    assert not out.exists()
