"""``ceng2mi bench --stability``: where each float32 method stops agreeing with double precision.

Each sweep changes one thing about a small generated scene (bench.scenes) and renders every
value with the native tracer (the double-precision reference) and the methods under test; a
method *passes* a value when at most 0.01 % of the pixels are off by more than 1 level of
8 bits (the project's agreement criterion; at 128x128 that is one pixel).
"""

import json
import tempfile
import time
from pathlib import Path

from . import scenes as gen
from ..scene.errors import UserError

PASS_PCT = 0.01  # % of pixels allowed off by more than 1 (issue 3's agreement criterion)

STABILITY_FIELDS = ["sweep", "value", "method", "setting", "label", "pixels",
                    "pixels_off_gt1", "pct_off_gt1", "max_diff", "psnr_db", "mae", "passes",
                    "note"]


def sweeps(size, quick=False):
    """(name, x label, log x?, the direction in which it breaks, [(label suffix, [(value,
    text)])]). ``quick``: three points a sweep, for the tests."""
    def pick(values):
        return values if not quick else [values[0], values[len(values) // 2], values[-1]]

    eps = pick(gen.decades(-8, -1, 4))
    base = gen.base_scene(size)
    eps_scenes = [(f"base scene at D={d:g}", base.transform(offset=(d, d, d)).text())
                  for d in (1.0, 1e4)]
    if not quick:
        eps_scenes += [("mirror spheres, depth 4", gen.mirror_box(size, depth=4).text()),
                       ("floor seen at 5 degrees", gen.checker_floor(size, 5.0).text()),
                       ("course bunny (5k triangles)", gen.bunny_text(size))]
    return [
        ("scale", "scene scale S (epsilon scaled with it)", True, "high",
         [("", gen.sweep_scale(pick(gen.decades(0, 6)), size))]),
        ("distance", "distance from the origin D (scene at (D, D, D); epsilon 1e-3)", True,
         "high", [("", gen.sweep_distance(pick(gen.decades(0, 6, 2)), size))]),
        ("epsilon", "#ShadowRayEpsilon", True, "low",
         [(label, gen.sweep_epsilon(eps, text)) for label, text in eps_scenes]),
        ("depth", "#MaxRecursionDepth (four mirror spheres)", False, "high",
         [("", gen.sweep_depth(pick([0, 1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 50]), size))]),
        ("grazing", "view angle above the floor (degrees)", True, "low",
         [("", gen.sweep_grazing(pick([45.0, 20.0, 10.0, 5.0, 2.0, 1.0, 0.5, 0.2, 0.1, 0.05,
                                       0.02, 0.01, 0.005, 0.002, 0.001]), size))]),
        ("tiny-triangles", "scene size h at (1, 1, 1) (triangles ~h wide; camera 5h or 1 away)",
         True, "low",
         [("epsilon 1e-3 h", gen.sweep_tiny_triangles(pick(gen.decades(-7, 0, 2)), size)),
          ("epsilon 1e-4", gen.sweep_tiny_triangles(pick(gen.decades(-7, 0, 2)), size,
                                                    epsilon=1e-4)),
          ("seen from 1 away", gen.sweep_tiny_from_afar(pick(gen.decades(-7, 0, 2)), size))]),
        ("huge-triangles", "ground triangles reaching +-H (epsilon 1e-3)", True, "high",
         [("", gen.sweep_huge_triangles(pick(gen.decades(1, 7, 4)), size))]),
    ]


def first_failure(points, breaks):
    """The first value that fails, walking from the safe end (None when all pass)."""
    pts = sorted(points, key=lambda r: r["value"], reverse=(breaks == "low"))
    return next((r["value"] for r in pts if not r["passes"]), None)


def safe_limit(points, breaks):
    """The edge of the range that passes, seen from the safe end: for ``breaks == 'high'`` the
    largest value up to which every value passes, for ``'low'`` the smallest value from which
    on every value passes. None when even the safest value fails."""
    pts = sorted(points, key=lambda r: r["value"], reverse=(breaks == "low"))
    limit = None
    for r in pts:
        if not r["passes"]:
            break
        limit = r["value"]
    return limit


def _stability_methods(args):
    """ceng2mi as users get it (precise mode where exactness asks for it), ceng2mi on float32
    alone (what the threshold rests on) and scalar_rgb by default; --methods picks."""
    from .methods import select_methods

    saved = args.methods
    if args.methods is None:
        args.methods = "llvm-warm,llvm-float32,scalar"
    try:
        return select_methods(args)
    finally:
        args.methods = saved


def run_stability(args):
    from . import charts
    from .tables import progress, write_csv
    from .methods import MethodFailed, Native, error_stats

    out = args.output
    reference = Native(args.raytracer, args.threads)
    if reference.missing():
        raise UserError(f"bench: the reference is the native tracer: {reference.missing()}")
    methods = [m for m in _stability_methods(args) if not m.missing()]
    for m in _stability_methods(args):
        if m.missing():
            progress(f"stability: {m.label} skipped, {m.missing()}")
    rows, summary = [], {}
    start = time.perf_counter()
    all_sweeps = sweeps(args.size, args.quick)
    if getattr(args, "sweeps", None):
        wanted = [w.strip() for w in args.sweeps.split(",") if w.strip()]
        known = [s[0] for s in all_sweeps]
        for w in wanted:
            if w not in known:
                raise UserError(f"--sweeps: unknown sweep '{w}' (choose from "
                                f"{', '.join(known)})")
        all_sweeps = [s for s in all_sweeps if s[0] in wanted]
    with tempfile.TemporaryDirectory(prefix="ceng2mi-stability-") as tmp:
        for k, (name, xlabel, log_x, breaks, series) in enumerate(all_sweeps, 1):
            t0 = time.perf_counter()
            sweep_rows = []
            radius = {}
            for n_series, (suffix, points) in enumerate(series):
                folder = Path(tmp) / f"{name}-{n_series}"
                folder.mkdir()
                scenes = []
                for i, (value, text) in enumerate(points):
                    path = folder / f"{name}-{i:02d}.txt"
                    path.write_text(text)
                    scenes.append((value, path))
                radius[suffix] = _radius(scenes[0][1])
                refs = []
                for value, path in scenes:
                    try:
                        refs.append(reference.run(path, folder).image)
                    except MethodFailed as e:
                        refs.append(None)
                        progress(f"stability: {name} {value:g}: reference failed: {e}")
                for m in methods:
                    short = m.short if m.name == "ceng2mi" else m.label
                    label = f"{short}{', ' + suffix if suffix else ''}"
                    results = m.run_batch([p for _, p in scenes], folder / m.name)
                    m.finish(folder)
                    for (value, _), ref, (sample, error) in zip(scenes, refs, results):
                        row = {"sweep": name, "value": value, "method": m.name,
                               "setting": m.setting, "label": label, "series": suffix,
                               "short": short,
                               "note": error or ""}
                        if sample is not None and ref is not None:
                            row.update(error_stats(ref, sample.image),
                                       pixels=ref.shape[0] * ref.shape[1])
                            row["passes"] = row["pct_off_gt1"] <= PASS_PCT
                        sweep_rows.append(row)
            rows += sweep_rows
            for label in sorted({r["label"] for r in sweep_rows}):
                pts = [r for r in sweep_rows if r["label"] == label and "passes" in r]
                series_name = next(r["series"] for r in sweep_rows if r["label"] == label)
                entry = {"safe_limit": safe_limit(pts, breaks),
                         "first_failure": first_failure(pts, breaks), "breaks_toward": breaks,
                         "worst_pct_off_gt1": max((r["pct_off_gt1"] for r in pts),
                                                  default=None),
                         "scene_radius": radius.get(series_name)}
                if name == "epsilon" and entry["scene_radius"]:
                    # The finding the render warning rests on: epsilon per unit of distance.
                    for key in ("safe_limit", "first_failure"):
                        if entry[key] is not None:
                            entry[key + "_per_distance"] = entry[key] / entry["scene_radius"]
                summary.setdefault(name, {})[label] = entry
            chart = out / f"stability-{name}.png"
            if name == "epsilon":
                # Against epsilon / the scene's reach from the camera, the scenes line up: the
                # measured edge, and the render warning's threshold drawn at it.
                from ..render.exactness import EPSILON_PER_DISTANCE

                rel = [{**r, "value": r["value"] / radius[r["series"]]} for r in sweep_rows
                       if radius.get(r["series"])]
                charts.stability(
                    chart, name, rel, "#ShadowRayEpsilon / the scene's reach from the camera",
                    log_x, PASS_PCT, breaks,
                    vline=(EPSILON_PER_DISTANCE, "render warns below"))
            else:
                charts.stability(chart, name, sweep_rows, xlabel, log_x, PASS_PCT, breaks)
            write_csv(out / "stability.csv", rows, STABILITY_FIELDS)
            progress(f"stability: [{k}/{len(all_sweeps)}] {name}: {len(sweep_rows)} renders, "
                     f"{time.perf_counter() - t0:.0f} s; chart {chart}")
    (out / "stability-summary.json").write_text(json.dumps(summary, indent=1) + "\n")
    with open(out / "stability.md", "w") as f:
        print_findings(summary, f)
    print_findings(summary)
    progress(f"stability: done in {time.perf_counter() - start:.0f} s; {out / 'stability.csv'}")
    return rows, summary


def _radius(path):
    """The scene's reach from its camera (exactness.scene_radius), None if it will not parse."""
    from ..render.exactness import scene_radius
    from ..scene.parser import parse_file

    try:
        return scene_radius(parse_file(str(path)))
    except Exception:
        return None


def print_findings(summary, out=None):
    print("| sweep | method | safe range (no more than 0.01 % of pixels off by > 1) |", file=out)
    print("|---|---|---|", file=out)
    for name, by_label in summary.items():
        for label, s in by_label.items():
            lim = s["safe_limit"]
            if lim is None:
                text = "fails at every value swept"
            else:
                text = f"{'up to' if s['breaks_toward'] == 'high' else 'from'} {lim:g}"
            if s.get("safe_limit_per_distance"):
                text += (f" ({s['safe_limit_per_distance']:.2g} x the scene's reach of "
                         f"{s['scene_radius']:.3g} from the camera)")
            print(f"| {name} | {label} | {text} |", file=out)
