"""Writes the shared parser corpus (valid/ and invalid/) from the cases below.

Every case is the canonical scene with one change. The expected message of a broken scene is
written here by hand; its line is the line marked with `@@` (the marker is removed), or `-`
where no line applies. Run it again after editing: `python tests/corpus/make_corpus.py`.
"""

import json
from pathlib import Path

HERE = Path(__file__).resolve().parent
MARK = "@@"

CANONICAL = """\
#BackgroundColor
12 34 56

#MaxRecursionDepth
1

#ShadowRayEpsilon
1e-3

#Camera
0.1 0.6 3.5
0 -0.15 -1
0 1 0
-0.6 0.6 -0.45 0.45
1
48 36

#Material
1
0.1 0.05 0.05
0.7 0.2 0.15
0.5 0.5 0.5
25
0 0 0

#Material
2
0.05 0.05 0.05
0.3 0.35 0.4
0.2 0.2 0.2
6
0.4 0.4 0.4

#AmbientLight
30 30 30

#PointLight
1
2.1 3.2 2.3
2600 2500 2400

#PointLight
2
-2.7 1.9 1.1
600 700 1100

#VertexList
0.05 0.1 -0.9
-3.1 -0.8 -4.3
3.3 -0.8 -4.1
3.2 -0.8 2.2
-3 -0.8 2.1
-1.6 -0.7 -0.2
-0.9 -0.7 -0.4
-1.3 0.2 -0.5

#Sphere
1
1
1
0.75

#Mesh
1
2
2 5 4
2 4 3

#Triangle
1
1
6 7 8
"""


def replace(old, new, text=CANONICAL):
    assert text.count(old) >= 1, old
    return text.replace(old, new, 1)


# --- valid files: (name, text, same_as, warnings); same_as: the file whose image this must equal
VALID = []


def valid(name, text, same_as="canonical.txt", warnings=()):
    VALID.append((name, text, same_as, list(warnings)))


valid("canonical.txt", CANONICAL, None)
valid("crlf.txt", CANONICAL.replace("\n", "\r\n"))
valid("tabs-and-spaces.txt", CANONICAL.replace("0.7 0.2 0.15", "\t0.7\t\t0.2   0.15  ")
      .replace("#Camera\n", "#Camera\t \n").replace("2 4 3", "  2\t4 \t3\t").replace("0.75", " 0.75 \t"))
valid("no-final-newline.txt", CANONICAL.rstrip("\n"))
valid("no-blank-lines.txt", "\n".join(line for line in CANONICAL.splitlines() if line.strip()) + "\n")
valid("blank-lines-between-fields.txt", CANONICAL.replace("\n", "\n\n").replace("#Camera\n\n", "#Camera\n \t \n\n"))
blocks = CANONICAL.strip("\n").split("\n\n")
valid("tags-out-of-order.txt", "\n\n".join(reversed(blocks)) + "\n")
valid("multiple-vertex-lists.txt", replace("-1.6 -0.7 -0.2\n", "#VertexList\n\n#VertexList\n-1.6 -0.7 -0.2\n",
                                           replace("3.3 -0.8 -4.1\n", "3.3 -0.8 -4.1\n#VertexList\n")))
valid("empty-mesh.txt", CANONICAL + "\n#Mesh\n2\n1\n")
valid("empty-mesh-before-tag.txt", replace("#Triangle\n", "#Mesh\n7\n2\n\n#Triangle\n"))
valid("number-forms.txt", replace("0.1 0.6 3.5", "+.1 6e-1 3.50",
                                  replace("0 -0.15 -1", "-0 -.15 -1.", replace("1e-3", "1E-03",
                                  replace("#PointLight\n1\n", "#PointLight\n+001\n",
                                  replace("48 36", "+48 036"))))))
valid("other-ids.txt", CANONICAL.replace("#Material\n1\n", "#Material\n-7\n").replace("#Sphere\n1\n1\n", "#Sphere\n42\n-7\n")
      .replace("#Triangle\n1\n1\n", "#Triangle\n0\n-7\n").replace("#Material\n2\n", "#Material\n2147483647\n")
      .replace("#Mesh\n1\n2\n", "#Mesh\n-2147483648\n2147483647\n"))
valid("unused-vertices-and-materials.txt", CANONICAL.replace("-1.3 0.2 -0.5\n", "-1.3 0.2 -0.5\n9 9 9\n") + """
#Material
3
1 1 1
1 1 1
1 1 1
1
1 1 1

#VertexList
100 100 100
""")
defaults = ("#BackgroundColor\n0 0 0\n\n#MaxRecursionDepth\n0\n\n#ShadowRayEpsilon\n1e-3\n\n",
            "#AmbientLight\n0 0 0\n\n")
