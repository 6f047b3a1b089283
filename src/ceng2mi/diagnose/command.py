"""``ceng2mi diagnose``: which rules a tracer breaks, found by rendering the mistakes it may make.

``ceng2mi diagnose --list`` prints the catalogue. ``ceng2mi diagnose SCENE... --native PATH``
runs the tracer as compare does (native_runner) and searches the smallest set of catalogued
mistakes that reproduces its images (search.py), runs it on rewritten scenes for the input-side
mistakes (inputs.py) and fits the colour terms where pixels stay unexplained (terms.py).
``--image PPM`` diagnoses a given image of one scene; no scene runs the probe suite
(scenes/probes/). Exit status: 0 when no scene shows a mistake, 1 when one does, 2 for an
invalid scene or bad usage.
"""

import json
import sys
import textwrap
from pathlib import Path

from .. import REPO
from ..compare import native_runner
from ..scene.errors import UserError, make_output_folder
from .text import format_diagnosis

PROBES = REPO / "scenes" / "probes"


def add_arguments(parser):
    parser.add_argument("scenes", nargs="*", metavar="SCENE",
                        help="scene files (.txt); none: the probe suite scenes/probes/*.txt")
    parser.add_argument("--list", action="store_true",
                        help="print the catalogue of mistakes (id, summary, rule, fix, engine)")
    parser.add_argument("--native", metavar="PATH",
                        help="the tracer to diagnose (default: the project's ./Raytracer)")
    parser.add_argument("--image", metavar="PPM",
                        help="diagnose this image of the one SCENE instead of running a tracer "
                             "(no input-side checks)")
    parser.add_argument("--json", action="store_true",
                        help="print the diagnosis as JSON on stdout instead of tables")
    parser.add_argument("--report", metavar="DIR",
                        help="write a picture per finding (your image, the expected one, the "
                             "expected one with that mistake, the pixels it explains) and "
                             "diagnosis.json")
    parser.add_argument("--probes", action="store_true",
                        help="search the catalogue over the dense probe suite scenes/probes/ "
                             "instead of running the check-up")
    parser.add_argument("--no-inputs", action="store_true", dest="no_inputs",
                        help="skip running the tracer on rewritten scenes")
    parser.add_argument("--timeout", metavar="S", type=float,
                        default=native_runner.DEFAULT_TIMEOUT_S,
                        help="time limit per run of the tracer, in seconds (default %(default)s)")
    parser.add_argument("--threads", type=int, metavar="N",
                        help="threads for ceng2mi's renders (default: all cores)")


def run(args):
    if args.list:
        print_catalogue()
        return 0
    scenes = _scenes(args)
    _check_usage(args, scenes)
    from ..scene.parser import parse_file

    for scene in scenes:
        parse_file(scene)  # raises SceneError: FILE:LINE: message, exit 2
    report_dir = Path(args.report) if args.report else None
    if report_dir:
        make_output_folder(report_dir, "--report")
    native = None
    bases = [None] * len(scenes)
    if args.image:
        files = [_read_image(args.image)]
    else:
        from ..compare.command import find_native

        native = find_native(args.native)
        runs = [_run_tracer(native, scene, args, i, len(scenes))
                for i, scene in enumerate(scenes, 1)]
        files, bases = [file for file, _ in runs], [base for _, base in runs]
    given = [f if isinstance(f, str) else f.pixels for f in files]
    tracer = None
    if native is not None and not args.no_inputs:
        def tracer(path):
            return native_runner.run_native(native, path, timeout_s=args.timeout)

    checkup = None
    if native is not None and not args.probes:
        checkup = _checkup(native, args)
        diagnoses = [None if isinstance(image, str) else
                     _explain(scene, image, checkup, tracer, base)
                     for scene, image, base in zip(scenes, given, bases)]
    else:
        diagnoses = diagnose_images(scenes, given, bases, tracer=tracer, threads=args.threads)
    for d, file in zip(diagnoses, files):
        if d is not None:
            d.output_file = file
    if report_dir and checkup is not None:
        from .checkup.run import write_pictures

        write_pictures(report_dir, checkup)
    if args.json:
        data = suite_json(diagnoses, given)
        if checkup is not None:
            data["checkup"] = checkup.to_json()
            data["mistakes"] = sorted(set(data["mistakes"]) | checkup.mistakes)
        print(json.dumps(data, indent=2))
    else:
        if checkup is not None:
            print("\n".join(format_checkup(checkup)), flush=True)
        for scene, image, d in zip(scenes, given, diagnoses):
            print("\n".join(format_diagnosis(d, scene, image)), flush=True)
        if len(scenes) > 1:
            print("\n".join(format_summary(diagnoses)))
    if report_dir:
        write_report(report_dir, diagnoses, given, checkup)
    clean = checkup is None or not checkup.findings
    return 0 if clean and all(d is not None and d.verdict == "no mistake found"
                              for d in diagnoses) else 1


