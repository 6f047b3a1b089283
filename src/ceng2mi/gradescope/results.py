"""Gradescope's ``results.json`` for one submission: one test per scene, the whole score, and the
build's failure where there is one. Only deciding what to say; ``grader`` runs things.

The fields are those of Gradescope's "Autograder Specifications", Output format
(https://gradescope-autograders.readthedocs.io/en/latest/specs/): top level ``score``,
``execution_time`` (seconds), ``output``, ``stdout_visibility``, ``extra_data``, ``tests``; per test
``name``, ``number``, ``score``, ``max_score``, ``status`` ("passed"/"failed"), ``output``,
``visibility`` (hidden, after_due_date, after_published, visible).
"""

VISIBILITIES = ("hidden", "after_due_date", "after_published", "visible")
# What a run's status says first in its test's output (as the gradebook's cells say it).
VERDICTS = {"pass": "PASS", "fail": "FAIL", "timed out": "TIMEOUT", "crashed": "CRASH",
            "no image": "NO IMAGE", "not built": "NOT BUILT"}
TRACER_OUTPUT_CHARS = 2000  # of a crashed tracer's stderr, shown to the student


def scene_test(number, scene, run, catalogue=None):
    """The test of one scene. scene: {"stem", "name", "points", "visibility"}; run: the run's
    result as grade's run job gives it (status, reason, stats, diagnosis, run)."""
    passed = run["status"] == "pass"
    return {"name": scene["name"], "number": str(number),
            "score": scene["points"] if passed else 0, "max_score": scene["points"],
            "status": "passed" if passed else "failed",
            "output": run_text(run, catalogue or {}), "visibility": scene["visibility"]}


def run_text(run, catalogue):
    """The verdict and its reason, the pixel counts, and the diagnosis, in words."""
    verdict = VERDICTS.get(run["status"], run["status"].upper())
    lines = [f"{verdict}: {run['reason']}"]
    stats = run.get("stats")
    if stats:
        lines.append(f"Pixels: {stats['pixels']} in all, {stats['identical']} identical, "
                     f"{stats['off_by_1']} off by 1, {stats['off_by_more']} off by more than 1; "
                     f"largest channel difference {stats['max_diff']}.")
    tail = ((run.get("run") or {}).get("stderr_tail") or "").strip()
    if run["status"] in ("crashed", "no image") and tail:
        lines.append("The end of what your Raytracer printed on stderr:\n"
                     + tail[-TRACER_OUTPUT_CHARS:])
    lines += diagnosis_lines(run.get("diagnosis"), catalogue)
    return "\n".join(lines) + "\n"


def diagnosis_lines(diagnosis, catalogue):
    if not diagnosis:
        return []
    if "unavailable" in diagnosis:
        return [f"Diagnosis: {diagnosis['unavailable']}."]
    head = f"Diagnosis: {diagnosis.get('verdict') or 'done'}"
    if diagnosis.get("differing"):
        head += (f": {diagnosis['unexplained']} of the {diagnosis['differing']} differing pixels "
                 f"unexplained")
    lines = [head + "."]
    for m in diagnosis.get("mistakes", ()):
        share = m.get("share")
        lines.append(_mistake_line(m["id"], None if share is None else
                                   f"{100 * share:.0f} % of the differing pixels", catalogue))
    for m in diagnosis.get("input_mistakes", ()):
        lines.append(_mistake_line(m["id"], "found by running your tracer on a changed scene",
                                   catalogue))
    if diagnosis.get("note"):
        lines.append(diagnosis["note"])
    return lines


def _mistake_line(mistake_id, how, catalogue):
    line = f"- {mistake_id}" + (f" ({how})" if how else "")
    if mistake_id in catalogue:
        line += f": {catalogue[mistake_id].summary} Fix: {catalogue[mistake_id].fix}"
    return line


def build_text(build):
    """The whole submission's ``output``: how the build went, make's output where it failed."""
    if build["status"] == "built":
        return f"Built with make: {build['reason']}.\n"
    text = f"The build failed ({build['status']}): {build['reason']}\n"
    if build.get("log"):
        text += "\nThe end of make's output:\n" + build["log"]
    return text


def results_json(build, tests, execution_s, isolation):
    """The whole results.json: the tests, their total as the score, the build's output."""
    return {"score": sum(t["score"] for t in tests),
            "execution_time": int(round(execution_s)),
            "output": build_text(build),
            "stdout_visibility": "hidden",
            "extra_data": {"isolation": isolation, "build_status": build["status"]},
            "tests": tests}


def grader_failure_json(error, execution_s):
    """What results.json says when the autograder itself failed (never the student's fault:
    Gradescope shows it, the score is 0 and the instructor can regrade)."""
    return {"score": 0, "execution_time": int(round(execution_s)),
            "output": f"The autograder failed: {type(error).__name__}: {error}. This is not "
                      f"your submission's fault; tell the course staff.\n",
            "stdout_visibility": "hidden", "tests": []}
