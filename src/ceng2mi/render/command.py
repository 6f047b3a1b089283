"""``ceng2mi render``: a scene (.txt, or an exported .xml) to the homework PPM, EXR and PNG.

Bad input behaves as the native tracer: one ``FILE:LINE: message`` line, exit status 2, nothing
written and any old output left as it was (the images are written only after a successful
render, each through a temporary file renamed into place).
"""

import sys

from .engine import DEFAULT_VARIANT, VARIANTS


def add_arguments(p):
    p.add_argument("input", help="scene file: the homework .txt format, or a ceng2mi .xml export")
    p.add_argument("-o", "--output", default="output.ppm",
                   help="8-bit PPM, truncated as RULES.md says (default: output.ppm here)")
    p.add_argument("--exr", metavar="FILE", help="also write the unclamped float image (OpenEXR)")
    p.add_argument("--png", metavar="FILE", help="also write an 8-bit PNG preview")
    p.add_argument("--variant", default=DEFAULT_VARIANT, choices=VARIANTS,
                   help=f"Mitsuba variant (default {DEFAULT_VARIANT})")
    p.add_argument("--threads", type=int, metavar="N", help="Dr.Jit threads (default: all cores)")
    p.add_argument("--reflection-miss", choices=("background", "black"), default=None,
                   help="what a mirror ray that hits nothing adds (default: background)")
    p.add_argument("--precise", choices=("auto", "on", "off"), default="auto",
                   help="double-precision hit points (default auto: where float32 alone is "
                        "not exact: a shadow epsilon tiny against the scene, a light on a "
                        "surface)")
    p.add_argument("--cache-dir", metavar="DIR",
                   help="Dr.Jit kernel cache folder (default: $DRJIT_CACHE_DIR or ~/.drjit)")
    p.add_argument("-q", "--quiet", action="store_true", help="no summary line")
    # The command ends with os._exit once its images are written (cli._exit_without_teardown).
    p.set_defaults(exit_without_teardown=True)


def run(args):
    from .. import imageio
    from .engine import render_file

    result = render_file(args.input, variant=args.variant, threads=args.threads,
                         reflection_miss=args.reflection_miss, cache_dir=args.cache_dir,
                         precise=args.precise)
    for w in result.warnings:
        print(w, file=sys.stderr)
    if result.scene is not None:  # outside the range float32 renders exactly (bench-measured)
        from .exactness import check_float32_range

        # Precise mode (double-precision hit points, see render.wants_precise) has its own,
        # lower threshold; an epsilon within double rounding (zero) is below both, and there
        # the edge decisions decide every ray leaving a surface as native does.
        checks = check_float32_range(result.scene, True, result.epsilon_decided) \
            if result.precise else result.float32_warnings  # (computed: it decided 'auto')
        for w in checks:
            print(f"{args.input}: {w}", file=sys.stderr)
    rgb8 = imageio.to_8bit(result.image)
    written = []
    writers = [(args.output, imageio.write_ppm, rgb8), (args.exr, imageio.write_exr, result.image),
               (args.png, imageio.write_png, rgb8)]
    for path, write, image in writers:
        if not path:
            continue
        try:
            write(path, image)
        except OSError as e:  # as the native tracer: one line, exit status 1
            print(f"ceng2mi: cannot write '{path}': {e.strerror or e}", file=sys.stderr)
            return 1
        written.append(path)
    if not args.quiet:
        h, w, _ = result.image.shape
        t = result.timings
        variant = result.variant + (", precise" if result.precise else "")
        print(f"ceng2mi: {args.input} -> {', '.join(written)}: {w}x{h}, {variant}, "
              f"parse {t['parse'] * 1e3:.0f} ms, load {t['load'] * 1e3:.0f} ms, "
              f"render {t['render'] * 1e3:.0f} ms, total {t['total'] * 1e3:.0f} ms",
              file=sys.stderr)
    return 0
