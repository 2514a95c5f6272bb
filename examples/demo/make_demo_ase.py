#!/usr/bin/env python3
"""Writes examples/demo/demo.ase: the close-up glint demo scene (3ds Max ASCII Scene Export 2.00 style).

A scratched-metal floor plate, a brushed-metal sphere and a matte backdrop under one small omni
light, seen by a free camera (about one texel per pixel: the glints are seen up close). Re-run
this script to regenerate the file; the normal maps beside it are made by `pnd-build gen` (see
README.md in this folder).
"""
import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
from ase_writer import camera, header, material, omni, quad, save, sphere, w  # noqa: E402

header("demo", "pnd demo scene, written by examples/demo/make_demo_ase.py", (0.02, 0.02, 0.025))
w('*MATERIAL_LIST {')
w('\t*MATERIAL_COUNT 3')
material(0, "scratched_steel", (0.02, 0.02, 0.02), (0.9, 0.9, 0.9), 0.9, 1.0, bump="scratches_micro.png", tiling=2.0)
material(1, "brushed_aluminium", (0.02, 0.02, 0.02), (0.92, 0.92, 0.94), 0.9, 1.0, bump="brushed_micro.png", tiling=1.0)
material(2, "backdrop", (0.35, 0.33, 0.3), (0.0, 0.0, 0.0), 0.0, 0.0)
w('}')
# Floor plate of scratched steel (4 x 4 units), sphere of brushed aluminium, a matte back wall.
quad("Plate", [(-2, -2, 0), (2, -2, 0), (2, 2, 0), (-2, 2, 0)], 1.0, 0)
sphere("Sphere", (0.0, 0.6, 0.7), 0.7, 36, 18, 1)
quad("Backdrop", [(-4, 3, 0), (4, 3, 0), (4, 3, 4), (-4, 3, 4)], 1.0, 2)
camera((0.0, -5.0, 2.4), (0.0, 0.2, 0.3), 0.7854, 5.0)
# One small omni light behind the sphere, high up, so its mirror image falls on the plate.
omni("Omni01", (0.0, 2.5, 3.2), (1.0, 0.97, 0.92), 1.0)
save(sys.argv[1] if len(sys.argv) > 1 else "demo.ase")
