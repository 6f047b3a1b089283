"""Small scenes for the compare tests, each built so that one rule of RULES.md decides a
large part of the image (the broken variants of the native tracer each break one rule)."""

CAMERA_DOWN = """#Camera
0 3 0
0 -4 -5
0 1 0
-1 1 -0.75 0.75
1.5
64 48
"""

CAMERA_AHEAD = """#Camera
0 0 0
0 0 -1
0 1 0
-1 1 -0.75 0.75
1.5
64 48
"""

# A floor quad at y = -1, normal +y (counter-clockwise seen from above).
FLOOR = """#VertexList
-6 -1 -1
6 -1 -1
6 -1 -12
-6 -1 -12

#Mesh
1
1
1 2 3
1 3 4
"""

# Rounding instead of truncating: a lit sphere whose values are fractional almost everywhere,
# on an integer background (where rounding and truncating agree).
LIT_SPHERE = CAMERA_AHEAD + """
#BackgroundColor
10 20 30

#AmbientLight
20 20 20

#Material
1
0.1 0.1 0.1
0.7 0.6 0.5
0.5 0.5 0.5
20
0 0 0

#PointLight
1
3 4 0
5000 5000 5000

#VertexList
0 0 -5

#Sphere
1
1
1
1.5
"""

# The lit sphere under a light bright enough that ./Raytracer clamps 1366 channels to 255 (a
# tracer that does not clamp writes values above 255 there).
BRIGHT_SPHERE = LIT_SPHERE.replace("5000 5000 5000", "60000 60000 60000")

# Shadow rays offset along l, not n: light at a low angle (14 degrees) from +x, a plate 0.2
# above the floor and a large epsilon (0.5). Offset along l, a floor point left of the plate
# starts its shadow ray 0.12 up, below the plate, and hits it: a shadow strip. Offset along the
# normal it starts 0.5 up, above the plate, and the strip is lit.
PLATE_SHADOW = CAMERA_DOWN + FLOOR + """
#ShadowRayEpsilon
0.5

#AmbientLight
20 20 20

#Material
1
0.1 0.1 0.1
0.8 0.8 0.8
0 0 0
1
0 0 0

#PointLight
1
10 1.5 -5
20000 20000 20000

#VertexList
-0.5 -0.8 -3.5
0.5 -0.8 -3.5
0.5 -0.8 -7
-0.5 -0.8 -7

#Mesh
2
1
5 6 7
5 7 8
"""

# Specular not gated by n.l: the floor lit from slightly below its plane (n.l < 0, so no
# diffuse), with a wide specular lobe toward the camera above. Nothing shadows it (the shadow
# ray leaves downward), so the floor shows the specular term only.
FLOOR_LIT_FROM_BELOW = CAMERA_DOWN + FLOOR + """
#AmbientLight
20 20 20

#Material
1
0.1 0.1 0.1
0.8 0.8 0.8
1 1 1
2
0 0 0

#PointLight
1
10 -1.3 -5
30000 30000 30000
"""

# Background on a reflected miss: a mirror sphere alone, so every reflected ray misses.
# With mirror 0.5 and background 200 100 50 a reflected miss adds exactly 100 50 25.
MIRROR_SPHERE = CAMERA_AHEAD + """
#BackgroundColor
200 100 50

#MaxRecursionDepth
1

#AmbientLight
0 0 0

#Material
1
0 0 0
0.3 0.3 0.3
0 0 0
1
0.5 0.5 0.5

#PointLight
1
5 5 0
3000 3000 3000

#VertexList
0 0 -5

#Sphere
1
1
1
1.5
"""

# mistake id (native variant build/mistakes/Raytracer-<id>) -> the scene that shows its broken rule
VARIANT_SCENES = {
    "round-not-truncate": LIT_SPHERE,
    "shadow-offset-normal": PLATE_SHADOW,
    "specular-gated": FLOOR_LIT_FROM_BELOW,
    "reflection-miss-black": MIRROR_SPHERE,
}


def write_scene(folder, name, text):
    path = folder / f"{name}.txt"
    path.write_text(text)
    return path
