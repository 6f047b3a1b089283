"""``ceng2mi compare``: does a native tracer follow the rules? Pixel counts against ceng2mi.

Each scene is rendered with ceng2mi and with the native tracer (run as the assignment runs it,
see native_runner.py) or read from a given PPM, and the two 8-bit images are compared
(image_diff.py). Exit status: 0 when every scene agrees within tolerance, 1 when one does not
or the native side gave no image, 2 for an invalid scene or bad usage.
"""

import json
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from .. import REPO
from . import image_diff
from . import native_runner
from ..scene.errors import UserError, make_output_folder
from ..imageio import read_ppm_file, to_8bit, write_ppm

DEFAULT_TOLERANCE_PCT = 0.05
# Rounding instead of truncating moves about half the channels of every lit pixel up by one
# step, while float32 (ceng2mi) against double precision (./Raytracer) moves only the few values
# that sit on an integer: measured 0.0013 % of scenes/demo.txt's pixels off by 1, 0.007 % of
# scenes/generated/mesh-100k.txt's, against 16.8 % for the rounding build on a small lit sphere.
DEFAULT_OFF_BY_1_PCT = 1.0


def add_arguments(parser):
    parser.add_argument("scenes", nargs="+", metavar="SCENE", help="scene files (.txt)")
    parser.add_argument("--native", metavar="PATH",
                        help="the native tracer to run (default: the project's ./Raytracer)")
    parser.add_argument("--image", metavar="PPM",
                        help="compare with this PPM (P3 or P6) instead of running a tracer; "
                             "one scene only")
    parser.add_argument("--report", metavar="DIR",
                        help="write per scene a JSON of the numbers and PNGs: side by side, "
                             "difference heat map, mask of pixels off by more than 1")
    parser.add_argument("--tolerance", metavar="PCT", type=float, default=DEFAULT_TOLERANCE_PCT,
                        help="most pixels off by more than 1 that still pass, in %% of the "
                             "image (default %(default)s)")
    parser.add_argument("--tolerance-off-by-1", metavar="PCT", type=float,
                        default=DEFAULT_OFF_BY_1_PCT, dest="tolerance_off_by_1",
                        help="most pixels off by exactly 1 that still pass, in %% "
                             "(default %(default)s; catches rounding instead of truncating)")
    parser.add_argument("--timeout", metavar="S", type=float,
                        default=native_runner.DEFAULT_TIMEOUT_S,
                        help="time limit per scene for the native tracer, in seconds "
                             "(default %(default)s, as the assignment)")
    parser.add_argument("--variant", default="llvm_ad_rgb",
                        help="Mitsuba variant ceng2mi renders with (default %(default)s)")
    parser.add_argument("--reflection-miss", choices=("background", "black"),
                        default="background", dest="reflection_miss",
                        help="what a reflected ray that hits nothing gives in ceng2mi's render "
                             "(default %(default)s, as RULES.md)")
    parser.add_argument("--threads", type=int, metavar="N",
                        help="threads for ceng2mi's render (default: all cores)")
    parser.add_argument("--no-diagnose", action="store_false", dest="diagnose",
                        help="do not diagnose the scenes that fail (ceng2mi diagnose: the "
                             "catalogued mistakes that explain the pixels)")


@dataclass
class SceneResult:
    scene: str
    passed: bool = False
    reason: str = ""  # one line: why it passed or failed
    stats: image_diff.DiffStats = None
    ceng2mi_s: float = None
    native_s: float = None
    native_run: native_runner.NativeRun = None
    ceng2mi_timings: dict = None  # render_file's: parse, load, render, total
    ours: object = None  # ceng2mi's HxWx3 uint8 image
    theirs: object = None  # the native image, None when there is none
    theirs_file: object = None  # imageio.PpmFile it was read from (values above maxval, ...)
    report: dict = field(default_factory=dict)  # kind -> file name in the report folder


def run(args):
    _check_usage(args)
    models = parse_scenes(args.scenes)
    native = None if args.image else find_native(args.native)
    given = _read_given_image(args.image) if args.image else None  # before a render is wasted
    report_dir = Path(args.report) if args.report else None
    if report_dir:
        make_output_folder(report_dir, "--report")
    stems = _report_stems(args.scenes)
    results = []
    for index, scene in enumerate(args.scenes, 1):
        side = f"--image {args.image}" if args.image else str(native)
        print(f"[{index}/{len(args.scenes)}] {scene}: ceng2mi ({args.variant}) against {side}",
              file=sys.stderr, flush=True)
        model = models.get(scene)
        for warning in model.warnings if model else ():
            print(f"{scene}: {warning}", file=sys.stderr)
        result = compare_scene(scene, args, native, model, given)
        print_scene(result, args)
        if args.diagnose and not result.passed and result.stats is not None and model:
            print_diagnosis(scene, result.theirs, native, args, result.theirs_file)
        if report_dir:
            write_report(report_dir, stems[index - 1], result, args, native)
        results.append(result)
    if len(results) > 1:
        print_summary(results)
    if report_dir and len(results) > 1:
        _write_json(report_dir / "summary.json", [_summary_row(r) for r in results])
    return 0 if all(r.passed for r in results) else 1


