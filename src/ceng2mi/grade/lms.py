"""The grades as a course site imports them: Moodle's "Import grades from CSV" and Canvas's
gradebook CSV, written beside grades.csv (``grade --lms moodle --lms canvas``).

A submission is named by its folder or archive; the course site knows its students by other
names. ``--roster CSV`` maps one to the other: a header row, a ``submission`` column, and the
site's own columns under the site's own names (so the site's own export, with a ``submission``
column added, is a roster): Moodle's ``ID number``, ``Email address``, ``Username``; Canvas's
``Student``, ``ID``, ``SIS User ID``, ``SIS Login ID``, ``Section``. Without a ``submission``
column a submission is matched to the row one of whose identifiers is its name. Without a
roster the submission's name is the identifier (Moodle's username, Canvas's SIS Login ID).
What is missing (submissions not in the roster, students with no submission, rows without the
identifier) is left out of the files and said on stdout.
"""

import csv
import io
from dataclasses import dataclass, field
from pathlib import Path

from ..imageio import atomic_write
from ..scene.errors import UserError

SITES = ("moodle", "canvas")
SUBMISSION = "submission"
# Moodle identifies a user by one column ("Map from"), mapped to one of its user fields ("Map to"):
# the first of these the roster has.
MOODLE_IDS = (("ID number", "useridnumber"), ("Email address", "useremail"),
              ("Username", "username"))
CANVAS_COLUMNS = ("Student", "ID", "SIS User ID", "SIS Login ID", "Section")
DEFAULT_POINTS = 100.0


def add_arguments(parser):
    parser = parser.add_argument_group("course sites (Moodle, Canvas)")
    parser.add_argument("--lms", action="append", choices=SITES, default=[], metavar="SITE",
                        help="also write the grades as SITE imports them: moodle "
                             "(grades-moodle.csv) or canvas (grades-canvas.csv); repeatable")
    parser.add_argument("--roster", metavar="CSV",
                        help="maps submissions to the course site's students: a 'submission' "
                             "column and the site's own columns (docs/grade.md)")
    parser.add_argument("--lms-item", metavar="NAME", dest="lms_item",
                        help="the grade item (Moodle) or assignment (Canvas: 'Title (id)' for "
                             "an existing one) the grades go to (default: the gradebook's "
                             "folder name)")
    parser.add_argument("--lms-points", metavar="N", type=float, default=DEFAULT_POINTS,
                        dest="lms_points",
                        help="points of a submission that passes every scene (default "
                             "%(default)s)")


@dataclass
class Plan:
    """What to write, checked before grading starts."""

    sites: list
    item: str
    points: float
    students: dict = None  # submission -> {column: value}; None without a roster
    unmatched_roster: list = field(default_factory=list)  # rows no submission matched
    unmatched_submissions: list = field(default_factory=list)


def plan(args, submissions):
    """The LMS files to write for ``submissions`` (names), or None; UserError for bad usage."""
    if not args.lms:
        if args.roster:
            raise UserError("--roster maps submissions for --lms; give --lms moodle or canvas")
        return None
    if not args.lms_points > 0:
        raise UserError(f"--lms-points must be positive, found {args.lms_points:g}")
    item = args.lms_item or Path(args.output).resolve().name
    result = Plan(sorted(set(args.lms), key=SITES.index), item, args.lms_points)
    if args.roster:
        rows = read_roster(Path(args.roster))
        result.students, result.unmatched_roster = match(rows, sorted(submissions),
                                                         args.roster)
        result.unmatched_submissions = [s for s in sorted(submissions)
                                        if s not in result.students]
    return result


def read_roster(path):
    """[(line, {column: value})]: the roster's rows, columns named as the header names them
    (case and spaces as our names have them); a Canvas export's "Points Possible" row skipped."""
    try:
        text = path.read_text(encoding="utf-8-sig")
    except (OSError, UnicodeDecodeError) as e:
        raise UserError(f"{path}: cannot read the roster: {e}") from None
    reader = csv.reader(io.StringIO(text))
    header = next(reader, None)
    known = {c.lower(): c for c in (SUBMISSION, *CANVAS_COLUMNS, *(m for m, _ in MOODLE_IDS))}
    if not header:
        raise UserError(f"{path}: empty roster (a header row is needed)")
    names = [known.get(h.strip().lower(), h.strip()) for h in header]
    if not set(names) & set(known.values()):
        raise UserError(f"{path}:1: no known column (submission, ID number, Email address, "
                        f"Username, Student, ID, SIS User ID, SIS Login ID, Section)")
    rows = []
    for values in reader:
        if not any(v.strip() for v in values) or values[0].strip() == "Points Possible":
            continue
        if len(values) > len(names):
            raise UserError(f"{path}:{reader.line_num}: {len(values)} fields, the header has "
                            f"{len(names)}")
        rows.append((reader.line_num, {n: v.strip() for n, v in zip(names, values)}))
    return rows


