#!/usr/bin/env python3
"""The renderer's performance anchor scene (issue 15), written as an ASE file.

Scene (3ds Max convention: right-handed, z up, units arbitrary):
  * a 10 x 10 diffuse plane in z = 0 centred on the origin (2 triangles, reflectance 0.5 grey);
  * a diffuse unit sphere centred at (0, 0, 1), resting on the plane (reflectance 0.8/0.35/0.2),
    tessellated as a UV sphere of 128 segments around z by 64 stacks from pole to pole, the two
    polar stacks being triangle fans: 2*128 + 62*256 = 16,128 triangles, 2 + 63*128 = 8,066
    vertices, with the exact sphere normals written per corner (*MESH_NORMALS);
  * one omni light at (3, -3, 5) of colour 1 and intensity 60 (render replaces it by a sphere light
    of radius --light-radius 0.2, radiance I / (pi r^2));
  * a camera at (0, -7, 3.5) looking at (0, 0, 0.75), z up, horizontal field of view 45 degrees.

Render settings of the anchor (docs/results.md §9; independent samples, box pixel filter, as
Mitsuba's `independent` sampler and `box` rfilter in scripts/compare_mitsuba.py):
  render anchor.ase -o anchor.png --width 320 --height 240 --spp 64 --max-depth 4 \
      --sampler uniform --filter box --light-radius 0.2 --threads 2

`python3 scripts/anchor_scene.py OUT.ase` writes the file; `description()` returns the same
geometry (rounded to the precision written to the file) for scripts/compare_mitsuba.py.
Standard library only.
"""

import math
import sys

SEGMENTS = 128  # around the z axis
STACKS = 64  # pole to pole
PLANE_HALF = 5.0
SPHERE_CENTER = (0.0, 0.0, 1.0)
SPHERE_RADIUS = 1.0
PLANE_RGB = (0.5, 0.5, 0.5)
SPHERE_RGB = (0.8, 0.35, 0.2)
LIGHT_POS = (3.0, -3.0, 5.0)
LIGHT_COLOR = (1.0, 1.0, 1.0)
LIGHT_INTENSITY = 60.0
LIGHT_RADIUS = 0.2
CAMERA_POS = (0.0, -7.0, 3.5)
CAMERA_TARGET = (0.0, 0.0, 0.75)
CAMERA_UP = (0.0, 0.0, 1.0)
CAMERA_FOV_DEG = 45.0  # horizontal
WIDTH, HEIGHT, SPP, MAX_DEPTH, THREADS = 320, 240, 64, 4, 2

# Command-line flags of `render` that complete the scene (the light radius, the settings).
RENDER_FLAGS = [
    "--width", str(WIDTH), "--height", str(HEIGHT), "--spp", str(SPP), "--max-depth", str(MAX_DEPTH),
    "--sampler", "uniform", "--filter", "box", "--light-radius", str(LIGHT_RADIUS), "--threads", str(THREADS),
]

DIGITS = 6  # decimals written for positions and normals


def _r(v):
    return tuple(round(x, DIGITS) + 0.0 for x in v)


def _sub(a, b):
    return tuple(x - y for x, y in zip(a, b))


def _cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def _norm(a):
    n = math.sqrt(sum(x * x for x in a))
    return tuple(x / n for x in a)


def sphere_mesh():
    """(positions, normals, faces): UV sphere, faces counter-clockwise seen from outside.

    The triangulation (quad a, b = south of a, c, d = east of a split along b-d; polar fans) is
    that of `render::testing::uv_sphere(centre, 1, 64, 128)`, which pnd-bench's `raytrace`
    subcommand traces as the anchor sphere (there with a duplicated seam and pole vertices).
    """
    cx, cy, cz = SPHERE_CENTER
    normals = [(0.0, 0.0, 1.0)]
    for i in range(1, STACKS):
        theta = math.pi * i / STACKS
        st, ct = math.sin(theta), math.cos(theta)
        for j in range(SEGMENTS):
            phi = 2.0 * math.pi * j / SEGMENTS
            normals.append((st * math.cos(phi), st * math.sin(phi), ct))
    normals.append((0.0, 0.0, -1.0))
    normals = [_r(n) for n in normals]
    positions = [_r((cx + SPHERE_RADIUS * n[0], cy + SPHERE_RADIUS * n[1], cz + SPHERE_RADIUS * n[2])) for n in normals]
    bottom = len(positions) - 1

    def ring(i, j):  # vertex of ring i (1..STACKS-1), segment j
        return 1 + (i - 1) * SEGMENTS + j % SEGMENTS

    faces = []
    for j in range(SEGMENTS):
        faces.append((0, ring(1, j), ring(1, j + 1)))
    for i in range(1, STACKS - 1):
        for j in range(SEGMENTS):
            a, b, c, d = ring(i, j), ring(i + 1, j), ring(i + 1, j + 1), ring(i, j + 1)
            faces.append((a, b, d))
            faces.append((b, c, d))
    for j in range(SEGMENTS):
        faces.append((bottom, ring(STACKS - 1, j + 1), ring(STACKS - 1, j)))
    return positions, normals, faces