no_singletons = CANONICAL.split("#Camera", 1)[1].replace("#AmbientLight\n30 30 30\n\n", "")
valid("defaults-explicit.txt", defaults[0] + "#Camera" + no_singletons + "\n" + defaults[1], None)
valid("defaults-missing.txt", "#Camera" + no_singletons, "defaults-explicit.txt", [
    "warning: no #BackgroundColor, using 0 0 0", "warning: no #MaxRecursionDepth, using 0",
    "warning: no #ShadowRayEpsilon, using 1e-3", "warning: no #AmbientLight, using 0 0 0"])
valid("only-camera.txt", "#Camera\n0 0 0\n0 0 -1\n0 1 0\n-1 1 -1 1\n1\n8 6\n", None, [
    "warning: no #BackgroundColor, using 0 0 0", "warning: no #MaxRecursionDepth, using 0",
    "warning: no #ShadowRayEpsilon, using 1e-3", "warning: no #AmbientLight, using 0 0 0"])
valid("zero-epsilon-and-depth.txt", replace("1e-3", "0", replace("#MaxRecursionDepth\n1", "#MaxRecursionDepth\n0")), None)


# --- broken files: (name, text with the error line marked, message)
INVALID = []


def invalid(name, text, message):
    INVALID.append((name, text, message))


def at(old, new, text=CANONICAL):
    """The canonical text with ``old`` replaced by ``new`` whose (last) line is marked."""
    return replace(old, new + MARK if not new.endswith("\n") else new[:-1] + MARK + "\n", text)


# reading: tags and lines
invalid("text-before-first-tag", "hello world" + MARK + "\n" + CANONICAL, "expected a tag, found 'hello'")
invalid("number-before-first-tag", "\n  \n12 34 56" + MARK + "\n" + CANONICAL, "expected a tag, found '12'")
invalid("unknown-tag", at("#Sphere\n", "#Spheres\n"), "unknown tag '#Spheres'")
invalid("unknown-tag-lowercase", at("#Camera\n", "#camera\n"), "unknown tag '#camera'")
invalid("unknown-tag-comment", at("#ShadowRayEpsilon\n1e-3\n", "#ShadowRayEpsilon\n1e-3\n\n# a comment\n"), "unknown tag '#'")
invalid("unknown-tag-with-tokens", at("#Triangle\n", "#Triangles 1\n"), "unknown tag '#Triangles'")
invalid("tokens-after-tag", at("#Camera\n", "#Camera 1\n"), "unexpected '1' after #Camera")
invalid("tokens-after-tag-crlf", at("#Sphere\n", "#Sphere\tx y\n").replace("\n", "\r\n"), "unexpected 'x' after #Sphere")
invalid("extra-line-after-fields", at("0.75\n", "0.75\n2\n"), "expected a tag, found '2'")
invalid("extra-line-after-camera", at("48 36\n", "48 36\n1\n"), "expected a tag, found '1'")
# reading: missing fields (reported on the tag's line)
invalid("missing-field-before-next-tag", at("#Camera\n", "#Camera\n").replace("48 36\n", ""),
        "#Camera: missing resolution")
invalid("missing-field-at-end", CANONICAL + "\n#Material" + MARK + "\n3\n0 0 0\n0 0 0\n0 0 0\n", "#Material: missing phong exponent")
invalid("missing-first-field", at("#Sphere\n1\n1\n1\n0.75\n", "#Sphere\n"), "#Sphere: missing id")
invalid("missing-field-blank-lines", replace("#PointLight\n2\n-2.7 1.9 1.1\n600 700 1100\n",
        "#PointLight" + MARK + "\n\n2\n\n-2.7 1.9 1.1\n\n"), "#PointLight: missing intensity")
invalid("missing-field-empty-singleton", at("#AmbientLight\n30 30 30\n", "#AmbientLight\n"), "#AmbientLight: missing intensity")
invalid("missing-field-then-unknown-tag", replace("#Material\n2\n0.05 0.05 0.05\n0.3 0.35 0.4\n0.2 0.2 0.2\n6\n0.4 0.4 0.4\n",
        "#Material" + MARK + "\n2\n0.05 0.05 0.05\n#Bogus\n"), "#Material: missing diffuse")