def _checkup(native, args):
    from .checkup.explain import checkup_for

    def tracer(path):
        return native_runner.run_native(native, path, timeout_s=args.timeout)

    return checkup_for(native, tracer,
                       progress=lambda line: print(line, file=sys.stderr, flush=True))


def _explain(scene, image, checkup, tracer, base):
    from .checkup.explain import diagnose_scene

    d = diagnose_scene(scene, image, checkup)
    if tracer is not None:
        from .inputs import check_inputs

        d.inputs = check_inputs(scene, tracer, image, base)
    return d


def format_checkup(checkup):
    """The check-up's findings: one rule each, what was measured, what to do."""
    lines = ["check-up (one probe family per rule)"]
    for f in checkup.findings:
        named = f" [{f.mistake}]" if f.mistake else ""
        lines.append(f"  {f.rule.title}{named}: {f.sentence}")
    for family, why in checkup.skipped.items():
        lines.append(f"  not measured: {family}: {why}")
    if not checkup.findings:
        lines.append("  every rule measured as RULES.md says")
    return lines


def _scenes(args):
    if args.scenes:
        return list(args.scenes)
    if not args.probes and not args.image:
        return []  # the check-up alone
    probes = sorted(str(p) for p in PROBES.glob("*.txt"))
    if not probes:
        raise UserError(f"no scene given and no probe scenes in {PROBES}")
    return probes


def _check_usage(args, scenes):
    if args.image and args.native:
        raise UserError("--image and --native exclude each other")
    if args.image and len(scenes) != 1:
        raise UserError(f"--image diagnoses one scene, {len(scenes)} given")
    if not args.timeout > 0:
        raise UserError(f"--timeout must be positive, found {args.timeout:g}")
    for scene in scenes:
        if Path(scene).suffix.lower() == ".xml":
            raise UserError(f"{scene}: diagnose reads the text format, not Mitsuba XML")


def _read_image(path):
    from ..imageio import read_ppm_file

    try:
        return read_ppm_file(path)
    except (ValueError, OSError) as e:
        raise UserError(f"{path}: not a readable PPM: {e}") from None


def _run_tracer(native, scene, args, index, count):
    """(imageio.PpmFile, base) of the tracer on the scene, or (why there is none, None)."""
    from .inputs import student_image

    print(f"[{index}/{count}] {scene}: running {native}", file=sys.stderr, flush=True)
    run_, base = student_image(
        lambda path: native_runner.run_native(native, path, timeout_s=args.timeout), scene)
    if base is not None:
        print(f"{scene}: the tracer gave no image of the scene as written; its image of the "
              f"scene in the sample files' layout is diagnosed", file=sys.stderr)
    return (run_.ppm, base) if run_.ok else (run_.failure, None)


def diagnose_images(scenes, given, bases, *, tracer=None, threads=None):
    """[Diagnosis or None] per scene; ``given`` holds per scene the student's image, or the
    reason there is none (a string: the tracer crashed, ...), which gets None; ``bases``: the
    text each image was made from where it is not the file (inputs.student_image)."""
    from .search import default_renderer, diagnose_suite

    cases = [(scene, image, default_renderer(scene, threads=threads), base)
             for scene, image, base in zip(scenes, given, bases) if not isinstance(image, str)]
    found = iter(diagnose_suite(cases, tracer=tracer))
    return [None if isinstance(image, str) else next(found) for image in given]