def _check_usage(args):
    if args.image and len(args.scenes) > 1:
        raise UserError(f"--image compares with one scene, {len(args.scenes)} given")
    if args.image and args.native:
        raise UserError("--image and --native exclude each other")
    for name in ("tolerance", "tolerance_off_by_1"):
        if not 0 <= getattr(args, name) <= 100:
            raise UserError(f"--{name.replace('_', '-')} is a percentage (0..100), "
                            f"found {getattr(args, name):g}")
    if not args.timeout > 0:
        raise UserError(f"--timeout must be positive, found {args.timeout:g}")
    if args.image and not Path(args.image).is_file():
        raise UserError(f"{args.image}: cannot read file: no such file")
    if not args.image:
        for scene in args.scenes:
            if Path(scene).suffix.lower() == ".xml":
                raise UserError(f"{scene}: a native tracer reads the text format, not Mitsuba "
                                f"XML; compare an exported scene with --image PPM")


def parse_scenes(scenes):
    """{scene: model} for the text scenes, refusing an invalid one before anything runs (a
    native run may take 15 minutes)."""
    from ..scene.parser import parse_file

    models = {}
    for scene in scenes:
        if Path(scene).suffix.lower() == ".xml":
            if not Path(scene).is_file():
                raise UserError(f"{scene}: cannot read file: no such file")
        else:
            models[scene] = parse_file(scene)  # raises SceneError: FILE:LINE: message, exit 2
    return models


def find_native(given):
    """The tracer to run: --native, else the project's ./Raytracer that `make` builds at the
    repository root, else ./Raytracer in the current folder (a package installed elsewhere)."""
    if given:
        exe = Path(given)
        if not exe.is_file():
            raise UserError(f"--native {given}: no such file")
        if not _executable(exe):
            raise UserError(f"--native {given}: not executable (chmod +x?)")
        return exe
    candidates = [REPO / "Raytracer", Path.cwd() / "Raytracer"]
    for exe in candidates:
        if exe.is_file() and _executable(exe):
            return exe
    raise UserError(f"no native tracer: {candidates[0]} does not exist; run `make` in "
                    f"{REPO} to build it, or name one with --native PATH")


def _executable(path):
    return os.access(path, os.X_OK)


def compare_scene(scene, args, native, model=None, given=None):
    result = SceneResult(scene)
    result.ours, result.ceng2mi_s, result.ceng2mi_timings = render_ceng2mi(scene, args, model)
    ours = result.ours
    if given is not None:
        result.theirs_file = given
    else:
        run_ = native_runner.run_native(native, scene, timeout_s=args.timeout)
        result.native_run, result.native_s = run_, run_.wall_s
        if not run_.ok:
            result.reason = f"native tracer {run_.failure}"
            return result
        result.theirs_file = run_.ppm
    result.theirs = result.theirs_file.pixels
    result.passed, result.reason, result.stats = judge(ours, result.theirs, args.tolerance,
                                                       args.tolerance_off_by_1,
                                                       result.theirs_file)
    return result


def judge(ours, theirs, tolerance=DEFAULT_TOLERANCE_PCT, tolerance_off_by_1=DEFAULT_OFF_BY_1_PCT,
          theirs_file=None):
    """The pass rule: (passed, one-line reason, DiffStats or None when the sizes differ).
    ``theirs_file`` (imageio.PpmFile), the file ``theirs`` was read from: values outside
    0..maxval in it fail the scene (the missing clamp) whatever the clamped image shows."""
    unclamped = [theirs_file.short_finding] if theirs_file and theirs_file.out_of_range else []
    if ours.shape != theirs.shape:
        sizes = (f"image sizes differ: ceng2mi {image_diff.size_text(ours)}, "
                 f"native {image_diff.size_text(theirs)}")
        return False, "; ".join(unclamped + [sizes]), None
    stats = image_diff.diff_stats(ours, theirs)
    more, one = stats.pct(stats.off_by_more), stats.pct(stats.off_by_1)
    failures = list(unclamped)
    if more > tolerance:
        failures.append(f"{more:.4g}% of pixels off by more than 1 (tolerance {tolerance:g}%)")
    if one > tolerance_off_by_1:
        failures.append(f"{one:.4g}% of pixels off by 1 (tolerance {tolerance_off_by_1:g}%)")
    reason = ("; ".join(failures) if failures else
              f"{more:.4g}% off by more than 1, {one:.4g}% off by 1: within tolerance")
    return not failures, reason, stats