invalid("missing-triangle-vertices", at("#Triangle\n", "#Triangle\n").replace("6 7 8\n", ""), "#Triangle: missing vertices")
# reading: counts
invalid("count-too-few", at("0 -0.15 -1\n", "0 -0.15\n"), "#Camera: expected 3 value(s) for gaze, found 2")
invalid("count-too-many", at("0.1 0.05 0.05\n", "0.1 0.05 0.05 0.05\n"), "#Material: expected 3 value(s) for ambient, found 4")
invalid("count-near-plane", at("-0.6 0.6 -0.45 0.45\n", "-0.6 0.6 -0.45\n"), "#Camera: expected 4 value(s) for near plane, found 3")
invalid("count-resolution", at("48 36\n", "48\n"), "#Camera: expected 2 value(s) for resolution, found 1")
invalid("count-vertex", at("-0.9 -0.7 -0.4\n", "-0.9 -0.7\n"), "#VertexList: expected 3 value(s) for vertex, found 2")
invalid("count-face", at("2 4 3\n", "2 4 3 5\n"), "#Mesh: expected 3 value(s) for face, found 4")
invalid("count-id", at("#PointLight\n1\n", "#PointLight\n1 2\n"), "#PointLight: expected 1 value(s) for id, found 2")
invalid("count-depth", at("#MaxRecursionDepth\n1\n", "#MaxRecursionDepth\n1 1\n"),
        "#MaxRecursionDepth: expected 1 value(s) for depth, found 2")
# reading: numbers and integers
invalid("number-comma", at("0.1 0.6 3.5\n", "0.1 0,6 3.5\n"), "#Camera: '0,6' is not a number (position)")
invalid("number-nan", at("12 34 56\n", "12 nan 56\n"), "#BackgroundColor: 'nan' is not a number (colour)")
invalid("number-inf", at("2600 2500 2400\n", "inf 2500 2400\n"), "#PointLight: 'inf' is not a number (intensity)")
invalid("number-hex", at("0.75\n", "0x1\n"), "#Sphere: '0x1' is not a number (radius)")
invalid("number-overflow", at("25\n", "1e999\n"), "#Material: '1e999' is not a number (phong exponent)")
invalid("number-underflow-is-zero", at("0.75\n", "1e-400\n"), "#Sphere 1: radius must be positive, found 1e-400")
invalid("number-bare-exponent", at("1e-3\n", "1e\n"), "#ShadowRayEpsilon: '1e' is not a number (epsilon)")
invalid("number-lone-dot", at("0 1 0\n", "0 . 0\n"), "#Camera: '.' is not a number (up)")
invalid("number-two-dots", at("-3 -0.8 2.1\n", "-3 -0.8 2.1.0\n"), "#VertexList: '2.1.0' is not a number (vertex)")
invalid("number-signs", at("0.4 0.4 0.4\n", "0.4 +-0.4 0.4\n"), "#Material: '+-0.4' is not a number (mirror)")
invalid("number-word", at("30 30 30\n", "30 thirty 30\n"), "#AmbientLight: 'thirty' is not a number (intensity)")
invalid("integer-float", at("48 36\n", "48.0 36\n"), "#Camera: '48.0' is not an integer (resolution)")
invalid("integer-overflow", at("#Sphere\n1\n", "#Sphere\n2147483648\n"), "#Sphere: '2147483648' is not an integer (id)")
invalid("integer-underflow", at("#Mesh\n1\n", "#Mesh\n-2147483649\n"), "#Mesh: '-2147483649' is not an integer (id)")
invalid("integer-exponent", at("#MaxRecursionDepth\n1\n", "#MaxRecursionDepth\n1e0\n"),
        "#MaxRecursionDepth: '1e0' is not an integer (depth)")
invalid("integer-material", at("#Sphere\n1\n1\n", "#Sphere\n1\n1.5\n"), "#Sphere: '1.5' is not an integer (material)")
invalid("integer-center", at("#Sphere\n1\n1\n1\n", "#Sphere\n1\n1\none\n"), "#Sphere: 'one' is not an integer (center)")
invalid("integer-vertices", at("6 7 8\n", "6 7.0 8\n"), "#Triangle: '7.0' is not an integer (vertices)")
invalid("integer-face", at("2 5 4\n", "2 5 4x\n"), "#Mesh: '4x' is not an integer (face)")
invalid("integer-material-id", at("#Material\n1\n", "#Material\nA\n"), "#Material: 'A' is not an integer (id)")
# reading: repeated singletons and ids
invalid("singleton-twice", CANONICAL + "\n#BackgroundColor" + MARK + "\n1 2 3\n", "#BackgroundColor given twice (first at line 1)")
invalid("camera-twice", replace("#AmbientLight\n", "#Camera" + MARK + "\n0 0 0\n0 0 -1\n0 1 0\n-1 1 -1 1\n1\n8 6\n\n#AmbientLight\n"),
        "#Camera given twice (first at line 10)")
