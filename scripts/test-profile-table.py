#!/usr/bin/env python3
"""The test profile (CENG2MI_TEST_PROFILE=FILE, tests/conftest.py) as a markdown table: seconds
and new kernels per test file, slowest first, over every xdist process's FILE.gwN.

    scripts/test-profile-table.py FILE [--top N]
"""

import argparse
import collections
import glob
import json


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("profile")
    parser.add_argument("--top", type=int, default=25)
    args = parser.parse_args()
    seconds, kernels, tests = collections.Counter(), collections.Counter(), collections.Counter()
    for path in glob.glob(args.profile) + glob.glob(f"{args.profile}.gw*"):
        for nodeid, entry in json.load(open(path)).items():
            file = nodeid.split("::")[0]
            seconds[file] += entry["seconds"]
            kernels[file] += entry["kernels"]
            tests[file] += 1
    print(f"{sum(tests.values())} tests, {sum(seconds.values()):.0f} s in all "
          f"(set-up included; the sum over processes, not the wall time)\n")
    print("| file | tests | s | new kernels |\n| --- | ---: | ---: | ---: |")
    for file, s in seconds.most_common(args.top):
        print(f"| `{file}` | {tests[file]} | {s:.0f} | {kernels[file]} |")


if __name__ == "__main__":
    main()
