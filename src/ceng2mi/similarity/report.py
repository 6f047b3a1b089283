"""The similarity report: similarity.csv (one row per compared pair), similarity.html (the
pairs ranked, and what was skipped or set aside in each submission) and a page per flagged pair
with the matched fragments side by side. Evidence for a person to judge, never a verdict.

Static pages with relative links, no clock in them: the same class gives the same files.
"""

import csv
import io
from pathlib import Path

from jinja2 import Environment, PackageLoader, select_autoescape

from ..imageio import atomic_write
from .vendored import summary

CSV_COLUMNS = ("a", "b", "similarity", "flagged")
TABLE_ROWS = 300  # pairs shown in similarity.html beyond the flagged ones; the CSV has all


def write_report(out, result, student_page=None):
    """Write the report into the folder ``out``. ``student_page(name)``: the href (from
    ``out``) of a student's own page, where there is one (a gradebook's)."""
    out = Path(out)
    (out / "similarity").mkdir(parents=True, exist_ok=True)
    for old in (out / "similarity").glob("pair-*.html"):
        old.unlink()  # a new threshold flags other pairs
    env = Environment(loader=PackageLoader("ceng2mi.similarity", "templates"),
                      autoescape=select_autoescape(default=True), trim_blocks=True,
                      lstrip_blocks=True)
    link = student_page or (lambda name: None)
    flagged = [p for p in result.pairs if p.flagged]
    shown = flagged + [p for p in result.pairs if not p.flagged][:TABLE_ROWS]
    subs = [{"name": s.name, "files": len(s.files), "lines": s.lines, "reason": s.reason,
             "skipped": s.skipped, "libraries": summary(s.vendored), "page": link(s.name)}
            for s in result.submissions]
    _write(out / "similarity.csv", pairs_csv(result.pairs))
    _write(out / "similarity.html", env.get_template("similarity.html").render(
        result=result, pairs=shown, flagged=flagged, link=link,
        in_gradebook=student_page is not None,
        noted=[s for s in subs if s["reason"] or s["skipped"] or s["libraries"]]))
    for pair in flagged:
        _write(out / pair.page, env.get_template("pair.html").render(
            pair=pair, result=result, link=link))


def student_pairs(result):
    """{submission: [{"other", "similarity", "page"}]}: the flagged pairs each one is in, most
    similar first (page relative to the report's folder)."""
    found = {s.name: [] for s in result.submissions}
    for p in result.pairs:
        if p.flagged:
            found[p.a].append({"other": p.b, "similarity": p.similarity, "page": p.page})
            found[p.b].append({"other": p.a, "similarity": p.similarity, "page": p.page})
    return found


def pairs_csv(pairs):
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(CSV_COLUMNS)
    for p in pairs:
        writer.writerow((p.a, p.b, f"{p.similarity:.4f}", "yes" if p.flagged else "no"))
    return buffer.getvalue()


def _write(path, text):
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
