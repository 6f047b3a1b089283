"""Random, plausible C++ for the similarity tests and benchmark: every seed writes a different
program (its own names, types, statements and their order), so two seeds are as independent
as two students; a copy is the same seed's text, disguised by the caller.
"""

import random
import re

WORDS = ("ray hit light colour normal point scene mesh face vertex camera pixel image depth "
         "shadow mirror sample bound box node child index count weight value factor angle "
         "radius centre origin target width height row column total result buffer offset "
         "scale limit step grid cell edge area volume texture filter accum gain bias").split()
TYPES = ("int", "double", "float", "long", "unsigned", "size_t")
OPS = ("+", "-", "*", "/")


class _Writer:
    def __init__(self, seed):
        self.rng = random.Random(seed)
        self.functions = []  # (name, arity)

    def name(self, parts=2):
        return "_".join(self.rng.choice(WORDS) for _ in range(parts)) + str(self.rng.randrange(100))

    def expr(self, names, depth=0):
        r = self.rng.random()
        if depth > 2 or r < 0.3:
            return self.rng.choice(names) if self.rng.random() < 0.7 else \
                f"{self.rng.uniform(0, 10):.{self.rng.randrange(1, 4)}f}"
        if r < 0.45 and self.functions:
            fn, arity = self.rng.choice(self.functions)
            return f"{fn}({', '.join(self.expr(names, depth + 1) for _ in range(arity))})"
        if r < 0.55:
            return f"std::{self.rng.choice(('sqrt', 'fabs', 'floor', 'exp'))}" \
                   f"({self.expr(names, depth + 1)})"
        return f"({self.expr(names, depth + 1)} {self.rng.choice(OPS)} " \
               f"{self.expr(names, depth + 1)})"

    def block(self, names, indent, budget):
        lines, names = [], list(names)
        pad = "    " * indent
        while budget > 0:
            r = self.rng.random()
            if r < 0.4 or indent > 3:
                var = self.name(1)
                lines.append(f"{pad}{self.rng.choice(TYPES)} {var} = {self.expr(names)};")
                names.append(var)
                budget -= 1
            elif r < 0.55:
                lines.append(f"{pad}{self.rng.choice(names)} {self.rng.choice(OPS)}= "
                             f"{self.expr(names)};")
                budget -= 1
            elif r < 0.7:
                i = self.name(1)
                lines.append(f"{pad}for (int {i} = 0; {i} < {self.rng.randrange(2, 64)}; ++{i}) {{")
                inner = self.block(names + [i], indent + 1, min(budget, self.rng.randrange(2, 6)))
                lines += inner + [f"{pad}}}"]
                budget -= len(inner) + 2
            elif r < 0.85:
                lines.append(f"{pad}if ({self.expr(names)} > {self.expr(names)}) {{")
                inner = self.block(names, indent + 1, min(budget, self.rng.randrange(1, 5)))
                lines += inner + [f"{pad}}}"]
                budget -= len(inner) + 2
            else:
                lines.append(f"{pad}// {' '.join(self.rng.choice(WORDS) for _ in range(6))}")
                budget -= 1
        return lines

    def function(self, lines):
        name, arity = self.name(), self.rng.randrange(1, 4)
        params = [self.name(1) for _ in range(arity)]
        kind = self.rng.choice(("double", "int", "float"))
        head = f"{kind} {name}({', '.join(f'{self.rng.choice(TYPES)} {p}' for p in params)}) {{"
        body = self.block(params, 1, lines - 3)
        self.functions.append((name, arity))
        return [head] + body + [f"    return {self.expr(params)};", "}", ""]


def program(seed, lines=2000, files=4):
    """{file name: text}: about ``lines`` lines in ``files`` files, all written from ``seed``."""
    w = _Writer(seed)
    out = {}
    per_file = lines // files
    for f in range(files):
        text = ["#include <cmath>", "#include <vector>", ""]
        while len(text) < per_file:
            text += w.function(w.rng.randrange(8, 40))
        out[f"{w.name(1)}_{f}.cpp"] = "\n".join(text) + "\n"
    return out


def disguised(files, seed):
    """A copy as a student would hide it: every name changed, the functions of each file in
    reverse order, all files merged into one."""
    rng = random.Random(seed)
    names = {}

    def rename(match):
        word = match.group(0)
        if word not in names:
            first, second = rng.choice(WORDS), rng.choice(WORDS)
            names[word] = f"{first.capitalize()}{second.capitalize()}{len(names)}"
        return names[word]

    merged = []
    for path in sorted(files):
        head, *functions = files[path].split("\n\n")
        merged += [head] + functions[::-1]
    text = re.sub(r"\b[a-z]+(?:_[a-z]+)?\d+\b", rename, "\n\n".join(merged))
    return {"main.cpp": text}