def render_ceng2mi(scene, args, model=None):
    """ceng2mi's 8-bit image of the scene (truncated as RULES.md says), the wall time, and
    render_file's own timings (parse, load, render)."""
    from ..render.engine import render_file

    start = time.perf_counter()
    rendered = render_file(scene, variant=args.variant, threads=args.threads,
                           reflection_miss=args.reflection_miss, model=model)
    wall_s = time.perf_counter() - start
    for warning in rendered.warnings:
        print(warning, file=sys.stderr)
    return to_8bit(rendered.image), wall_s, rendered.timings


def _read_given_image(path):
    try:
        return read_ppm_file(path)
    except (ValueError, OSError) as e:
        raise UserError(f"{path}: not a readable PPM: {e}") from None


# ---- stdout ------------------------------------------------------------------------------

def print_scene(result, args):
    out = [f"{result.scene}"]
    run_ = result.native_run
    if result.stats is None:
        out.append(f"  FAIL: {result.reason}")
        if run_ is not None and not run_.ok:
            tail = run_.stderr_tail or run_.stdout_tail
            which = "stderr" if run_.stderr_tail else "stdout"
            if tail:
                out.append(f"  last lines of its {which}:")
                out.extend("    | " + line for line in tail.splitlines())
            else:
                out.append("  (it printed nothing)")
        out.append(f"  wall time: ceng2mi {_fmt_s(result.ceng2mi_s)}, "
                   f"native {_fmt_s(result.native_s)}")
        print("\n".join(out), flush=True)
        return
    s = result.stats
    out[0] += f" ({s.width} x {s.height}, {s.pixels} pixels)"
    out.append(f"  {'':<28}{'pixels':>10}  {'%':>8}")
    for label, count in (("identical", s.identical), ("off by 1", s.off_by_1),
                         ("off by more than 1", s.off_by_more)):
        out.append(f"  {label:<28}{count:>10}  {s.pct(count):>8.4f}")
    out.append(f"  {'max difference':<28}{s.max_diff:>10}")
    out.append(f"  {'PSNR':<28}{_fmt_psnr(s.psnr_db):>10} dB")
    out.append(f"  {'mean absolute error':<28}{s.mae:>10.4g}")
    native_label = "image" if args.image else "native"
    out.append(f"  {'wall time':<28}ceng2mi {_fmt_s(result.ceng2mi_s)}, "
               f"{native_label} {_fmt_s(result.native_s)}")
    if run_ is not None and run_.output_name != "output.ppm":
        out.append(f"  (the native tracer wrote {run_.output_name}, not output.ppm)")
    if result.theirs_file is not None and result.theirs_file.clamp_finding:
        out.append(f"  output: {result.theirs_file.clamp_finding}")
    out.append(f"  {'PASS' if result.passed else 'FAIL'}: {result.reason}")
    print("\n".join(out), flush=True)


def print_diagnosis(scene, theirs, native, args, theirs_file=None):
    """Under a failing scene: which catalogued mistakes explain its pixels (ceng2mi diagnose)."""
    from ..diagnose.text import format_diagnosis, headline
    from ..diagnose.search import default_renderer, diagnose

    tracer = None
    if native is not None:
        def tracer(path):
            return native_runner.run_native(native, path, timeout_s=args.timeout)
    print(f"{scene}: diagnosing (ceng2mi diagnose)", file=sys.stderr, flush=True)
    if native is not None:  # the check-up (once per tracer), then this scene's pixels
        from ..diagnose.checkup.explain import checkup_for, diagnose_scene

        d = diagnose_scene(scene, theirs, checkup_for(native, tracer))
    else:
        d = diagnose(scene, theirs, renderer=default_renderer(scene, threads=args.threads))
    d.output_file = theirs_file
    lines = format_diagnosis(d, scene)[1:]
    print("\n".join([f"  diagnosis: {headline(d)}"] + ["  " + line for line in lines]),
          flush=True)


