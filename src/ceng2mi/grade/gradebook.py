"""The gradebook: grades.csv, index.html, a page per student, their pictures and logs.

Everything comes from the database and the images the jobs left on disk, in a fixed order
(students by name, scenes in the command line's), with no clock in it: a grade resumed after a
kill writes the same files as one that ran straight through. The pages are static files with
relative links, opened from disk with no server.
"""

import csv
import io
from collections import Counter
from pathlib import Path

from jinja2 import Environment, PackageLoader, select_autoescape

from ..compare import image_diff
from ..imageio import atomic_write, read_ppm, write_png

CSV_COLUMNS = ("student", "scenes_passed", "scenes_total", "score_pct", "status")
# What a run's status says in a cell, and the CSS class that colours it.
VERDICTS = {"pass": ("PASS", "pass"), "fail": ("FAIL", "fail"), "timed out": ("TIMEOUT", "bad"),
            "crashed": ("CRASH", "bad"), "no image": ("NO IMAGE", "bad"),
            "not built": ("NOT BUILT", "bad"), "worker lost": ("LOST", "bad")}


def write_gradebook(out, scenes, students, builds, runs, expected, limits="", similarity=None):
    """Write the gradebook into ``out``.

    scenes: [(stem, scene file name)] in order; students: names; builds: {student: row};
    runs: {(student, stem): row}; expected: {stem: ceng2mi's PPM path}; limits: the grader's
    line on what held the sandbox's limits (Sandbox.probe().describe()); similarity: None, or
    {student: [{"other", "similarity", "page"}]}, the flagged pairs each is in.
    """
    out = Path(out)
    for sub in ("students", "logs", "img/expected"):
        (out / sub).mkdir(parents=True, exist_ok=True)
    # A job killed with its worker mid-picture leaves atomic_write's hidden temporary file;
    # the job ran again and wrote the picture itself.
    for leftover in (out / "img").rglob(".*"):
        if leftover.is_file():
            leftover.unlink()
    expected_images = {stem: read_ppm(path) for stem, path in expected.items()}
    for stem, image in expected_images.items():
        _png(out / "img" / "expected" / f"{stem}.png", image)
        _png(out / "img" / "expected" / f"{stem}-thumb.png", thumbnail(image))
    rows = [_student_row(out, name, scenes, builds.get(name), runs, expected_images)
            for name in sorted(students)]
    for row in rows:
        row["similar"] = None if similarity is None else similarity.get(row["name"], [])
    env = Environment(loader=PackageLoader("ceng2mi.grade", "templates"),
                      autoescape=select_autoescape(default=True), trim_blocks=True,
                      lstrip_blocks=True)
    scene_list = [{"stem": stem, "name": name} for stem, name in scenes]
    catalogue = _catalogue()
    for row in rows:
        _write_text(out / "logs" / f"{row['name']}-build.txt", row["log"])
        html = env.get_template("student.html").render(student=row, scenes=scene_list,
                                                       catalogue=catalogue)
        _write_text(out / "students" / f"{row['name']}.html", html)
    summary = mistake_summary(rows)
    html = env.get_template("index.html").render(students=rows, scenes=scene_list,
                                                 summary=summary, catalogue=catalogue,
                                                 limits=limits,
                                                 similarity=similarity is not None)
    _write_text(out / "index.html", html)
    _write_text(out / "grades.csv", grades_csv(rows))
    return rows


