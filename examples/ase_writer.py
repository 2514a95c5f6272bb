"""Helpers that write 3ds Max ASCII Scene Export 2.00 text, shared by the bundled scenes'
generators (examples/demo/make_demo_ase.py, examples/glints/make_glints_ase.py).

Z is up (3ds Max convention). Mesh vertices are world space with identity node transforms.
"""
import math

out = []
w = out.append


def fmt(*v):
    return "\t".join(f"{x:.4f}" for x in v)


def material(i, name, diffuse, specular, shine, strength, bump=None, tiling=1.0):
    w(f'\t*MATERIAL {i} {{')
    w(f'\t\t*MATERIAL_NAME "{name}"')
    w('\t\t*MATERIAL_CLASS "Standard"')
    w(f'\t\t*MATERIAL_AMBIENT {fmt(0, 0, 0)}')
    w(f'\t\t*MATERIAL_DIFFUSE {fmt(*diffuse)}')
    w(f'\t\t*MATERIAL_SPECULAR {fmt(*specular)}')
    w(f'\t\t*MATERIAL_SHINE {shine:.4f}')
    w(f'\t\t*MATERIAL_SHINESTRENGTH {strength:.4f}')
    w('\t\t*MATERIAL_TRANSPARENCY 0.0000')
    w('\t\t*MATERIAL_SHADING Blinn')
    if bump:
        w('\t\t*MAP_BUMP {')
        w('\t\t\t*MAP_NAME "Map #1"')
        w('\t\t\t*MAP_CLASS "Bitmap"')
        w('\t\t\t*MAP_SUBNO 8')
        w('\t\t\t*MAP_AMOUNT 1.0000')
        w(f'\t\t\t*BITMAP "{bump}"')
        w('\t\t\t*MAP_TYPE Screen')
        w('\t\t\t*UVW_U_OFFSET 0.0000')
        w('\t\t\t*UVW_V_OFFSET 0.0000')
        w(f'\t\t\t*UVW_U_TILING {tiling:.4f}')
        w(f'\t\t\t*UVW_V_TILING {tiling:.4f}')
        w('\t\t\t*UVW_ANGLE 0.0000')
        w('\t\t\t*BITMAP_FILTER Pyramidal')
        w('\t\t}')
    w('\t}')


def node_tm(name, rows):
    w('\t*NODE_TM {')
    w(f'\t\t*NODE_NAME "{name}"')
    w('\t\t*INHERIT_POS 0 0 0')
    w('\t\t*INHERIT_ROT 0 0 0')
    w('\t\t*INHERIT_SCL 0 0 0')
    for k, r in enumerate(rows):
        w(f'\t\t*TM_ROW{k} {fmt(*r)}')
    w(f'\t\t*TM_POS {fmt(*rows[3])}')
    w('\t}')


def geomobject(name, verts, faces, tverts, tfaces, normals, mat):
    """normals: per face, three vertex normals (world space)."""
    w('*GEOMOBJECT {')
    w(f'\t*NODE_NAME "{name}"')
    node_tm(name, [(1, 0, 0), (0, 1, 0), (0, 0, 1), (0, 0, 0)])
    w('\t*MESH {')
    w('\t\t*TIMEVALUE 0')
    w(f'\t\t*MESH_NUMVERTEX {len(verts)}')
    w(f'\t\t*MESH_NUMFACES {len(faces)}')
    w('\t\t*MESH_VERTEX_LIST {')
    for i, v in enumerate(verts):
        w(f'\t\t\t*MESH_VERTEX {i:5d}\t{fmt(*v)}')
    w('\t\t}')
    w('\t\t*MESH_FACE_LIST {')
    for i, f in enumerate(faces):
        w(f'\t\t\t*MESH_FACE {i:5d}:    A: {f[0]:5d} B: {f[1]:5d} C: {f[2]:5d} AB:    1 BC:    1 CA:    0\t *MESH_SMOOTHING 1 \t*MESH_MTLID 0')
    w('\t\t}')
    w(f'\t\t*MESH_NUMTVERTEX {len(tverts)}')
    w('\t\t*MESH_TVERTLIST {')
    for i, t in enumerate(tverts):
        w(f'\t\t\t*MESH_TVERT {i}\t{fmt(t[0], t[1], 0)}')
    w('\t\t}')
    w(f'\t\t*MESH_NUMTVFACES {len(tfaces)}')
    w('\t\t*MESH_TFACELIST {')
    for i, t in enumerate(tfaces):
        w(f'\t\t\t*MESH_TFACE {i}\t{t[0]}\t{t[1]}\t{t[2]}')
    w('\t\t}')
    w('\t\t*MESH_NORMALS {')
    for i, (f, ns) in enumerate(zip(faces, normals)):
        a, b, c = (verts[j] for j in f)
        e1 = [b[k] - a[k] for k in range(3)]
        e2 = [c[k] - a[k] for k in range(3)]
        n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]]
        l = math.sqrt(sum(x * x for x in n)) or 1.0
        w(f'\t\t\t*MESH_FACENORMAL {i}\t{fmt(*(x / l for x in n))}')
        for j, vn in zip(f, ns):
            w(f'\t\t\t\t*MESH_VERTEXNORMAL {j}\t{fmt(*vn)}')
    w('\t\t}')
    w('\t}')
    w('\t*PROP_MOTIONBLUR 0')
    w('\t*PROP_CASTSHADOW 1')
    w('\t*PROP_RECVSHADOW 1')
    w(f'\t*MATERIAL_REF {mat}')
    w('}')


