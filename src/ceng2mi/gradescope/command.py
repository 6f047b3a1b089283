"""``ceng2mi autograder --scenes FILES... [--hidden-scenes FILES...] -o autograder.zip``.

Writes a Gradescope autograder: ``setup.sh`` and ``run_autograder`` at the zip's root (Gradescope's
"Autograder Specifications"), and beside them what ``run_autograder`` needs in
``/autograder/source``: ``config.json`` (scenes, points, visibility, grade's limits and pass
rule), ``scenes/STEM.txt``, ceng2mi's images ``expected/STEM.ppm``, ceng2mi itself
(``python/``) and its pinned dependencies (``requirements.txt``), and the native tracer's
sources with the Makefile (the diagnosis of a failure compares with ``./Raytracer`` and its
mistake variants; setup.sh builds ``Raytracer`` and the build with the mistake switches).

ceng2mi's images are rendered here, once, not in the container for every submission: each
student is graded against the same images, the ones the instructor made and can look at; a
verdict needs only numpy in the container (Mitsuba and libLLVM only for the diagnosis of a
failure); and a submission's run does not pay for the renders.
"""

import importlib.metadata
import importlib.resources
import importlib.util
import json
import tempfile
import zipfile
from argparse import Namespace
from pathlib import Path

from .. import REPO
from ..imageio import atomic_write
from ..scene.errors import UserError
from .results import VISIBILITIES

DEFAULT_POINTS = 10.0
SCRIPTS = ("setup.sh", "run_autograder")
PACKAGES = ("ceng2mi", "ceng2mi_plugins")
# The native reference as `make` builds it (relative to the source tree; exec bit kept).
NATIVE_TREE = ("Makefile", "native/*.cpp", "native/*.h", "scripts/build-mistake-variant.sh")


def add_arguments(parser):
    from ..compare import native_runner
    from ..compare.command import DEFAULT_OFF_BY_1_PCT, DEFAULT_TOLERANCE_PCT
    from ..grade.command import DEFAULT_BUILD_TIMEOUT_S, DEFAULT_MEMORY

    parser.add_argument("--scenes", nargs="+", required=True, metavar="FILE",
                        help="scenes whose tests students always see")
    parser.add_argument("--hidden-scenes", nargs="+", default=[], metavar="FILE",
                        dest="hidden_scenes",
                        help="scenes whose tests students see only later (--hidden-until)")
    parser.add_argument("--hidden-until", choices=[v for v in VISIBILITIES if v != "visible"],
                        default="after_due_date", dest="hidden_until",
                        help="when the hidden scenes' tests show: Gradescope's visibility "
                             "(default %(default)s)")
    parser.add_argument("-o", "--output", required=True, metavar="ZIP",
                        help="the autograder zip to write (replaced only when complete)")
    parser.add_argument("--points", type=float, default=DEFAULT_POINTS, metavar="N",
                        help="points of each scene (default %(default)s)")
    parser.add_argument("--timeout", metavar="S", type=float,
                        default=native_runner.DEFAULT_TIMEOUT_S,
                        help="wall time per scene, in seconds (default %(default)s; "
                             "Gradescope's own limit for the whole run is set on its site)")
    parser.add_argument("--build-timeout", metavar="S", type=float, dest="build_timeout",
                        default=DEFAULT_BUILD_TIMEOUT_S,
                        help="wall time for make, in seconds (default %(default)s)")
    parser.add_argument("--memory", metavar="SIZE", default=DEFAULT_MEMORY,
                        help="memory of the build and of each run (default %(default)s)")
    parser.add_argument("--tolerance", metavar="PCT", type=float, default=DEFAULT_TOLERANCE_PCT,
                        help="as compare's --tolerance (default %(default)s)")
    parser.add_argument("--tolerance-off-by-1", metavar="PCT", type=float,
                        default=DEFAULT_OFF_BY_1_PCT, dest="tolerance_off_by_1",
                        help="as compare's --tolerance-off-by-1 (default %(default)s)")
    parser.add_argument("--isolation", default="auto",
                        choices=["auto", "bubblewrap", "other-user", "limits-only"],
                        help="how run_autograder isolates the student's code (default "
                             "%(default)s: bubblewrap where the container allows it, else as "
                             "another user)")
    parser.add_argument("--threads", type=int, metavar="N",
                        help="threads for ceng2mi's renders of the scenes (default: all cores)")


