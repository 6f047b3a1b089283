"""The detector's own process: copydetect's tokenizer and winnowing over every document, then
every requested pair compared. ``detect`` starts it with limits on time and memory and a fixed
hash seed (copydetect hashes k-grams with Python's ``hash``, salted per process: the same class
would give other numbers each time).

stdin: JSON {"documents": {name: text}, "starts": {name: [where each file starts]},
"template": text, "pairs": [[a, b], ...], "k": int,
"window": int, "threshold": float, "min_tokens": int}. stdout: JSON {"tokens": {name: n},
"pairs": [[a, b, similarity of a, of b, matched tokens, fragments]]}, fragments (for pairs at
or above the threshold) as [[a start, a end, b start, b end]] character offsets in the texts.
"""

import json
import multiprocessing
import os
import sys
import time

import numpy as np
from copydetect.utils import filter_code, get_copied_slices, hashed_kgrams, winnow
from tqdm import tqdm

LANGUAGE = "cpp"  # pygments' C++ lexer reads C as well
REPEATS = 20


class Print:
    """One document's winnowed fingerprints: hashes, where they start in the filtered code,
    the map back to the text, and how many filtered tokens they cover."""

    def __init__(self, text, k, window, boilerplate, starts=()):
        filtered, offsets = filter_code(text, "submission.cpp", LANGUAGE)
        self.offsets = _fixed_offsets(filtered, offsets)
        # Where each file starts in the filtered code: a fragment ends with its file.
        raw = _to_text(self, np.arange(len(filtered)))
        self.file_starts = np.searchsorted(raw, np.array(starts, np.int64))
        hashes = hashed_kgrams(filtered, k) if len(filtered) >= k else np.array([], np.int64)
        if len(hashes):
            hashes, idx = winnow(hashes, window, remove_duplicates=False)
        else:
            idx = np.array([], np.int64)
        keep = ~np.isin(hashes, boilerplate)  # the template's code: subtracted
        self.hashes, self.idx = hashes[keep].astype(np.int64), idx[keep].astype(np.int64)
        # Each hash's place among the distinct ones: a pair is then found by one binary search
        # of one side's distinct hashes in the other's, with no sort per pair.
        self.unique, self.inverse = np.unique(self.hashes, return_inverse=True)
        covered = np.zeros(len(filtered), bool)
        for offset in range(k):
            covered[self.idx[self.idx + offset < len(filtered)] + offset] = True
        self.tokens = int(covered.sum())


def _fixed_offsets(filtered, offsets):
    """copydetect stores a class name's length where its running offset belongs; the row
    before holds the right value (nothing was removed in between)."""
    if len(offsets) < 2:
        return offsets
    offsets = offsets.copy()
    first_at = np.r_[True, offsets[1:, 0] != offsets[:-1, 0]]
    for i in np.nonzero(first_at)[0][1:]:
        if 0 <= offsets[i, 0] < len(filtered) and filtered[offsets[i, 0]] == "O":
            offsets[i, 1] = offsets[i - 1, 1]
    return offsets


def compare(a, b, k, fragments):
    """(similarity of a, of b, matched tokens, fragments or []) of two Prints."""
    if not len(a.unique) or not len(b.unique) or not a.tokens or not b.tokens:
        return 0.0, 0.0, 0, []
    at = np.minimum(np.searchsorted(b.unique, a.unique), len(b.unique) - 1)
    shared_a = b.unique[at] == a.unique  # over a's distinct hashes
    if not shared_a.any():
        return 0.0, 0.0, 0, []
    shared_b = np.zeros(len(b.unique), bool)
    shared_b[at[shared_a]] = True
    in_a, in_b = shared_a[a.inverse], shared_b[b.inverse]
    slices_a, slices_b = get_copied_slices(a.idx[in_a], k), get_copied_slices(b.idx[in_b], k)
    tokens_a = int(np.sum(slices_a[1] - slices_a[0]))
    tokens_b = int(np.sum(slices_b[1] - slices_b[0]))
    found = _fragments(a, b, in_a, in_b, k) if fragments else []
    return (min(1.0, tokens_a / a.tokens), min(1.0, tokens_b / b.tokens),
            max(tokens_a, tokens_b), found)