invalid("camera-twice-with-tokens", replace("#AmbientLight\n", "#Camera 2" + MARK + "\n0 0 0\n0 0 -1\n0 1 0\n-1 1 -1 1\n1\n8 6\n\n#AmbientLight\n"),
        "unexpected '2' after #Camera")
invalid("depth-twice", replace("#ShadowRayEpsilon\n", "#MaxRecursionDepth" + MARK + "\n2\n\n#ShadowRayEpsilon\n"),
        "#MaxRecursionDepth given twice (first at line 4)")
invalid("duplicate-material-id", at("#Material\n2\n", "#Material\n1\n"), "#Material: id 1 already defined at line 19")
invalid("duplicate-light-id", at("#PointLight\n2\n", "#PointLight\n+1\n"), "#PointLight: id +1 already defined at line 38")
invalid("duplicate-sphere-id", CANONICAL + "\n#Sphere\n1" + MARK + "\n2\n1\n0.1\n", "#Sphere: id 1 already defined at line 58")
invalid("duplicate-mesh-id", CANONICAL + "\n#Mesh\n01" + MARK + "\n1\n", "#Mesh: id 01 already defined at line 64")
invalid("duplicate-triangle-id", CANONICAL + "\n#Triangle\n1" + MARK + "\n1\n1 2 3\n", "#Triangle: id 1 already defined at line 70")
# reading: values out of range
invalid("resolution-zero", at("48 36\n", "0 36\n"), "#Camera: resolution must be positive, found 0 x 36")
invalid("resolution-negative", at("48 36\n", "48 -36\n"), "#Camera: resolution must be positive, found 48 x -36")
invalid("resolution-too-large", at("48 36\n", "8193 8192\n"), "#Camera: resolution 8193 x 8192 is too large (at most 67108864 pixels)")
invalid("resolution-huge", at("48 36\n", "2147483647 2147483647\n"),
        "#Camera: resolution 2147483647 x 2147483647 is too large (at most 67108864 pixels)")
invalid("near-distance-zero", replace("0.45\n1\n48 36", "0.45\n0" + MARK + "\n48 36"),
        "#Camera: near distance must be positive, found 0")
invalid("near-distance-negative", at("0.45\n1\n", "0.45\n-1.5\n"), "#Camera: near distance must be positive, found -1.5")
invalid("near-plane-empty-x", at("-0.6 0.6 -0.45 0.45\n", "0.6 0.6 -0.45 0.45\n"),
        "#Camera: the near plane is empty (left == right or bottom == top)")
invalid("near-plane-empty-y", at("-0.6 0.6 -0.45 0.45\n", "-0.6 0.6 0.45 .45\n"),
        "#Camera: the near plane is empty (left == right or bottom == top)")
invalid("gaze-zero", at("0 -0.15 -1\n", "0 -0 0.0\n"), "#Camera: gaze is zero")
invalid("up-parallel", at("0 1 0\n", "0 -0.3 -2\n"), "#Camera: up is parallel to gaze")
invalid("up-zero", at("0 1 0\n", "0 0 0\n"), "#Camera: up is parallel to gaze")
invalid("depth-negative", at("#MaxRecursionDepth\n1\n", "#MaxRecursionDepth\n-1\n"), "#MaxRecursionDepth: depth must be >= 0, found -1")
invalid("epsilon-negative", at("1e-3\n", "-1e-3\n"), "#ShadowRayEpsilon: epsilon must be >= 0, found -1e-3")
invalid("radius-zero", at("0.75\n", "0.0\n"), "#Sphere 1: radius must be positive, found 0.0")
invalid("radius-negative", at("0.75\n", "-.75\n"), "#Sphere 1: radius must be positive, found -.75")
# references (after the whole file is read, in file order)
invalid("material-undefined-sphere", at("#Sphere\n1\n1\n", "#Sphere\n1\n7\n"), "#Sphere 1: material 7 is not defined")
invalid("material-undefined-mesh", at("#Mesh\n1\n2\n", "#Mesh\n1\n+3\n"), "#Mesh 1: material +3 is not defined")
invalid("material-undefined-triangle", at("#Triangle\n1\n1\n", "#Triangle\n1\n0\n"), "#Triangle 1: material 0 is not defined")
invalid("vertex-out-of-range-triangle", at("6 7 8\n", "6 9 8\n"), "#Triangle 1: vertex 9 does not exist (the scene has 8 vertices)")
invalid("vertex-zero", at("6 7 8\n", "6 7 0\n"), "#Triangle 1: vertex 0 does not exist (the scene has 8 vertices)")
invalid("vertex-negative", at("2 4 3\n", "2 4 -3\n"), "#Mesh 1: vertex -3 does not exist (the scene has 8 vertices)")
invalid("vertex-token-kept", at("2 5 4\n", "2 5 +0012\n"), "#Mesh 1: vertex +0012 does not exist (the scene has 8 vertices)")
invalid("sphere-center-out-of-range", at("#Sphere\n1\n1\n1\n", "#Sphere\n1\n1\n10\n"),
        "#Sphere 1: vertex 10 does not exist (the scene has 8 vertices)")
