"""``python -m ceng2mi.diagnose.bench`` (``make bench-diagnose``): the catalogue sweep.

Native tracers built with 2 and 3 of the catalogue's mistakes switched on
(``build/mistakes/Raytracer-<ids>``, a fixed seed), each run on the probe suite and diagnosed as
``ceng2mi diagnose --probes`` does; a combination counts as named when the search names exactly
its mistakes. Writes diagnose-combinations.csv and .md (a row per combination). The test suite
runs a fixed sample of the same combinations that covers every mistake once
(``covering_sample``); the whole sweep is here, because it takes about a minute warm.
"""

import argparse
import csv
import random
import re
import subprocess
import sys
import time
from pathlib import Path

from .. import REPO
from ..compare.native_runner import run_native
from .catalogue import CATALOGUE
from .inputs import student_image
from .probes import probe_scenes
from .search import default_renderer, diagnose_suite

SEED = 12
COMBINATIONS = 50  # half of two mistakes, half of three
REQUIRED_EXACT = 0.95  # the share of combinations that must be named exactly


def native_ids():
    """The catalogue's ids native/ has a switch for (as the Makefile finds them, in
    native/mistakes.cpp's table)."""
    table = (REPO / "native" / "mistakes.cpp").read_text()
    switches = set(re.findall(r'^\s*\{"([a-z0-9-]+)", &Mistakes::', table, re.M))
    return [m for m in CATALOGUE if m in switches]


def variant_path(ids):
    return REPO / "build" / "mistakes" / f"Raytracer-{'+'.join(sorted(ids))}"


def build(targets):
    """make -j2 the variants; {ids: the reason native/ refuses it} for those that fail."""
    paths = [str(variant_path(ids).relative_to(REPO)) for ids in targets]
    subprocess.run(["make", "-s", "-k", "-j2", "-C", str(REPO), "Raytracer", *paths],
                   capture_output=True, text=True)
    refused = {}
    for ids, path in zip(targets, paths):
        if not (REPO / path).exists():
            proc = subprocess.run(["make", "-s", "-C", str(REPO), path], capture_output=True,
                                  text=True)
            lines = (proc.stderr or proc.stdout).strip().splitlines()
            refused[ids] = next((line for line in lines if "build-mistake-variant:" in line),
                                lines[-1] if lines else "not built")
    return refused


def _candidates(ids):
    """The seeded stream of sets of 2 and 3 ids the sweep draws from (alternating sizes)."""
    rng = random.Random(SEED)
    while True:
        for size in (2, 3):
            yield frozenset(rng.sample(ids, size))


def sample_combinations(ids, count=COMBINATIONS):
    """``count`` sets of 2 and 3 ids (fixed seed), half of each size, every one a native
    variant that builds (native/ refuses pairs that exclude each other)."""
    rng = random.Random(SEED)
    chosen, refused = [], {}
    for size, wanted_count in ((2, count // 2), (3, count - count // 2)):
        kept = []
        while len(kept) < wanted_count:
            wanted = []
            while len(wanted) < wanted_count - len(kept):
                combo = frozenset(rng.sample(ids, size))
                if combo not in kept and combo not in wanted and combo not in refused:
                    wanted.append(combo)
            failed = build(wanted)
            refused.update(failed)
            kept.extend(c for c in wanted if c not in failed)
        chosen.extend(kept)
    return chosen, refused


def covering_sample(ids):
    """Few drawn combinations, in the stream's order, that together switch on every id at
    least once: each one is kept while all its ids are still uncovered (the last two or
    fewer ids: one that covers any of them), and if native/ builds it."""
    uncovered, chosen, refused = set(ids), [], set()
    stream = _candidates(ids)
    while uncovered:
        batch, left = [], set(uncovered)
        for combo in stream:
            if combo in refused or combo in chosen or combo in batch:
                continue
            if combo <= left or (len(left) <= 2 and combo & left):
                batch.append(combo)
                left -= combo
            if not left:
                break
        failed = build(batch)
        refused.update(failed)
        for combo in batch:
            if combo not in failed:
                chosen.append(combo)
                uncovered -= combo
    return chosen


def diagnose_tracer(exe, renderers, probes):
    """(the set of mistakes named over the suite, [Diagnosis]) for a tracer, as the command
    runs it: its image of each probe, the search, the input-side checks."""
    def tracer(path):
        return run_native(exe, path)

    cases = []
    for scene in probes:
        run, base = student_image(tracer, scene)
        if not run.ok:
            raise RuntimeError(f"{exe.name} on {scene}: {run.failure}")
        cases.append((scene, run.image, renderers[scene], base))
    diagnoses = diagnose_suite(cases, tracer=tracer, progress=lambda line: None)
    return {m for d in diagnoses for m in d.mistakes}, diagnoses


def sweep(combos, renderers, probes, progress=print):
    """A row per combination: its ids, what was named, exact or not, seconds."""
    rows = []
    for i, combo in enumerate(combos, 1):
        start = time.perf_counter()
        named, _ = diagnose_tracer(variant_path(combo), renderers, probes)
        rows.append({"mistakes": "+".join(sorted(combo)), "named": "+".join(sorted(named)),
                     "exact": named == combo, "substituted": bool(named - combo and combo - named),
                     "seconds": round(time.perf_counter() - start, 2)})
        progress(f"[{i}/{len(combos)}] {'exact' if rows[-1]['exact'] else 'MISS '} "
                 f"{rows[-1]['mistakes']} -> {rows[-1]['named'] or '-'}")
    return rows


def write_tables(rows, out):
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "diagnose-combinations.csv", "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    exact = sum(r["exact"] for r in rows)
    lines = [f"# The catalogue sweep: {exact} of {len(rows)} combinations named exactly",
             "", "| mistakes switched on | named | exact | s |", "| --- | --- | :-: | ---: |"]
    lines += [f"| {r['mistakes']} | {r['named'] or '-'} | {'yes' if r['exact'] else 'no'} | "
              f"{r['seconds']} |" for r in rows]
    (out / "diagnose-combinations.md").write_text("\n".join(lines) + "\n")


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python -m ceng2mi.diagnose.bench",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("-o", "--out", type=Path, default=REPO / "docs" / "bench")
    parser.add_argument("--combinations", type=int, default=COMBINATIONS)
    args = parser.parse_args(argv)
    probes = [str(p) for p in probe_scenes()]
    renderers = {scene: default_renderer(scene, threads=1) for scene in probes}
    combos, refused = sample_combinations(native_ids(), args.combinations)
    rows = sweep(combos, renderers, probes)
    write_tables(rows, args.out)
    exact = sum(r["exact"] for r in rows)
    print(f"named exactly: {exact} / {len(rows)} ({len(refused)} combinations refused by "
          f"native/); {args.out / 'diagnose-combinations.md'}")
    return 0 if exact >= REQUIRED_EXACT * len(rows) and not any(r["substituted"] for r in rows) \
        else 1


if __name__ == "__main__":
    sys.exit(main())