def plane_mesh():
    h = PLANE_HALF
    positions = [(-h, -h, 0.0), (h, -h, 0.0), (h, h, 0.0), (-h, h, 0.0)]
    normals = [(0.0, 0.0, 1.0)] * 4
    faces = [(0, 1, 2), (0, 2, 3)]
    return positions, normals, faces


def camera_frame():
    """Rows of the camera NODE_TM: right, up, back (the view is -back), position."""
    fwd = _norm(_sub(CAMERA_TARGET, CAMERA_POS))
    right = _norm(_cross(fwd, CAMERA_UP))
    up = _cross(right, fwd)
    back = tuple(-x for x in fwd)
    return _r(right), _r(up), _r(back), _r(CAMERA_POS)


def description():
    """The scene as plain data (what the ASE file says, after rounding)."""
    sp, sn, sf = sphere_mesh()
    pp, pn, pf = plane_mesh()
    return {
        "meshes": [
            {"name": "Plane", "positions": pp, "normals": pn, "faces": pf, "material": 0},
            {"name": "Sphere", "positions": sp, "normals": sn, "faces": sf, "material": 1},
        ],
        "materials": [{"name": "PlaneGrey", "diffuse": PLANE_RGB}, {"name": "SphereRed", "diffuse": SPHERE_RGB}],
        "light": {"position": LIGHT_POS, "color": LIGHT_COLOR, "intensity": LIGHT_INTENSITY, "radius": LIGHT_RADIUS},
        "camera": {"frame": camera_frame(), "target": CAMERA_TARGET, "up": CAMERA_UP, "fov_x_deg": CAMERA_FOV_DEG},
        "settings": {"width": WIDTH, "height": HEIGHT, "spp": SPP, "max_depth": MAX_DEPTH, "threads": THREADS},
    }


def _f(x):
    return f"{x:.{DIGITS}f}"


def _v(v):
    return "\t".join(_f(x) for x in v)


def _geomobject(out, mesh):
    pos, nrm, faces = mesh["positions"], mesh["normals"], mesh["faces"]
    w = out.append
    w("*GEOMOBJECT {")
    w(f'\t*NODE_NAME "{mesh["name"]}"')
    w("\t*NODE_TM {")
    w(f'\t\t*NODE_NAME "{mesh["name"]}"')
    w("\t\t*TM_ROW0 1.000000\t0.000000\t0.000000")
    w("\t\t*TM_ROW1 0.000000\t1.000000\t0.000000")
    w("\t\t*TM_ROW2 0.000000\t0.000000\t1.000000")
    w("\t\t*TM_ROW3 0.000000\t0.000000\t0.000000")
    w("\t}")
    w("\t*MESH {")
    w("\t\t*TIMEVALUE 0")
    w(f"\t\t*MESH_NUMVERTEX {len(pos)}")
    w(f"\t\t*MESH_NUMFACES {len(faces)}")
    w("\t\t*MESH_VERTEX_LIST {")
    for i, p in enumerate(pos):
        w(f"\t\t\t*MESH_VERTEX {i}\t{_v(p)}")
    w("\t\t}")
    w("\t\t*MESH_FACE_LIST {")
    for i, (a, b, c) in enumerate(faces):
        w(f"\t\t\t*MESH_FACE {i}: A: {a} B: {b} C: {c} AB: 1 BC: 1 CA: 1 *MESH_SMOOTHING 1 *MESH_MTLID 0")
    w("\t\t}")
    w("\t\t*MESH_NORMALS {")
    for i, (a, b, c) in enumerate(faces):
        fn = _norm(_cross(_sub(pos[b], pos[a]), _sub(pos[c], pos[a])))
        w(f"\t\t\t*MESH_FACENORMAL {i}\t{_v(fn)}")
        for k in (a, b, c):
            w(f"\t\t\t\t*MESH_VERTEXNORMAL {k}\t{_v(nrm[k])}")
    w("\t\t}")
    w("\t}")
    w(f"\t*MATERIAL_REF {mesh['material']}")
    w("}")