def match(rows, submissions, path):
    """({submission: row}, [rows no submission matched]); a submission two rows claim, or a
    row naming a submission twice over, is an error."""
    by_row, claimed = {}, {}
    for line, row in rows:
        if SUBMISSION in row:
            names = [row[SUBMISSION]] if row[SUBMISSION] in submissions else []
        else:
            ids = _identifiers(row)
            names = [s for s in submissions if s.lower() in ids]
        for name in names:
            if name in claimed:
                raise UserError(f"{path}:{line}: submission {name} is also line "
                                f"{claimed[name]}'s")
            claimed[name] = line
            by_row[name] = row
    unmatched = [row for line, row in rows if line not in claimed.values()]
    return by_row, unmatched


def _identifiers(row):
    ids = {row.get(c, "").lower() for c in ("ID number", "Username", "Email address",
                                            "SIS User ID", "SIS Login ID", "ID")}
    email = row.get("Email address", "")
    if "@" in email:
        ids.add(email.split("@")[0].lower())
    return ids - {""}


# ---- writing --------------------------------------------------------------------------------

def write(out, rows, plan):
    """Write each site's CSV into the gradebook ``out`` from the gradebook's student rows, and
    return the lines that say what is missing (printed by the command)."""
    notes = []
    if plan.students is None:
        notes.append("no --roster: each student is the submission's name (Moodle: Username, "
                     "Canvas: SIS Login ID)")
    else:
        notes += _missing("submissions not in the roster, left out", plan.unmatched_submissions)
        notes += _missing("roster students without a submission, no grade written",
                          [_who(r) for r in plan.unmatched_roster])
    graded = [r for r in rows if plan.students is None or r["name"] in plan.students]
    for site in plan.sites:
        text, site_notes = (moodle_csv if site == "moodle" else canvas_csv)(graded, plan)
        path = Path(out) / f"grades-{site}.csv"
        _write_text(path, text)
        notes += [f"{site}: {path}"] + [f"{site}: {n}" for n in site_notes]
    return notes


def moodle_csv(rows, plan):
    """Moodle's grade import: the identifier column, the grade and its feedback."""
    column, field_name = _moodle_id(plan)
    buffer, notes, blank = io.StringIO(), [], []
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow((column, plan.item, f"{plan.item} feedback"))
    for r in rows:
        value = r["name"] if plan.students is None else plan.students[r["name"]].get(column, "")
        if not value:
            blank.append(r["name"])
            continue
        writer.writerow((value, _points(r, plan), feedback(r)))
    notes.append(f"map '{column}' to {field_name}, '{plan.item}' to the grade item and "
                 f"'{plan.item} feedback' to its feedback")
    notes += _missing(f"students without {column} in the roster, left out", blank)
    return buffer.getvalue(), notes


def _moodle_id(plan):
    if plan.students is None:
        return "Username", "username"
    have = {c for row in [*plan.students.values(), *plan.unmatched_roster] for c in row}
    return next(((c, f) for c, f in MOODLE_IDS if c in have), MOODLE_IDS[-1])


def canvas_csv(rows, plan):
    """Canvas's gradebook CSV: its five student columns, the assignment, and the Points
    Possible row (the points of an assignment the import creates)."""
    buffer, blank = io.StringIO(), []
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow((*CANVAS_COLUMNS, plan.item))
    writer.writerow(("Points Possible", "", "", "", "", f"{plan.points:g}"))
    for r in rows:
        if plan.students is None:
            who = {"Student": r["name"], "SIS Login ID": r["name"]}
        else:
            who = plan.students[r["name"]]
            if not any(who.get(c) for c in ("ID", "SIS User ID", "SIS Login ID")):
                blank.append(r["name"])  # Canvas finds a student by one of these
                continue
        writer.writerow((*(who.get(c, "") for c in CANVAS_COLUMNS), _points(r, plan)))
    notes = _missing("students without ID, SIS User ID or SIS Login ID in the roster, left out",
                     blank)
    return buffer.getvalue(), notes


def feedback(row):
    """One line a student reads on the course site: what passed, what did not and why."""
    if row["build_status"] != "built":
        return f"{row['build_status']}: {row['build_reason']}; no scene ran"
    cells = ", ".join(f"{c['scene']} {c['label']}" for c in row["cells"])
    return f"{row['passed']} of {row['total']} scenes pass: {cells}"


def _points(row, plan):
    return f"{plan.points * row['passed'] / row['total'] if row['total'] else 0.0:.2f}"


def _who(row):
    return next((row[c] for c in (SUBMISSION, "Student", "Email address", "ID number",
                                  "Username", "SIS Login ID", "SIS User ID", "ID")
                 if row.get(c)), "(a row with no name)")


def _missing(what, names):
    return [f"{len(names)} {what}: {', '.join(names)}"] if names else []


def _write_text(path, text):
    atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))
