"""A class compared: its submissions (and a corpus) read, joined into one document each, handed
to the detector's process under limits, and its answer turned back into pairs of named files
and lines.

A submission is one document, its files joined in path order: a copy split into other files,
or merged into one, still matches (winnowing does not care where a fragment sits).
"""

import json
import os
import resource
import signal
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

from .sources import read_submission

K = 25           # copydetect's noise threshold: matches shorter than 25 filtered tokens ignored
WINDOW = 1       # every k-gram kept (copydetect's default guarantee threshold, 25)
MIN_TOKENS = 100  # a pair shares at least this many filtered tokens to be flagged
DEFAULT_THRESHOLD = 0.3  # docs/similarity.md: independent code <= 0.11, disguised copies >= 0.44
TIMEOUT_S = 30 * 60
MEMORY_BYTES = 6 << 30  # address space of the detector's process (and of each of its workers)
MAX_FRAGMENTS = 60  # on a pair's page, the longest first
CORPUS = "corpus:"


class DetectorError(RuntimeError):
    """The detector's process failed or ran past its limits; the message is one line."""


@dataclass(frozen=True)
class Side:
    path: str
    first: int  # line numbers, from 1
    last: int
    lines: tuple  # ((line number, text before, matched text, text after), ...)


@dataclass(frozen=True)
class Fragment:
    a: Side
    b: Side
    chars: int


@dataclass
class Pair:
    a: str
    b: str
    similarity: float  # the larger of the two shares: how much of one is found in the other
    share_a: float
    share_b: float
    tokens: int
    flagged: bool
    fragments: list = field(default_factory=list)
    page: str = ""  # the pair's page, relative to the report's folder, where flagged


@dataclass
class Result:
    submissions: list  # [Submission], the class then the corpus
    pairs: list        # [Pair], most similar first
    threshold: float
    template: object = None  # the template's Submission, where one was given
    tokens: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)  # the detector's phases (not in the report)


class Document:
    """A submission's files joined in path order, and the way back from an offset to a file
    and its lines."""

    def __init__(self, submission):
        self.starts, self.files, parts, at = [], [], [], 0
        for f in submission.files:
            self.starts.append(at)
            self.files.append(f)
            parts.append(f.text + "\n")
            at += len(f.text) + 1
        self.text = "".join(parts)

    def side(self, start, end):
        """The lines of the file that holds ``start``, through ``end`` (cut at its end)."""
        i = max(0, _bisect(self.starts, start))
        f = self.files[i]
        lo, hi = start - self.starts[i], min(end - self.starts[i], len(f.text))
        first = f.text.count("\n", 0, lo) + 1
        line_start = f.text.rfind("\n", 0, lo) + 1
        line_end = f.text.find("\n", max(hi - 1, lo))
        line_end = len(f.text) if line_end < 0 else line_end
        lines, at, n = [], line_start, first
        for line in f.text[line_start:line_end].split("\n"):
            a, b = max(lo - at, 0), max(min(hi - at, len(line)), 0)
            lines.append((n, line[:a], line[a:b], line[b:]))
            at += len(line) + 1
            n += 1
        return Side(f.path, first, n - 1, tuple(lines))


def _bisect(starts, offset):
    import bisect

    return bisect.bisect_right(starts, offset) - 1


def compare_class(submissions, corpus=(), template=None, threshold=DEFAULT_THRESHOLD):
    """The Result for ``submissions`` ({name: folder or archive}) against each other and the
    ``corpus`` ({name: folder or archive}, compared with the class only), less ``template``'s
    code (a folder or archive, or None)."""
    students = [read_submission(path, name) for name, path in sorted(submissions.items())]
    known = [read_submission(path, CORPUS + name) for name, path in sorted(corpus.items())]
    base = read_submission(template, "template") if template else None
    docs = {s.name: Document(s) for s in students + known if s.files}
    names = [s.name for s in students if s.name in docs]
    others = [s.name for s in known if s.name in docs]
    pairs = [(a, b) for i, a in enumerate(names) for b in names[i + 1:]]
    pairs += [(a, b) for a in names for b in others]
    answer = run_engine(docs, Document(base).text if base else "", pairs, threshold)
    result = []
    for a, b, share_a, share_b, tokens, fragments in answer["pairs"]:
        similarity = max(share_a, share_b)
        flagged = similarity >= threshold and tokens >= MIN_TOKENS
        found = sorted((Fragment(docs[a].side(sa, ea), docs[b].side(sb, eb), ea - sa)
                        for sa, ea, sb, eb in fragments), key=lambda f: -f.chars)
        result.append(Pair(a, b, round(similarity, 4), round(share_a, 4), round(share_b, 4),
                           tokens, flagged, found[:MAX_FRAGMENTS] if flagged else []))
    result.sort(key=lambda p: (-p.similarity, p.a, p.b))
    for rank, pair in enumerate((p for p in result if p.flagged), 1):
        pair.page = f"similarity/pair-{rank:03d}.html"
    return Result(students + known, result, threshold, base, answer["tokens"],
                  answer["seconds"])


def run_engine(docs, template, pairs, threshold):
    """The detector's answer (``engine``'s JSON) for ``docs`` ({name: Document}), computed in
    its own process: a fixed hash seed, at most TIMEOUT_S seconds and MEMORY_BYTES of address
    space."""
    job = json.dumps({"documents": {n: d.text for n, d in docs.items()},
                      "starts": {n: d.starts for n, d in docs.items()}, "template": template,
                      "pairs": pairs, "k": K,
                      "window": WINDOW, "threshold": threshold, "min_tokens": MIN_TOKENS})
    env = dict(os.environ, PYTHONHASHSEED="0", OPENBLAS_NUM_THREADS="1")
    # Its own session: a timeout ends it and its pool of workers together.
    child = subprocess.Popen([sys.executable, "-m", "ceng2mi.similarity.engine"],
                             stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, env=env,
                             preexec_fn=_limit_memory, start_new_session=True)
    try:
        out, _ = child.communicate(job, timeout=TIMEOUT_S)
    except BaseException:  # the timeout, or Ctrl-C
        os.killpg(child.pid, signal.SIGKILL)
        child.wait()
        if sys.exc_info()[0] is subprocess.TimeoutExpired:
            raise DetectorError(f"the similarity detector ran past its {TIMEOUT_S} s "
                                f"limit") from None
        raise
    if child.returncode != 0:
        raise DetectorError(f"the similarity detector failed (exit status {child.returncode}; "
                            f"a MemoryError means past its {MEMORY_BYTES >> 20} MiB limit)")
    return json.loads(out)


def _limit_memory():
    resource.setrlimit(resource.RLIMIT_AS, (MEMORY_BYTES, MEMORY_BYTES))


def find_entries(folder):
    """{name: path} of the folders and archives in ``folder`` (hidden entries skipped)."""
    from .sources import ARCHIVE_SUFFIXES, student_name

    found = {}
    for entry in sorted(Path(folder).iterdir()):
        if entry.name.startswith(".") or entry.is_symlink():
            continue
        if entry.is_dir() or entry.name.lower().endswith(ARCHIVE_SUFFIXES):
            found.setdefault(student_name(entry), entry)
    return found
