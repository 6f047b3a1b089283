"""Disguised copies of a C++ tracer, as a student hiding a copy would make them.

Each disguise takes {relative path: text} and returns a new one; none of them needs the code to
compile (the detector reads it as text), but each keeps it plausible: consistent renames, whole
top-level definitions moved, comments rewritten, files split or merged, dead code that a
compiler would accept.
"""

import re

KEYWORDS = set("""alignas alignof and asm auto bool break case catch char char16_t char32_t class
const constexpr const_cast continue decltype default delete do double dynamic_cast else enum
explicit export extern false float for friend goto if inline int long mutable namespace new
noexcept not nullptr operator or private protected public register reinterpret_cast return short
signed sizeof static static_assert static_cast struct switch template this thread_local throw
true try typedef typeid typename union unsigned using virtual void volatile wchar_t while
define include ifdef ifndef endif pragma once elif defined error undef line
main argc argv size_t uint8_t uint16_t uint32_t uint64_t int64_t int32_t std""".split())
TOKEN = re.compile(r'//[^\n]*|/\*.*?\*/|"(?:\\.|[^"\\\n])*"|\'(?:\\.|[^\'\\\n])*\'|'
                   r'[A-Za-z_][A-Za-z0-9_]*|\s+|.', re.S)


def _library_names(files):
    """Names that belong to the standard library (after std::, or members called on its types)
    and the headers' names: a renamer leaves them, or the code would not mean the same."""
    keep = set(KEYWORDS)
    for text in files.values():
        keep.update(re.findall(r"std::([A-Za-z_]\w*)", text))
        keep.update(re.findall(r"#include\s*[<\"]([\w./]+)[>\"]", text))
        keep.update(re.findall(r"_mm\w+|__m\w+", text))
    keep.update("push_back emplace_back size begin end data resize reserve clear empty insert "
                "find count first second c_str substr append erase front back swap get reset "
                "load store fetch_add join what value".split())
    return keep


def rename_identifiers(files):
    """Every identifier of the program's own gets a new name, the same one everywhere."""
    keep = _library_names(files)
    mapping = {}

    def new_name(word):
        if word not in mapping:
            parts = [p for p in re.split(r"_|(?<=[a-z])(?=[A-Z])", word) if p]
            mapping[word] = "m" + "".join(p.capitalize() for p in parts) + "X"
        return mapping[word]

    out = {}
    for path, text in files.items():
        pieces = []
        for tok in TOKEN.findall(text):
            if re.fullmatch(r"[A-Za-z_]\w*", tok) and tok not in keep and not tok.isupper():
                tok = new_name(tok)
            pieces.append(tok)
        out[path] = "".join(pieces)
    return out


def top_level_chunks(text):
    """The text cut at blank lines outside braces and preprocessor conditionals."""
    chunks, current, depth, conditional = [], [], 0, 0
    for line in text.splitlines(keepends=True):
        stripped = line.strip()
        if stripped.startswith("#if"):
            conditional += 1
        elif stripped.startswith("#endif"):
            conditional -= 1
        code = re.sub(r'//.*|"(?:\\.|[^"\\])*"|\'(?:\\.|[^\'\\])*\'', "", line)
        depth += code.count("{") - code.count("}")
        current.append(line)
        if not stripped and depth <= 0 and conditional <= 0:
            chunks.append("".join(current))
            current = []
    if current:
        chunks.append("".join(current))
    return chunks


def reorder_functions(files):
    """The top-level definitions of each file in reverse order (the includes stay first)."""
    out = {}
    for path, text in files.items():
        chunks = top_level_chunks(text)
        head = [c for c in chunks if c.lstrip().startswith(("#include", "#pragma"))]
        rest = [c for c in chunks if c not in head]
        out[path] = "".join(head + rest[::-1])
    return out


def _without_comments(text):
    return "".join("" if tok.startswith(("//", "/*")) else tok for tok in TOKEN.findall(text))


def restyle(files):
    """Comments removed and new ones written, tabs for indentation, opening braces on their own
    line (Allman), blank lines collapsed."""
    out = {}
    for path, text in files.items():
        lines = []
        for i, line in enumerate(_without_comments(text).splitlines()):
            if not line.strip():
                if lines and lines[-1].strip():
                    lines.append("")
                continue
            indent = len(line) - len(line.lstrip(" "))
            body = "\t" * (indent // 4) + line.strip()
            if body.endswith("{") and len(body.strip()) > 1 and not body.lstrip().startswith("#"):
                lines.append(body[:-1].rstrip())
                lines.append("\t" * (indent // 4) + "{")
            else:
                lines.append(body)
            if i % 17 == 5:
                lines.append("\t" * (indent // 4) + f"/* step {i // 17 + 1} of the algorithm */")
        out[path] = "\n".join(lines) + "\n"
    return out


def merge_and_split(files):
    """Every header and source merged into one file, then that file cut in two halves at a
    top-level boundary: raytracer.cpp and raytracer_part2.cpp."""
    order = sorted(files, key=lambda p: (not p.endswith(".h"), p))
    merged = "".join(_drop_own_includes(files[p], files) for p in order)
    chunks = top_level_chunks(merged)
    half = len(chunks) // 2
    return {"raytracer.cpp": "".join(chunks[:half]), "raytracer_part2.cpp": "".join(chunks[half:])}


def _drop_own_includes(text, files):
    names = {p.rsplit("/", 1)[-1] for p in files}
    return "".join(line for line in text.splitlines(keepends=True)
                   if not re.match(r'\s*#include\s*"([^"]+)"', line)
                   or re.match(r'\s*#include\s*"([^"]+)"', line).group(1) not in names)


DEAD_FUNCTIONS = [
    "static int unused_counter_{i}(int n) {{\n    int total = 0;\n"
    "    for (int j = 0; j < n; ++j) total += j * {i};\n    return total;\n}}\n\n",
    "static double never_called_{i}(double a, double b) {{\n    if (a > b) return a - b * {i}.0;\n"
    "    return b / (a + {i}.5);\n}}\n\n",
    "static bool debug_flag_{i}() {{\n    static bool seen = false;\n    seen = !seen;\n"
    "    return seen && {i} > 100;\n}}\n\n",
]


def add_dead_code(files):
    """An unused function after every third top-level definition, and a dead statement at the
    top of every function body that starts with a brace on its line's end."""
    out, n = {}, 0
    for path, text in files.items():
        pieces = []
        for j, chunk in enumerate(top_level_chunks(text)):
            pieces.append(chunk)
            if j % 3 == 2 and path.endswith((".cpp", ".c")):
                pieces.append(DEAD_FUNCTIONS[n % len(DEAD_FUNCTIONS)].format(i=n + 1))
                n += 1
        out[path] = "".join(pieces)
    return out


def all_disguises(files):
    return restyle(add_dead_code(merge_and_split(reorder_functions(rename_identifiers(files)))))


DISGUISES = {"renamed": rename_identifiers, "reordered": reorder_functions,
             "restyled": restyle, "merged-split": merge_and_split, "dead-code": add_dead_code,
             "all-disguises": all_disguises}