def _student_row(out, name, scenes, build, runs, expected_images):
    build = build or {"status": "not graded", "reason": "", "log": ""}
    cells = []
    for stem, scene_name in scenes:
        run = runs.get((name, stem)) or {"status": "not run", "reason": "", "stats": None,
                                         "diagnosis": None, "run": None, "image": None}
        label, css = VERDICTS.get(run["status"], (run["status"].upper(), "bad"))
        cell = {"stem": stem, "scene": scene_name, "status": run["status"], "label": label,
                "css": css, "reason": run["reason"], "stats": run["stats"],
                "diagnosis": run["diagnosis"], "findings": _findings(run["diagnosis"]),
                # The data as diagnose gave it, less the scene's path (the page names the scene;
                # the path would make one class graded in two folders differ).
                "diagnosis_data": {k: v for k, v in (run["diagnosis"] or {}).items()
                                   if k != "scene"},
                "rules": _checkup_rules(out, name, run["diagnosis"]),
                "run": run["run"] or {}, "images": {}}
        image = out / "work" / name / run["image"] if run.get("image") else None
        if image and image.is_file():
            theirs = read_ppm(image)
            cell["images"] = run_images(out, name, stem, theirs, expected_images[stem],
                                        heatmap_title(name, scene_name),
                                        run["status"] != "pass")
            # Small test scenes are shown enlarged, pixel for pixel (CSS pixelated).
            cell["zoom"] = max(1, 320 // theirs.shape[1])
            cell["width"] = theirs.shape[1]
        cells.append(cell)
    passed = sum(c["status"] == "pass" for c in cells)
    return {"name": name, "build_status": build["status"], "build_reason": build["reason"],
            "log": build["log"] or "(make printed nothing)\n", "cells": cells,
            "passed": passed, "total": len(cells),
            "score": round(100.0 * passed / len(cells), 1) if cells else 0.0}


THUMB_WIDTH = 96  # pixels: the index shows a whole class of them
# A folder, not a name prefix: no scene's pictures (img/students/NAME/STEM*.png) can take it.
CHECKUP_PICTURES = "img/students/{student}/checkup"


def run_images(out, student, stem, theirs, ours, title, failed):
    """The pictures of one run, written where missing (a run job writes them on its worker;
    a finished run's image never changes): the thumbnail, and for a failed run the student's
    image and, at the right size, compare's heat map and mask. A passing image is within
    tolerance of ceng2mi's, which the page shows instead: its PNG was 0.2 s of an 800x800
    run. {kind: path relative to out}."""
    base = f"img/students/{student}/{stem}"  # not img/expected/: a student may be "expected"
    images = {"thumb": f"{base}-thumb.png"}
    if failed:
        images["image"] = f"{base}.png"
    if failed and ours.shape == theirs.shape:
        images.update(heatmap=f"{base}-heatmap.png", mask=f"{base}-mask.png")
    (out / "img" / "students" / student).mkdir(parents=True, exist_ok=True)
    _png(out / images["thumb"], thumbnail(theirs))
    if failed:
        _png(out / images["image"], theirs)
    if "heatmap" in images and not (out / images["heatmap"]).is_file():
        image_diff.write_heatmap(out / images["heatmap"], ours, theirs, title)
    if "mask" in images:
        _png(out / images["mask"], image_diff.mask_off_by_more(ours, theirs))
    return images


def checkup_folder(out, student):
    """Where a run job writes the check-up's pictures of a student's tracer."""
    return Path(out) / CHECKUP_PICTURES.format(student=student)


def _checkup_rules(out, student, diagnosis):
    """The check-up's findings of a Diagnosis JSON, each with its picture's path relative to
    out, or None where the job made none (no image of its probe)."""
    if not diagnosis or "unavailable" in diagnosis:
        return []
    rules = []
    for f in diagnosis.get("rules", ()):
        name = f.get("measured", {}).get("picture")
        path = f"{CHECKUP_PICTURES.format(student=student)}/{name}" if name else None
        rules.append({**f, "picture": path if path and (out / path).is_file() else None})
    return rules


def heatmap_title(student, scene_name):
    return f"{student}, {scene_name}: |student - ceng2mi|"


def thumbnail(image):
    """Every k-th pixel, k the smallest step that fits THUMB_WIDTH (nearest neighbour: the
    thumbnail shows pixels the tracer wrote, not blends of them)."""
    step = max(1, -(-image.shape[1] // THUMB_WIDTH))
    return image[::step, ::step]


def _png(path, image):
    if not path.is_file():
        write_png(path, image)


def _findings(diagnosis):
    """[(mistake id, share of the differing pixels or None)] from a Diagnosis JSON: the image
    mistakes, then the input-side ones."""
    if not diagnosis or "unavailable" in diagnosis:
        return []
    found = [(m["id"], m.get("share")) for m in diagnosis.get("mistakes", ())]
    return found + [(m["id"], None) for m in diagnosis.get("input_mistakes", ())]


def _catalogue():
    """{mistake id: Mistake} from the diagnose catalogue, for what each id means and its fix;
    {} where it is not installed (the pages then show the ids alone)."""
    try:
        from ..diagnose.catalogue import CATALOGUE
    except ImportError:
        return {}
    return CATALOGUE


def mistake_summary(rows):
    """The commonest problems across the class: [(problem, students, runs)], most students
    first: diagnosed mistakes, and what kept a run from being compared at all."""
    students, runs = Counter(), Counter()
    for row in rows:
        seen = set()
        if row["build_status"] not in ("built", "not graded"):
            seen.add(row["build_status"])
        for cell in row["cells"]:
            problems = [m for m, _ in cell["findings"]]
            if cell["status"] == "not built":
                problems.append(row["build_status"])
            elif cell["status"] not in ("pass", "fail", "not run"):
                problems.append(cell["status"])
            elif cell["status"] == "fail" and not problems:
                problems.append("fails, not diagnosed")
            for p in problems:
                runs[p] += 1
                seen.add(p)
        students.update(seen)
    return sorted(((p, students[p], runs[p]) for p in students), key=lambda t: (-t[1], t[0]))


def grades_csv(rows):
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for r in rows:
        writer.writerow((r["name"], r["passed"], r["total"], f"{r['score']:.1f}",
                         r["build_status"]))
    return buffer.getvalue()


def _write_text(path, text):
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
