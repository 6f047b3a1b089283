#!/usr/bin/env python3
"""Kernels compiled again for a literal: renders scenes cold in one process and groups the
compiled kernels by their LLVM code with every integer masked. A group of two or more is a
kernel that a size or count baked in as a literal compiles once per value (docs/render.md,
"Sizes as inputs, not literals").

    scripts/kernels-alike.py SCENE [SCENE ...]
"""

import argparse
import collections
import re
import tempfile


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenes", nargs="+")
    args = parser.parse_args()
    from ceng2mi.render import engine

    with tempfile.TemporaryDirectory() as cache:  # (an empty kernel cache: every kernel compiles)
        first = engine.load_scene(args.scenes[0], cache_dir=cache)[0]
        import drjit as dr

        dr.set_flag(dr.JitFlag.KernelHistory, True)
        dr.kernel_history()
        groups, total = collections.defaultdict(list), 0.0
        for path in args.scenes:
            engine.render_loaded(first if path == args.scenes[0] else engine.load_scene(path)[0])
            for k in dr.kernel_history():
                if k["type"] != dr.KernelType.JIT or k["cache_hit"] or k["cache_disk"]:
                    continue
                code = re.sub(r"@drjit_[0-9a-f]+", "@kernel", k["ir"].getvalue())
                ms = k["codegen_time"] + k["backend_time"]
                total += ms
                groups[re.sub(r"\b\d+\b", "N", code)].append((path, k["operation_count"], ms, code))
    again = 0.0
    for alike in sorted(groups.values(), key=lambda g: -sum(x[2] for x in g[1:])):
        if len(alike) < 2:
            continue
        again += sum(x[2] for x in alike[1:])
        a, b = (x[3].splitlines() for x in alike[:2])
        differ = [(p.strip(), q.strip()) for p, q in zip(a, b) if p != q][:2]
        print(f"{len(alike)} kernels of {alike[0][1]} ops alike, "
              f"{sum(x[2] for x in alike[1:]):.0f} ms again; first differences: {differ}")
    print(f"compiled {total:.0f} ms, {again:.0f} ms of it for kernels alike but for literals")


if __name__ == "__main__":
    main()