def run(args):
    from ..compare.command import _report_stems, parse_scenes
    from ..grade.command import parse_size, render_expected

    memory_bytes = parse_size(args.memory)
    for name in ("timeout", "build_timeout", "points"):
        if not getattr(args, name) > 0:
            raise UserError(f"--{name.replace('_', '-')} must be positive, "
                            f"found {getattr(args, name):g}")
    files = list(args.scenes) + list(args.hidden_scenes)
    for scene in files:
        if Path(scene).suffix.lower() == ".xml":
            raise UserError(f"{scene}: a student's tracer reads the text format, not Mitsuba XML")
    parse_scenes(files)  # an invalid scene: FILE:LINE: message, before anything is written
    out = Path(args.output)
    if not out.parent.is_dir():
        raise UserError(f"-o {out}: no folder {out.parent}")
    stems = _report_stems(files)
    scenes = [{"stem": stem, "name": Path(f).name, "points": args.points,
               "visibility": "visible" if i < len(args.scenes) else args.hidden_until}
              for i, (stem, f) in enumerate(zip(stems, files))]
    config = {"scenes": scenes, "timeout": args.timeout, "build_timeout": args.build_timeout,
              "memory_bytes": memory_bytes, "tolerance": args.tolerance,
              "tolerance_off_by_1": args.tolerance_off_by_1, "isolation": args.isolation}
    with tempfile.TemporaryDirectory(prefix="ceng2mi-autograder-") as tmp:
        expected = render_expected(Path(tmp), list(zip(stems, map(str, files))),
                                   Namespace(threads=args.threads))
        atomic_write(out, lambda path: write_zip(path, config, files, expected))
    total = args.points * len(files)
    print(f"{out}: {len(args.scenes)} visible and {len(args.hidden_scenes)} hidden scenes, "
          f"{total:g} points; upload it on Gradescope's Configure Autograder page "
          f"(base image Ubuntu 22.04 or 24.04)")
    return 0


def write_zip(path, config, scene_files, expected):
    """The autograder zip: Gradescope's two scripts at the root (executable), the rest as
    /autograder/source sees it. Entries in a fixed order with a fixed date: the same inputs
    give the same zip."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as z:
        for name in SCRIPTS:
            text = importlib.resources.files(__package__).joinpath(name).read_text()
            _add(z, name, text.encode(), 0o755)
        _add(z, "config.json", json.dumps(config, indent=2, sort_keys=True).encode())
        _add(z, "requirements.txt", "".join(f"{r}\n" for r in requirements()).encode())
        for scene, f in zip(config["scenes"], scene_files):
            _add(z, f"scenes/{scene['stem']}.txt", Path(f).read_bytes())
            _add(z, f"expected/{scene['stem']}.ppm", Path(expected[scene["stem"]]).read_bytes())
        for package in PACKAGES:
            root = Path(importlib.util.find_spec(package).origin).parent
            for file in sorted(root.rglob("*")):
                if file.is_file() and "__pycache__" not in file.parts and file.suffix != ".pyc":
                    _add(z, f"python/{package}/{file.relative_to(root)}", file.read_bytes())
        for file in native_tree():
            _add(z, str(file.relative_to(REPO)), file.read_bytes(), file.stat().st_mode & 0o777)


def native_tree():
    """The native tracer's files of the source tree ceng2mi runs from (none from a wheel)."""
    return sorted(f for pattern in NATIVE_TREE for f in REPO.glob(pattern))


def requirements():
    """ceng2mi's own pinned dependencies (pyproject.toml's), not the test extras."""
    return sorted(r for r in importlib.metadata.requires("ceng2mi") or () if "extra ==" not in r)


def _add(z, name, data, mode=0o644):
    info = zipfile.ZipInfo(name, date_time=(2020, 1, 1, 0, 0, 0))
    info.external_attr = (0o100000 | mode) << 16  # a regular file with these permissions
    info.compress_type = zipfile.ZIP_DEFLATED
    z.writestr(info, data)