def ase_text(desc=None):
    d = desc or description()
    out = []
    w = out.append
    w("*3DSMAX_ASCIIEXPORT\t200")
    w('*COMMENT "pnd anchor scene (scripts/anchor_scene.py): 10x10 plane, 16,128-triangle unit sphere, one omni light"')
    w("*SCENE {")
    w('\t*SCENE_FILENAME "anchor.max"')
    w("\t*SCENE_FIRSTFRAME 0\n\t*SCENE_LASTFRAME 0\n\t*SCENE_FRAMESPEED 30\n\t*SCENE_TICKSPERFRAME 160")
    w("\t*SCENE_BACKGROUND_STATIC 0.000000\t0.000000\t0.000000")
    w("}")
    w("*MATERIAL_LIST {")
    w(f"\t*MATERIAL_COUNT {len(d['materials'])}")
    for i, m in enumerate(d["materials"]):
        w(f"\t*MATERIAL {i} {{")
        w(f'\t\t*MATERIAL_NAME "{m["name"]}"')
        w('\t\t*MATERIAL_CLASS "Standard"')
        w(f"\t\t*MATERIAL_DIFFUSE {_v(m['diffuse'])}")
        w("\t\t*MATERIAL_SPECULAR 0.000000\t0.000000\t0.000000")
        w("\t\t*MATERIAL_SHINE 0.000000\n\t\t*MATERIAL_SHINESTRENGTH 0.000000\n\t\t*MATERIAL_TRANSPARENCY 0.000000")
        w("\t}")
    w("}")
    for mesh in d["meshes"]:
        _geomobject(out, mesh)
    right, up, back, pos = d["camera"]["frame"]
    w("*CAMERAOBJECT {")
    w('\t*NODE_NAME "Camera01"\n\t*CAMERA_TYPE Free')
    w("\t*NODE_TM {")
    w('\t\t*NODE_NAME "Camera01"')
    w(f"\t\t*TM_ROW0 {_v(right)}\n\t\t*TM_ROW1 {_v(up)}\n\t\t*TM_ROW2 {_v(back)}\n\t\t*TM_ROW3 {_v(pos)}")
    w("\t}")
    w("\t*CAMERA_SETTINGS {")
    w(f"\t\t*TIMEVALUE 0\n\t\t*CAMERA_FOV {_f(math.radians(d['camera']['fov_x_deg']))}")
    w("\t}")
    w("}")
    light = d["light"]
    w("*LIGHTOBJECT {")
    w('\t*NODE_NAME "Omni01"\n\t*LIGHT_TYPE Omni')
    w("\t*NODE_TM {")
    w('\t\t*NODE_NAME "Omni01"')
    w("\t\t*TM_ROW0 1.000000\t0.000000\t0.000000\n\t\t*TM_ROW1 0.000000\t1.000000\t0.000000")
    w("\t\t*TM_ROW2 0.000000\t0.000000\t1.000000")
    w(f"\t\t*TM_ROW3 {_v(light['position'])}")
    w("\t}")
    w("\t*LIGHT_USELIGHT 1")
    w("\t*LIGHT_SETTINGS {")
    w(f"\t\t*TIMEVALUE 0\n\t\t*LIGHT_COLOR {_v(light['color'])}\n\t\t*LIGHT_INTENS {_f(light['intensity'])}")
    w("\t}")
    w("}")
    return "\n".join(out) + "\n"


def write(path, desc=None):
    with open(path, "w", encoding="ascii", newline="\n") as f:
        f.write(ase_text(desc))
    return path


def main(argv):
    if len(argv) != 2 or argv[1] in ("-h", "--help"):
        print(__doc__.strip())
        print(f"\nusage: {argv[0]} OUT.ase")
        return 0 if len(argv) == 2 else 2
    d = description()
    write(argv[1], d)
    tris = sum(len(m["faces"]) for m in d["meshes"])
    sphere = len(d["meshes"][1]["faces"])
    print(f"{argv[1]}: {tris} triangles (sphere {sphere}); render flags: {' '.join(RENDER_FLAGS)}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