# ---- stdout ------------------------------------------------------------------------------

def print_catalogue():
    from .catalogue import CATALOGUE

    width = max(len(m) for m in CATALOGUE)
    head = f"{'id':<{width}}  {'engine':<10}  summary / rule / fix"
    lines = [head, "-" * len(head)]
    indent = " " * (width + 14)
    for m in CATALOGUE.values():
        wrapped = []
        for label, text in (("", m.summary), ("rule: ", m.rule), ("fix: ", m.fix)):
            wrapped.extend(textwrap.wrap(label + text, 100 - len(indent)) or [""])
        lines.append(f"{m.id:<{width}}  {m.engine:<10}  {wrapped[0]}")
        lines.extend(indent + w for w in wrapped[1:])
    lines.append(f"{len(CATALOGUE)} mistakes; engine: integrator = a switch of ceng2mi's "
                 f"integrator, native = a native variant, input = the tracer on a rewritten "
                 f"scene")
    print("\n".join(lines))


def format_summary(diagnoses):
    from .catalogue import CATALOGUE

    named = {}
    for d in diagnoses:
        for mistake in d.mistakes if d else ():
            named.setdefault(mistake, []).append(Path(d.scene).name)
    lines = ["", "summary"]
    if not named:
        unexplained = [Path(d.scene).name for d in diagnoses if d and d.verdict != "no mistake found"]
        lines.append("unexplained differences in " + ", ".join(unexplained) if unexplained
                     else "no mistake found")
        return lines
    for mistake, where in named.items():
        m = CATALOGUE.get(mistake)
        lines.append(f"{mistake} ({len(where)} scene{'s' * (len(where) > 1)}: {', '.join(where)})")
        if m:
            lines.append(f"  {m.summary}")
            lines.append(f"  fix: {m.fix}")
    return lines


def suite_json(diagnoses, given):
    scenes = []
    for d, image in zip(diagnoses, given):
        scenes.append(d.to_json() if d else {"scene": None, "verdict": "no image",
                                             "failure": image})
    named = sorted({m for d in diagnoses if d for m in d.mistakes})
    return {"mistakes": named, "scenes": scenes}


# ---- report folder -----------------------------------------------------------------------

def write_report(folder, diagnoses, given, checkup=None):
    from ..compare.image_diff import write_panels, write_unclamped
    from ..imageio import atomic_write

    stems = [Path(d.scene).stem if d else f"scene-{i}" for i, d in enumerate(diagnoses, 1)]
    for d, stem in zip(diagnoses, stems):
        if d is None:
            continue
        files = []
        for f in d.findings:
            name = f"{stem}-{f.id}.png"
            panels = [("your image", d.student), ("expected", d.correct)]
            if f.id in d.variant_images:
                panels.append((f"expected with {f.id}", d.variant_images[f.id]))
            panels.append((f"pixels {f.id} explains ({f.pixels})", d.explained_masks[f.id]))
            write_panels(folder / name, panels, title=f"{Path(d.scene).name}: {f.id} explains {100 * f.share:.1f}% of the "
                     f"{d.differing} differing pixels")
            files.append(name)
        if d.output_file is not None and d.output_file.out_of_range:
            files.append(f"{stem}-unclamped.png")
            write_unclamped(folder / files[-1], d.output_file, "your image")
        if not d.findings and d.differing:
            name = f"{stem}-unexplained.png"
            panels = [("your image", d.student), ("expected", d.correct)]
            if d.student_differs is not None:
                panels.append(("pixels that differ", d.student_differs))
            write_panels(folder / name, panels,
                         title=f"{Path(d.scene).name}: {d.unexplained} pixels unexplained")
            files.append(name)
        d.report_files = files
    data = suite_json(diagnoses, given)
    if checkup is not None:
        data["checkup"] = checkup.to_json()
    for row, d in zip(data["scenes"], diagnoses):
        if d is not None:
            row["files"] = d.report_files
    text = json.dumps(data, indent=2) + "\n"
    atomic_write(folder / "diagnosis.json", lambda tmp: Path(tmp).write_text(text))