def quad(name, corners, uv_scale, mat):
    verts = list(corners)
    faces = [(0, 1, 2), (0, 2, 3)]
    tverts = [(0, 0), (uv_scale, 0), (uv_scale, uv_scale), (0, uv_scale)]
    a, b, c = corners[0], corners[1], corners[2]
    e1 = [b[k] - a[k] for k in range(3)]
    e2 = [c[k] - a[k] for k in range(3)]
    n = [e1[1] * e2[2] - e1[2] * e2[1], e1[2] * e2[0] - e1[0] * e2[2], e1[0] * e2[1] - e1[1] * e2[0]]
    l = math.sqrt(sum(x * x for x in n))
    n = tuple(x / l for x in n)
    geomobject(name, verts, faces, tverts, faces, [(n, n, n)] * 2, mat)


def sphere(name, centre, radius, n_lon, n_lat, mat):
    verts, tverts, normals_v = [], [], []
    for j in range(n_lat + 1):
        theta = math.pi * j / n_lat
        for i in range(n_lon + 1):
            phi = 2 * math.pi * i / n_lon
            n = (math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta))
            verts.append(tuple(centre[k] + radius * n[k] for k in range(3)))
            normals_v.append(n)
            tverts.append((i / n_lon, 1.0 - j / n_lat))
    faces = []
    row = n_lon + 1
    for j in range(n_lat):
        for i in range(n_lon):
            a, b, c, d = j * row + i, j * row + i + 1, (j + 1) * row + i + 1, (j + 1) * row + i
            if j != 0:
                faces.append((a, d, b))
            if j != n_lat - 1:
                faces.append((b, d, c))
    normals = [tuple(normals_v[k] for k in f) for f in faces]
    geomobject(name, verts, faces, tverts, faces, normals, mat)




def header(name, comment, background):
    w('*3DSMAX_ASCIIEXPORT\t200')
    w(f'*COMMENT "AsciiExport Version  2,00 - {comment}"')
    w('*SCENE {')
    w(f'\t*SCENE_FILENAME "{name}.max"')
    w('\t*SCENE_FIRSTFRAME 0')
    w('\t*SCENE_LASTFRAME 0')
    w('\t*SCENE_FRAMESPEED 30')
    w('\t*SCENE_TICKSPERFRAME 160')
    w(f'\t*SCENE_BACKGROUND_STATIC {fmt(*background)}')
    w(f'\t*SCENE_AMBIENT_STATIC {fmt(0, 0, 0)}')
    w('}')


def camera(eye, target, fov, tdist):
    """A free camera at `eye` looking at `target`; local -Z is the view direction, +Y up."""
    f = [target[k] - eye[k] for k in range(3)]
    l = math.sqrt(sum(x * x for x in f))
    f = [x / l for x in f]
    up = (0.0, 0.0, 1.0)
    x = [f[1] * up[2] - f[2] * up[1], f[2] * up[0] - f[0] * up[2], f[0] * up[1] - f[1] * up[0]]
    l = math.sqrt(sum(v * v for v in x))
    x = [v / l for v in x]
    y = [x[1] * f[2] - x[2] * f[1], x[2] * f[0] - x[0] * f[2], x[0] * f[1] - x[1] * f[0]]
    z = [-v for v in f]
    w('*CAMERAOBJECT {')
    w('\t*NODE_NAME "Camera01"')
    w('\t*CAMERA_TYPE Free')
    node_tm("Camera01", [x, y, z, eye])
    w('\t*CAMERA_SETTINGS {')
    w('\t\t*TIMEVALUE 0')
    w('\t\t*CAMERA_NEAR 0.0000')
    w('\t\t*CAMERA_FAR 1000.0000')
    w(f'\t\t*CAMERA_FOV {fov:.4f}')
    w(f'\t\t*CAMERA_TDIST {tdist:.4f}')
    w('\t}')
    w('}')


def omni(name, position, color, intensity):
    w('*LIGHTOBJECT {')
    w(f'\t*NODE_NAME "{name}"')
    w('\t*LIGHT_TYPE Omni')
    node_tm(name, [(1, 0, 0), (0, 1, 0), (0, 0, 1), position])
    w('\t*LIGHT_SHADOWS Raytraced')
    w('\t*LIGHT_USELIGHT 1')
    w('\t*LIGHT_SETTINGS {')
    w('\t\t*TIMEVALUE 0')
    w(f'\t\t*LIGHT_COLOR {fmt(*color)}')
    w(f'\t\t*LIGHT_INTENS {intensity:.4f}')
    w('\t}')
    w('}')


def save(path):
    with open(path, "w", newline="\r\n") as fh:
        fh.write("\n".join(out) + "\n")