invalid("mesh-second-face", at("2 4 3\n", "2 4 33\n"), "#Mesh 1: vertex 33 does not exist (the scene has 8 vertices)")
invalid("references-in-file-order", at("6 7 8\n", "6 7 80\n") + "\n#Sphere\n5\n99\n1\n1\n",
        "#Triangle 1: vertex 80 does not exist (the scene has 8 vertices)")
invalid("material-before-vertex", at("#Triangle\n1\n1\n", "#Triangle\n1\n5\n").replace("6 7 8\n", "6 7 9\n"),
        "#Triangle 1: material 5 is not defined")
invalid("vertices-defined-later", "#Triangle\n5\n1\n1 2 30" + MARK + "\n\n" + CANONICAL,
        "#Triangle 5: vertex 30 does not exist (the scene has 8 vertices)")
invalid("reading-error-before-reference", replace("#Sphere\n1\n1\n", "#Sphere\n1\n7\n") +
        "\n#PointLight\n3\n1 1 1\n1 1 x" + MARK + "\n", "#PointLight: 'x' is not a number (intensity)")
invalid("no-camera", CANONICAL.replace("#Camera\n0.1 0.6 3.5\n0 -0.15 -1\n0 1 0\n-0.6 0.6 -0.45 0.45\n1\n48 36\n", ""),
        "no #Camera in the scene")
invalid("empty-file", "", "no #Camera in the scene")
invalid("blank-file", "\n \n\t\n", "no #Camera in the scene")
invalid("reference-before-no-camera", at("#Sphere\n1\n1\n", "#Sphere\n1\n4\n").replace(
    "#Camera\n0.1 0.6 3.5\n0 -0.15 -1\n0 1 0\n-0.6 0.6 -0.45 0.45\n1\n48 36\n", ""), "#Sphere 1: material 4 is not defined")
invalid("first-error-wins", at("0.1 0.6 3.5\n", "0.1 0.6 abc\n").replace("2 4 3\n", "2 4\n"),
        "#Camera: 'abc' is not a number (position)")
invalid("crlf-line-numbers", at("6 7 8\n", "6 7 8 9\n").replace("\n", "\r\n"), "#Triangle: expected 3 value(s) for vertices, found 4")


def write():
    for folder in ("valid", "invalid"):
        for old in (HERE / folder).glob("*"):
            if old.suffix in (".txt", ".err", ".json"):
                old.unlink()
    manifest = {}
    for name, text, same_as, warnings in VALID:
        assert MARK not in text
        (HERE / "valid" / name).write_bytes(text.encode())
        manifest[name] = {"same_as": same_as, "warnings": warnings}
    (HERE / "valid" / "manifest.json").write_text(json.dumps(manifest, indent=2) + "\n")
    names = set()
    for name, text, message in INVALID:
        assert name not in names, name
        names.add(name)
        marked = [i + 1 for i, line in enumerate(text.replace("\r\n", "\n").split("\n")) if MARK in line]
        assert len(marked) <= 1, (name, marked)
        where = str(marked[0]) if marked else "-"
        (HERE / "invalid" / f"{name}.txt").write_bytes(text.replace(MARK, "").encode())
        (HERE / "invalid" / f"{name}.err").write_text(f"{where}: {message}\n")
    print(f"wrote {len(VALID)} valid and {len(INVALID)} invalid files")


if __name__ == "__main__":
    write()
