"""The similarity tests' class, written once per session: our native tracer, disguised copies
of it, independent solutions in three styles, two students who share only a vendored Eigen
(and two who share the same code outside any library), a copy of a corpus entry, and the
submissions that cannot be compared (no C++, empty, a 50 MB file, binary, links)."""

import io
import os
import shutil
import sys
import tarfile
from pathlib import Path

HERE = Path(__file__).resolve().parent
REPO = HERE.parents[1]
sys.path.insert(0, str(HERE))

from disguise import DISGUISES, rename_identifiers, restyle  # noqa: E402

from ceng2mi.similarity.generate import program  # noqa: E402

SOLUTIONS = HERE / "solutions"
HUGE_BYTES = 50 << 20
EIGEN_NOTICE = ("// This file is part of Eigen, a lightweight C++ template library\n"
                "// for linear algebra.\n")


def native_files():
    return {p.name: p.read_text() for p in sorted((REPO / "native").iterdir())
            if p.suffix in (".cpp", ".h")}


def solution(name):
    return {p.name: p.read_text() for p in sorted((SOLUTIONS / name).iterdir())}


def write(folder, files):
    for path, text in files.items():
        target = folder / path
        target.parent.mkdir(parents=True, exist_ok=True)
        target.write_text(text) if isinstance(text, str) else target.write_bytes(text)
    folder.mkdir(parents=True, exist_ok=True)
    return folder


def fake_eigen():
    """A vendored library's tree: Eigen/Dense (no extension) and long headers with its notice."""
    files = {"Eigen/Dense": "#include \"src/Core/Matrix.h\"\n"}
    for i, (name, text) in enumerate(program(9000, lines=1600, files=2).items()):
        files[f"Eigen/src/Core/Part{i}.h"] = EIGEN_NOTICE + text
    return files


def write_class(root):
    """(submissions folder, corpus folder)."""
    subs, corpus = root / "submissions", root / "corpus"
    original = native_files()
    write(subs / "original", original)
    for name, disguise in DISGUISES.items():
        write(subs / name, disguise(original))
    write(subs / "procedural", solution("procedural"))
    write(subs / "objects", solution("objects"))
    # The third style is a known public tracer; a student copied it and renamed everything.
    write(corpus / "public-tracer", solution("modern"))
    write(corpus / "last-year", program(77, lines=800, files=2))
    write(subs / "from-corpus", restyle(rename_identifiers(solution("modern"))))
    eigen = fake_eigen()
    write(subs / "eigen-a", {**eigen, "main.cpp": _own(1)})
    # eigen-b also keeps one of its headers elsewhere: known by its notice alone.
    write(subs / "eigen-b", {**eigen, "src/main.cpp": _own(2),
                             "src/lib/dense_ops.h": EIGEN_NOTICE + _own(8)})
    shared = {p.replace("Eigen/src/Core/", "linalg/"): t.replace(EIGEN_NOTICE, "")
              for p, t in eigen.items() if p.endswith(".h")}
    write(subs / "shares-code-a", {**shared, "main.cpp": _own(3)})
    write(subs / "shares-code-b", {**shared, "main.cpp": _own(4)})
    write(subs / "no-cpp", {"Makefile": "all:\n\techo no\n", "README.txt": "nothing here\n"})
    (subs / "empty").mkdir()
    huge = write(subs / "huge", {"main.cpp": _own(5), "notes.md": "a big table\n"})
    with open(huge / "table.cpp", "wb") as f:
        f.truncate(HUGE_BYTES)  # 50 MB of zeros
    write(subs / "odd-files", {"main.cpp": _own(6), "blob.cpp": b"\x7fELF\0\0\1binary",
                               "latin1.cpp": "int caf\xe9 = 1;\n".encode("latin-1")})
    os.symlink("/etc/passwd", subs / "odd-files" / "leak.cpp")
    os.symlink(REPO / "native", subs / "odd-files" / "others")
    _write_hostile_tar(subs / "hostile.tar.gz")
    return subs, corpus


def write_template_class(root):
    """(template, class): three students who each start from our parser (the template) and
    write the rest themselves."""
    original = native_files()
    template = write(root / "template", {p: original[p] for p in ("parser.cpp", "parser.h",
                                                                  "scene.h")})
    given = root / "template-class"
    for i, seed in enumerate((11, 12, 13)):
        write(given / f"student-{i + 1}", {**{p: (template / p).read_text() for p in
                                              ("parser.cpp", "parser.h", "scene.h")},
                                           **program(seed, lines=300, files=2)})
    return template, given


def _own(seed):
    return next(iter(program(seed, lines=150, files=1).values()))


def _write_hostile_tar(path):
    """A tar with a member outside the folder, a link out of it and one real source file."""
    with tarfile.open(path, "w:gz") as t:
        for name, data in (("../escape.cpp", b"int escaped = 1;\n"),
                           ("src/main.cpp", _own(7).encode())):
            info = tarfile.TarInfo(name)
            info.size = len(data)
            t.addfile(info, io.BytesIO(data))
        link = tarfile.TarInfo("src/secret.cpp")
        link.type, link.linkname = tarfile.SYMTYPE, "/etc/shadow"
        t.addfile(link)


def copy_tree(src, dest):
    shutil.copytree(src, dest, symlinks=True)
