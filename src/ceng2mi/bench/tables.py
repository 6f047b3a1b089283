"""What every bench part shares: progress lines, median summaries, CSV files."""

import csv
import math
import statistics
import sys

from ..imageio import atomic_write


def progress(message):
    print(f"bench: {message}", file=sys.stderr, flush=True)


def summarise(samples):
    """Median timings over the repeats (peak memory: the largest)."""
    def median(key):
        values = [getattr(s, key) for s in samples if getattr(s, key) is not None]
        return statistics.median(values) if values else None

    walls = [s.wall_s for s in samples]
    mems = [s.peak_mem_mb for s in samples if s.peak_mem_mb is not None]
    return {"repeats": len(samples), "wall_s": statistics.median(walls),
            "wall_s_min": min(walls), "wall_s_max": max(walls), "kernel_s": median("kernel_s"),
            "compile_s": median("compile_s"), "peak_mem_mb": max(mems) if mems else None}


def _fmt(value):
    if value is None:
        return ""
    if isinstance(value, float):
        if math.isinf(value):
            return "inf"
        return f"{value:.6g}"
    return str(value)


def write_csv(path, rows, fields):
    def write(tmp):
        with open(tmp, "w", newline="") as f:
            w = csv.DictWriter(f, fieldnames=fields, extrasaction="ignore")
            w.writeheader()
            for r in rows:
                w.writerow({k: _fmt(r.get(k)) for k in fields})

    atomic_write(path, write)


def read_csv(path):
    """results.csv back as dicts with numbers as floats (empty cells: None)."""
    out = []
    with open(path, newline="") as f:
        for r in csv.DictReader(f):
            row = {}
            for k, v in r.items():
                try:
                    row[k] = None if v == "" else float(v)
                except ValueError:
                    row[k] = v
            out.append(row)
    return out
