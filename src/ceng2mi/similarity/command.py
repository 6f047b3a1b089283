"""``ceng2mi similarity SUBMISSIONS [--corpus DIR]... [--template DIR] -o OUT``: how alike the
class's C/C++ sources are, without grading; ``ceng2mi grade --similarity`` takes the same
options (``add_grade_arguments``) and writes the report into the gradebook.
"""

import sys
from pathlib import Path

from ..scene.errors import UserError, make_output_folder
from . import detect
from .report import student_pairs, write_report  # noqa: F401 (grade's, through here)


def add_arguments(parser):
    parser.add_argument("submissions", metavar="SUBMISSIONS",
                        help="folder with one folder, .zip, .tar or .tar.gz per student")
    parser.add_argument("-o", "--output", required=True, metavar="OUT",
                        help="the report's folder (created): similarity.csv, similarity.html")
    _shared(parser, "--threshold")


def add_grade_arguments(parser):
    parser.add_argument("--similarity", action="store_true",
                        help="also compare the submissions' C/C++ code with each other and "
                             "the corpus: GRADEBOOK/similarity.csv and similarity.html")
    _shared(parser, "--similarity-threshold")


def _shared(parser, threshold_flag):
    # dests prefixed: grade's namespace holds other helpers' options too
    parser.add_argument("--corpus", action="append", default=[], metavar="DIR",
                        dest="similarity_corpus",
                        help="known code: one folder or archive per previous-year solution "
                             "or public tracer in DIR (repeatable), compared with the class")
    parser.add_argument("--template", metavar="DIR", dest="similarity_template",
                        help="code every student was given (a folder or archive): subtracted")
    parser.add_argument(threshold_flag, dest="similarity_threshold", type=float, metavar="X",
                        default=detect.DEFAULT_THRESHOLD,
                        help="flag a pair whose similarity (0-1) is at least X "
                             "(default %(default)s; docs/similarity.md says why)")


def check(args):
    """UserError for options that cannot work, before anything runs or is written."""
    if not 0 < args.similarity_threshold <= 1:
        raise UserError(f"similarity threshold {args.similarity_threshold:g}: must be in (0, 1]")
    for folder in args.similarity_corpus:
        if not Path(folder).is_dir():
            raise UserError(f"--corpus {folder}: not a folder")
    if args.similarity_template and not Path(args.similarity_template).exists():
        raise UserError(f"--template {args.similarity_template}: no such folder or archive")


def check_grade(args):
    """check(), for grade's options: --corpus and the others only with --similarity."""
    if not args.similarity:
        options = (("--corpus", args.similarity_corpus),
                   ("--template", args.similarity_template),
                   ("--similarity-threshold",
                    args.similarity_threshold != detect.DEFAULT_THRESHOLD))
        given = [flag for flag, value in options if value]
        if given:
            raise UserError(f"{given[0]} is an option of --similarity, which is not given")
        return
    check(args)
    corpus_entries(args.similarity_corpus)


def corpus_entries(folders):
    """{name: path} of every corpus folder's entries; a name in two folders is refused."""
    found = {}
    for folder in folders:
        for name, path in detect.find_entries(folder).items():
            if name in found:
                raise UserError(f"--corpus: {name} is in {found[name].parent} and {folder}")
            found[name] = path
    return found


def compare_class(submissions, args):
    """The detect.Result of the class ({name: path}) with the options of ``args``."""
    print(f"ceng2mi: comparing the code of {len(submissions)} submissions", file=sys.stderr,
          flush=True)
    try:
        return detect.compare_class(submissions, corpus_entries(args.similarity_corpus),
                                    args.similarity_template, args.similarity_threshold)
    except detect.DetectorError as e:
        raise UserError(str(e)) from None


def compare_for_grade(submissions, args):
    """compare_class for grade --similarity, or None when the detector failed: the grades are
    written all the same, and one line says why the similarity report is missing."""
    try:
        return compare_class(submissions, args)
    except UserError as e:
        print(f"ceng2mi: {e}; the gradebook is written without the similarity report",
              file=sys.stderr)
        return None


def run(args):
    check(args)
    if not Path(args.submissions).is_dir():
        raise UserError(f"{args.submissions}: not a folder of submissions")
    submissions = detect.find_entries(args.submissions)
    if not submissions:
        raise UserError(f"{args.submissions}: no submissions (folders, .zip or tar files)")
    corpus_entries(args.similarity_corpus)
    out = Path(args.output)
    make_output_folder(out, "-o")
    result = compare_class(submissions, args)
    write_report(out, result)
    print_summary(result, out)
    return 0


def print_summary(result, out):
    flagged = sum(p.flagged for p in result.pairs)
    print(f"{len(result.pairs)} pairs compared, {flagged} flagged at "
          f"{result.threshold:g}: {out / 'similarity.html'}")


