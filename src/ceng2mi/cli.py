"""The ``ceng2mi`` command: subcommands render, export, compare, bench, diagnose, grade,
autograder.

Each subcommand lives in its own module with ``add_arguments(parser)`` and ``run(args)``;
errors the user can fix (``UserError``) become one line on stderr and exit status 2.
"""

import argparse
import importlib
import os
import sys

from . import __version__
from .scene.errors import SceneError, UserError

# subcommand -> (module, one-line help)
SUBCOMMANDS = {
    "render": ("ceng2mi.render.command", "render a scene (.txt or exported .xml) to PPM/EXR/PNG"),
    "export": ("ceng2mi.export.command", "write the scene as Mitsuba 3 XML (+ PLY meshes)"),
    "compare": ("ceng2mi.compare.command", "compare a native tracer's images with ceng2mi's"),
    "bench": ("ceng2mi.bench.command", "speed against accuracy, stability and scaling charts"),
    "diagnose": ("ceng2mi.diagnose.command", "which rules a tracer breaks: the mistakes that "
                                             "explain its images"),
    "grade": ("ceng2mi.grade.command", "grade a class of submissions into a gradebook"),
    "autograder": ("ceng2mi.gradescope.command", "write a Gradescope autograder zip that grades "
                                                 "one submission as grade does"),
    "similarity": ("ceng2mi.similarity.command", "how alike a class's C/C++ sources are, "
                                                 "with each other and known code"),
}


def build_parser(argv=None):
    """The parser, with the arguments of the subcommand ``argv`` names (the first word that is
    not an option: the top level has no options that take a value). Only that subcommand's
    module is imported: ``ceng2mi render`` does not pay for grade's Dask and Jinja2."""
    argv = sys.argv[1:] if argv is None else argv
    chosen = next((a for a in argv if not a.startswith("-")), None)
    parser = argparse.ArgumentParser(
        prog="ceng2mi",
        description="The ray-tracing homework's scene format on Mitsuba 3: render, export, "
                    "compare with a native tracer, diagnose its mistakes, grade a class, "
                    "benchmark.")
    parser.add_argument("--version", action="version", version=f"ceng2mi {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module_name, help_text) in SUBCOMMANDS.items():
        p = sub.add_parser(name, help=help_text, description=help_text)
        if name == chosen:
            module = importlib.import_module(module_name)
            module.add_arguments(p)
            p.set_defaults(run=module.run)
    return parser


def main(argv=None):
    # Before numpy is first imported (build_parser imports the subcommand): numpy's OpenBLAS
    # starts a thread per core that spins for a while, 50-60 ms of CPU for nothing, as
    # ceng2mi does no linear algebra worth threads. A value the user set wins.
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    args = build_parser(argv).parse_args(argv)
    try:
        status = args.run(args) or 0
    except UserError as e:
        # A scene error is the exact line the native tracer prints; others get our prefix.
        print(str(e) if isinstance(e, SceneError) else f"ceng2mi: {e}", file=sys.stderr)
        status = 2
    except KeyboardInterrupt:
        print("ceng2mi: interrupted", file=sys.stderr)
        status = 130
    if argv is None and getattr(args, "exit_without_teardown", False):
        _exit_without_teardown(status)
    return status


def _exit_without_teardown(status):
    """End the process now, skipping Python's and Mitsuba's teardown.

    For subcommands that ask for it (``ceng2mi render``), and only when ``main()`` parses the
    process's own command line (the console script, ``python -m ceng2mi``); ``main([...])``
    from Python returns as before. By then every output
    is complete: written to a temporary file, closed and renamed into place (imageio), and
    Dr.Jit writes a kernel to its cache when it compiles it. What is left is freeing memory the
    OS frees anyway: Mitsuba's scene, Embree's BVH, Dr.Jit and LLVM shutting down, Python's
    modules; about 60 ms for a 1M-triangle scene, 5 % of that command.
    """
    sys.stdout.flush()
    sys.stderr.flush()
    os._exit(status)


if __name__ == "__main__":
    sys.exit(main())
