"""Recall and wrong names of ``ceng2mi diagnose`` on the student-style tracers (README.md here).

    python tests/student_tracers/evaluate.py run OUT [NAME ...]   # diagnose each, save JSON
    python tests/student_tracers/evaluate.py table OUT             # score what OUT holds

``run`` diagnoses each tracer twice, as a user would: the check-up (``diagnose --native T
--json``, the probe suite) and one scene (``diagnose scenes/demo.txt --native T --json``),
saving ``OUT/NAME-probes.json`` / ``NAME-demo.json`` and the wall time of each run in
``OUT/times.txt``. ``table`` prints per tracer and overall what each diagnosis named, its recall
and its wrong names (``students.score``), as the Markdown table of README.md.
"""

import json
import subprocess
import sys
import time
from pathlib import Path

import students

RUNS = {"probes": [], "demo": [str(students.REPO / "scenes" / "demo.txt")]}


def named(diagnosis):
    """What a diagnosis (``diagnose --json``'s output) names: catalogue ids (image and input
    side) and rule ids (``rules`` of a scene, where the check-up gives them; ``output`` for a
    file with values above maxval)."""
    names = set(diagnosis.get("mistakes", []))
    for scene in diagnosis.get("scenes", []):
        names |= {m["id"] if isinstance(m, dict) else m for m in scene.get("mistakes", [])}
        names |= {m["id"] for m in scene.get("input_mistakes", [])}
        names |= {r["rule"] if isinstance(r, dict) else r for r in scene.get("rules", [])}
        if (scene.get("output_file") or {}).get("finding"):
            names.add("output")
    return sorted(names)


def run(out, which):
    out.mkdir(parents=True, exist_ok=True)
    ceng2mi = Path(sys.executable).parent / "ceng2mi"
    for name in which:
        exe = students.build(name)
        for kind, scenes in RUNS.items():
            start = time.perf_counter()
            proc = subprocess.run([str(ceng2mi), "diagnose", *scenes, "--native", str(exe),
                                   "--json"], capture_output=True, text=True)
            wall = time.perf_counter() - start
            (out / f"{name}-{kind}.json").write_text(proc.stdout)
            with open(out / "times.txt", "a") as f:
                f.write(f"{name} {kind} rc={proc.returncode} wall={wall:.1f}\n")
            print(f"{name} {kind}: {wall:.1f} s", file=sys.stderr, flush=True)


def _walls(out):
    """{(name, kind): wall seconds} from times.txt (the last run of each)."""
    walls = {}
    path = out / "times.txt"
    for line in path.read_text().splitlines() if path.exists() else ():
        parts = line.split()
        if len(parts) >= 4 and parts[3].startswith("wall="):
            walls[(parts[0], parts[1])] = float(parts[3][5:])
    return walls


def table(out):
    manifests, walls = students.manifests(), _walls(out)
    lines = ["| tracer | true | check-up named | recall | wrong | s | demo.txt named | recall "
             "| wrong | s |", "|" + " --- |" * 10]
    totals = {kind: {"found": 0, "true": 0, "wrong": 0, "runs": 0} for kind in RUNS}
    for name, manifest in manifests.items():
        true = len(manifest["mistakes"])
        cells = [f"`{name}`", str(true)]
        for kind in RUNS:
            path = out / f"{name}-{kind}.json"
            if not path.exists() or not path.read_text().strip():
                cells += ["(not run)", "", "", ""]
                continue
            names = named(json.loads(path.read_text()))
            s = students.score(names, manifest)
            t = totals[kind]
            t["found"], t["true"] = t["found"] + len(s["found"]), t["true"] + true
            t["wrong"], t["runs"] = t["wrong"] + len(s["wrong"]), t["runs"] + 1
            wall = walls.get((name, kind))
            cells += [", ".join(names) or "-", f"{len(s['found'])}/{true}",
                      ", ".join(s["wrong"]) or "0", f"{wall:.0f}" if wall else "?"]
        lines.append("| " + " | ".join(cells) + " |")
    cells = ["overall", ""]
    for t in totals.values():
        recall = f"{100 * t['found'] / t['true']:.0f}% ({t['found']}/{t['true']})" if t["true"] else "-"
        cells += [f"{t['runs']} tracers", recall, f"{t['wrong']} wrong names", ""]
    lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


if __name__ == "__main__":
    command, folder, *rest = sys.argv[1:]
    if command == "run":
        run(Path(folder), rest or students.names())
    else:
        print(table(Path(folder)))
