#!/usr/bin/env python3
"""Writes examples/glints/glints.ase: the glint demo scene (3ds Max ASCII Scene Export 2.00 style).

Three spheres (flaked car paint, brushed aluminium, scratched steel) on a scratched-steel floor,
seen from afar through a long lens under two small omni lights: every pixel of the spheres covers
about six texels of their microstructure maps and every pixel of the floor five to twenty, the
regime where the footprint P-NDF resolves glints that point sampling only finds after thousands of
samples. Re-run this script to regenerate the file; the normal maps are made by `pnd-build gen`
(see README.md in this folder).
"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from ase_writer import camera, header, material, omni, quad, save, sphere, w  # noqa: E402

header("glints", "pnd glint demo scene, written by examples/glints/make_glints_ase.py", (0.010, 0.012, 0.020))
w('*MATERIAL_LIST {')
w('\t*MATERIAL_COUNT 4')
# Sphere maps tile 8 times around (texel ≈ 2π/(8·512) ≈ 1.5 mm on a unit sphere); the floor's
# 24 times over its 24 units (texel ≈ 2 mm).
material(0, "scratched_floor", (0.03, 0.03, 0.03), (0.85, 0.85, 0.85), 0.9, 1.0, bump="../demo/scratches_micro.png", tiling=24.0)
material(1, "flake_paint", (0.20, 0.015, 0.02), (0.75, 0.72, 0.70), 0.9, 1.0, bump="flakes_micro.png", tiling=8.0)
material(2, "brushed_aluminium", (0.02, 0.02, 0.02), (0.92, 0.92, 0.94), 0.9, 1.0, bump="../demo/brushed_micro.png", tiling=8.0)
material(3, "scratched_steel", (0.02, 0.02, 0.02), (0.90, 0.90, 0.90), 0.9, 1.0, bump="../demo/scratches_micro.png", tiling=8.0)
w('}')
quad("Floor", [(-12, -12, 0), (12, -12, 0), (12, 12, 0), (-12, 12, 0)], 1.0, 0)
sphere("FlakeSphere", (-2.3, 0.0, 1.0), 1.0, 40, 20, 1)
sphere("BrushedSphere", (0.0, 0.6, 1.0), 1.0, 40, 20, 2)
sphere("SteelSphere", (2.3, 0.0, 1.0), 1.0, 40, 20, 3)
# A long lens from 14 units away: 0.45 rad across 640 pixels is 9.8 mm per pixel at the spheres.
camera((0.0, -14.0, 3.2), (0.0, 0.0, 0.8), 0.45, 14.0)
# Behind the spheres, high up: its mirror image on the floor falls below the spheres.
omni("Omni01", (3.0, 22.0, 6.0), (1.0, 0.96, 0.90), 60.0)
# In front, above and to the left of the camera: the spheres' flakes, brushing and scratches
# glint where their normals halve the way to it.
omni("Omni02", (-7.0, -12.0, 10.0), (0.90, 0.94, 1.0), 30.0)
save(sys.argv[1] if len(sys.argv) > 1 else "glints.ase")