def _fragments(a, b, in_a, in_b, k):
    """The matched fragments: runs of shared fingerprints that go on in step in both texts
    (the next one at most k filtered characters further on each side), each as character
    offsets in the two texts. A hash repeated more than REPEATS times in b is left out: it
    would pair every loop with every other."""
    where_b = {}
    for h, q in zip(b.hashes[in_b].tolist(), b.idx[in_b].tolist()):
        where_b.setdefault(h, []).append(q)
    matches = sorted((p, q) for h, p in zip(a.hashes[in_a].tolist(), a.idx[in_a].tolist())
                     for q in (where_b[h] if len(where_b[h]) <= REPEATS else ()))
    file_a = np.searchsorted(a.file_starts, [p for p, _ in matches], side="right").tolist()
    file_b = np.searchsorted(b.file_starts, [q for _, q in matches], side="right").tolist()
    runs, open_runs = [], []  # [a from, a to, b from, b to, file in a, file in b]
    for (p, q), fa, fb in zip(matches, file_a, file_b):
        open_runs = [r for r in open_runs if p - r[1] <= k]
        run = next((r for r in open_runs if 0 < p - r[1] <= k and 0 < q - r[3] <= k
                    and r[4] == fa and r[5] == fb), None)
        if run is None:
            run = [p, p, q, q, fa, fb]
            open_runs.append(run)
            runs.append(run)
        run[1], run[3] = p, q
    kept = np.array([r[:4] for r in runs if r[1] - r[0] >= k], np.int64).reshape(-1, 4)
    if not len(kept):
        return []
    raw_a = _to_text(a, np.array([kept[:, 0], kept[:, 1] + k]))
    raw_b = _to_text(b, np.array([kept[:, 2], kept[:, 3] + k]))
    return [[int(raw_a[0, i]), int(raw_a[1, i]), int(raw_b[0, i]), int(raw_b[1, i])]
            for i in range(len(kept))]


def _to_text(p, slices):
    """Filtered-code slices as offsets in the original text (copydetect's mapping)."""
    slices = np.array(slices, np.int64)
    if len(p.offsets):
        rows = np.clip(np.searchsorted(p.offsets[:, 0], slices), 0, len(p.offsets) - 1)
        slices = slices + p.offsets[:, 1][rows]
    return slices


_JOB = {}


def _print_one(name):
    return name, Print(_JOB["documents"][name], _JOB["k"], _JOB["window"], _JOB["boilerplate"],
                       _JOB["starts"][name])


def main():
    job = json.load(sys.stdin)
    t0 = time.perf_counter()
    k, window = job["k"], job["window"]
    boilerplate = (Print(job["template"], k, window, np.array([], np.int64)).unique
                   if job["template"].strip() else np.array([], np.int64))
    _JOB.update(job, boilerplate=boilerplate)
    names = sorted(job["documents"])
    workers = max(1, min(len(os.sched_getaffinity(0)), len(names)))
    bar = dict(file=sys.stderr, disable=None if sys.stderr.isatty() else True, mininterval=0.5)
    with multiprocessing.get_context("fork").Pool(workers) as pool:
        prints = dict(tqdm(pool.imap_unordered(_print_one, names), total=len(names),
                           desc="fingerprints", unit="doc", **bar))
    t1 = time.perf_counter()
    rows = []
    for a, b in tqdm(job["pairs"], desc="pairs", unit="pair", **bar):
        sim_a, sim_b, tokens, _ = compare(prints[a], prints[b], k, False)
        fragments = []
        if max(sim_a, sim_b) >= job["threshold"] and tokens >= job["min_tokens"]:
            fragments = compare(prints[a], prints[b], k, True)[3]
        rows.append([a, b, sim_a, sim_b, tokens, fragments])
    seconds = {"fingerprints_s": round(t1 - t0, 2), "pairs_s": round(time.perf_counter() - t1, 2)}
    json.dump({"tokens": {n: p.tokens for n, p in prints.items()}, "pairs": rows,
               "seconds": seconds}, sys.stdout)


if __name__ == "__main__":
    main()
