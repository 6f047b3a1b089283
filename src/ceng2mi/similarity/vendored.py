"""Third-party libraries that students copy into their tree: recognised by where they sit and
by the notice at the top of their files, set aside from the comparison (two students who share
a copied Eigen share nothing of their own) and reported, since the assignment forbids them.
"""

import re

# library -> a folder or file name (any component of the path, case ignored)
PATHS = {
    "Eigen": r"eigen\d*",
    "glm": r"glm",
    "stb": r"stb|stb_[a-z_]+\.(h|c)",
    "tinyobjloader": r"tinyobjloader|tiny_obj_loader\.(h|cc)",
    "nlohmann/json": r"nlohmann",
    "LodePNG": r"lodepng(\.(h|cpp))?",
    "TinyXML-2": r"tinyxml2(\.(h|cpp))?",
    "RapidXML": r"rapidxml(_\w+)?(\.hpp)?",
    "happly": r"happly(\.h)?",
    "CImg": r"cimg(\.h)?",
    "tinyexr": r"tinyexr(\.h|\.cc)?",
    "Dear ImGui": r"imgui(_\w+)?(\.(h|cpp))?",
}
# library -> what the notice at the top of its files says
NOTICES = {
    "Eigen": r"This file is part of Eigen",
    "glm": r"OpenGL Mathematics \(GLM\)|\bGLM_VERSION\b",
    "stb": r"\bstb_\w+ - v\d|\bSTB_(IMAGE|IMAGE_WRITE|TRUETYPE)_IMPLEMENTATION\b",
    "tinyobjloader": r"tinyobjloader|TINYOBJLOADER_IMPLEMENTATION",
    "nlohmann/json": r"__ _____ _____ _____|JSON for Modern C\+\+|NLOHMANN_JSON_VERSION",
    "LodePNG": r"LodePNG version",
    "TinyXML-2": r"\bTINYXML2_MAJOR_VERSION\b|Original code by Lee Thomason",
    "RapidXML": r"RapidXml",
    "happly": r"\bhapply\b",
    "CImg": r"The CImg Library",
    "tinyexr": r"\bTINYEXR_IMPLEMENTATION\b|tinyexr\.h",
    "Dear ImGui": r"dear imgui",
}
HEAD = 4096  # characters of a file where its notice is looked for

_PATHS = [(lib, re.compile(rf"({pattern})", re.I)) for lib, pattern in PATHS.items()]
_NOTICES = [(lib, re.compile(pattern)) for lib, pattern in NOTICES.items()]


def library_of(path, text=None):
    """The library ``path`` (with its ``text``, where read) belongs to, or None."""
    for library, pattern in _PATHS:
        if any(pattern.fullmatch(part) for part in path.split("/")):
            return library
    if text is not None:
        head = text[:HEAD]
        for library, pattern in _NOTICES:
            if pattern.search(head):
                return library
    return None


def summary(vendored):
    """[(library, files, first path)] of a submission's [(library, path)], by library."""
    found = {}
    for library, path in vendored:
        files, first = found.get(library, (0, path))
        found[library] = (files + 1, min(first, path))
    return [(lib, n, first) for lib, (n, first) in sorted(found.items())]