def print_summary(results):
    width = max(len("scene"), *(len(r.scene) for r in results))
    head = (f"{'scene':<{width}}  {'identical %':>11}  {'off by 1 %':>10}  {'off >1 %':>9}  "
            f"{'max':>4}  {'PSNR dB':>7}  {'ceng2mi s':>9}  {'native s':>9}  verdict")
    lines = ["", "summary", head, "-" * len(head)]
    for r in results:
        s = r.stats
        if s is None:
            cells = f"{'-':>11}  {'-':>10}  {'-':>9}  {'-':>4}  {'-':>7}"
        else:
            cells = (f"{s.pct(s.identical):>11.3f}  {s.pct(s.off_by_1):>10.3f}  "
                     f"{s.pct(s.off_by_more):>9.3f}  {s.max_diff:>4}  "
                     f"{_fmt_psnr(s.psnr_db):>7}")
        verdict = "PASS" if r.passed else "FAIL" + ("" if s else f" ({r.reason})")
        lines.append(f"{r.scene:<{width}}  {cells}  {_fmt_s(r.ceng2mi_s, ''):>9}  "
                     f"{_fmt_s(r.native_s, ''):>9}  {verdict}")
    passed = sum(r.passed for r in results)
    lines.append(f"{passed} of {len(results)} scenes pass")
    print("\n".join(lines), flush=True)


def _fmt_s(seconds, unit=" s"):
    return "-" if seconds is None else f"{seconds:.3f}{unit}"


def _fmt_psnr(db):
    return "inf" if db == float("inf") else f"{db:.2f}"


# ---- report folder -----------------------------------------------------------------------

def _report_stems(scenes):
    """File name stems for the report, unique even when scenes share a name (a/input.txt,
    b/input.txt)."""
    stems = [Path(s).stem for s in scenes]
    return [f"{stem}-{i + 1}" if stems.count(stem) > 1 else stem for i, stem in enumerate(stems)]


def write_report(folder, stem, result, args, native):
    ours, theirs = result.ours, result.theirs
    write_ppm(folder / f"{stem}-ceng2mi.ppm", ours)
    result.report["ceng2mi_ppm"] = f"{stem}-ceng2mi.ppm"
    if theirs is not None:
        write_ppm(folder / f"{stem}-native.ppm", theirs)
        result.report["native_ppm"] = f"{stem}-native.ppm"
        title = f"{Path(result.scene).name}: |native - ceng2mi|"
        result.report.update(image_diff.write_report_images(folder, stem, ours, theirs, title))
    if result.theirs_file is not None and result.theirs_file.out_of_range:
        result.report["unclamped"] = f"{stem}-unclamped.png"
        image_diff.write_unclamped(folder / result.report["unclamped"], result.theirs_file,
                                   f"{Path(result.scene).name}: native")
    data = {
        "scene": result.scene,
        "verdict": "PASS" if result.passed else "FAIL",
        "reason": result.reason,
        "tolerance_pct": {"off_by_more": args.tolerance, "off_by_1": args.tolerance_off_by_1},
        "ceng2mi": {"variant": args.variant, "reflection_miss": args.reflection_miss,
                    "wall_s": result.ceng2mi_s, "timings_s": result.ceng2mi_timings,
                    "size": list(ours.shape[1::-1])},
        "native": _native_json(result, args, native),
        "diff": result.stats.to_dict() if result.stats else None,
        "files": result.report,
        "notes": {"side_by_side": "left: ceng2mi, right: native",
                  "diff": "per pixel the largest channel difference, 0..255; mean_signed is "
                          "the mean of native - ceng2mi over all channels (> 0: native brighter)"},
    }
    _write_json(folder / f"{stem}.json", data)


def _native_json(result, args, native):
    theirs = result.theirs
    size = None if theirs is None else list(theirs.shape[1::-1])
    if args.image:
        values = result.theirs_file.to_json() if result.theirs_file else None
        return {"image": str(args.image), "size": size, "output_file_values": values}
    return {"path": str(native), "size": size, "timeout_s": args.timeout,
            **result.native_run.to_dict()}


def _summary_row(r):
    row = {"scene": r.scene, "verdict": "PASS" if r.passed else "FAIL", "reason": r.reason,
           "ceng2mi_s": r.ceng2mi_s, "native_s": r.native_s}
    row.update(r.stats.to_dict() if r.stats else {})
    return row


def _write_json(path, data):
    from ..imageio import atomic_write

    text = json.dumps(data, indent=2) + "\n"
    atomic_write(path, lambda tmp: Path(tmp).write_text(text))
