#!/usr/bin/env python3
"""Where the time goes: a callgrind or perf profile of `render` grouped into categories.

Input, one of:
  * a callgrind output file (valgrind --tool=callgrind --callgrind-out-file=F render ...):
    exclusive instruction counts per (source file, function) from `callgrind_annotate
    --inclusive=no --auto=no`; with line tables (the release profile has them) code inlined into a
    function is listed under its own source file, which lets the BVH's triangle callback (render's
    bvh.rs inside obvhs's traversal) and the inlined path loop be told apart;
  * a perf data file (perf record -e cpu-clock ... render ...): samples per symbol from
    `perf report --no-children --sort sym`.

Output (stdout): the categories with their share, then the top symbols. Categories are assigned
by the first matching rule of RULES below (symbol substring, optionally restricted to a source
file); the rest is "other". Standard library only (plus callgrind_annotate or perf on PATH).

Usage: python3 scripts/profile_summary.py FILE [--top 25] [--markdown]
"""

import argparse
import collections
import re
import subprocess
import sys

# (category, symbol substrings, source-file substring or None). First match wins.
RULES = [
    ("scene load (ASE parse, BVH build, mixture load)", ["render::ase::", "ase_scene::", "obvhs::ploc", "obvhs::bvh2", "bvh2_to_cwbvh",
     "Accel::build", "padded_bounds", "dec2flt", "FromStr", "from_utf8", "rdst::", "core::slice::sort", "pnd_format::",
     "microstructure::prepare", "hash_long_internal", "fdeflate::decompress", "png::", "MixtureView>::open"], None),
    # Since the hot path's inlining (Accel::intersect_v3 / occluded_v3 carry the traversal and the
    # triangle test, Integrator::render_pixel_v3 / render_pixel_body the whole path loop), callgrind
    # tells the parts apart by the source file of the inlined code; perf sees the symbols only.
    ("triangle test (in the traversal callback)", ["Accel::intersect", "Accel::occluded"], "render/src/bvh.rs"),
    ("BVH traversal (obvhs CwBvh, ray setup)", ["Accel::intersect", "Accel::occluded"], "obvhs"),
    ("hit -> SurfaceInteraction (+ pixel footprint)", ["render_pixel"], "render/src/bvh.rs"),
    ("BSDF evaluation / sampling", ["render_pixel"], "render/src/bsdf/"),
    ("BSDF evaluation / sampling", ["render_pixel"], "render/src/ndf/"),
    ("BSDF construction (material -> Bsdf, clones)", ["render_pixel"], "render/src/standard.rs"),
    ("BSDF construction (material -> Bsdf, clones)", ["render_pixel"], "render/src/material.rs"),
    ("light sampling and light hits", ["render_pixel"], "render/src/light.rs"),
    ("sample streams, pixel pattern, camera rays", ["render_pixel"], "render/src/sampler.rs"),
    ("sample streams, pixel pattern, camera rays", ["render_pixel"], "render/src/camera.rs"),
    ("sample streams, pixel pattern, camera rays", ["render_pixel"], "rand_pcg"),
    ("sample streams, pixel pattern, camera rays", ["render_pixel"], "xxhash"),
    ("triangle test (in the traversal callback)", ["CwBvh::ray_traverse"], "render/src/bvh.rs"),
    ("triangle test (in the traversal callback)", ["WatertightRay::intersect"], None),
    ("BVH traversal (obvhs CwBvh, ray setup)", ["CwBvh::ray_traverse", "Accel::intersect", "Accel::occluded"], None),
    ("hit -> SurfaceInteraction (+ pixel footprint)", ["Accel::interaction", "compute_differentials"], None),
    ("ray differentials at bounces", ["bounce_differentials"], None),
    ("P-NDF candidate gathering (pnd-query)", ["footprint_ndf_into", "LevelRef::new", "element_extent",
     "MixtureView>::query", "pnd_query::query", "pnd_query::view", "pnd_query::contribution"], None),
    ("P-NDF evaluation / sampling (pnd-query)", ["FootprintNdf::", "pnd_query::candidates", "render::ndf::pndf"], None),
    ("exp (libm; P-NDF Gaussians)", ["__expf", "expf"], None),
    ("BSDF construction (material -> Bsdf, clones)", ["Bsdf::at", "Bsdf::from_parameters", "shading_frame",
     "SceneMaterial::", "scene::Material as core::clone", "Microstructure::bsdf", "Microstructure::footprint",
     "texture_frame", "TextureMap as core::clone", "String as core::clone", "PathBuf as core::clone",
     "exp2f", "powf", "bound_anisotropy", "drop_in_place", "Drop>::drop", "PixelNdfCache"], None),
    ("BSDF evaluation / sampling", ["Bsdf::f", "Bsdf::pdf", "Bsdf::sample_f", "lobe_probabilities",
     "render::bsdf::", "render::ndf::"], None),
    ("light sampling and light hits", ["render::light::"], None),
    ("light sampling and light hits", ["call_mut"], "render/src/light.rs"),
    ("sample streams, pixel pattern, camera rays", ["render::sampler::", "rand_pcg", "xxhash", "xxh3",
     "generate_ray", "inverse_normal_cdf", "__ieee754_log", "__log"], None),
    ("sin/cos (libm; light cone, cosine hemisphere)", ["sincosf", "__sinf", "__cosf"], None),
    ("fmaf calls (no FMA in the x86-64 baseline)", ["fmaf"], None),
    ("film and image output", ["render::film::", "fdeflate", "image::", "exr::", "miniz", "crc32", "adler"], None),
    ("heap allocation (malloc/free)", ["malloc", "free", "realloc", "calloc", "unlink_chunk", "__rust_alloc",
     "__rust_dealloc", "RawVec", "finish_grow", "grow_one", "consolidate", "systrim", "sysmalloc"], None),
    ("memcpy / memset", ["memcpy", "memmove", "memset"], None),
    ("path loop (integrator, inlined)", ["call_mut", "render::integrator::", "rayon"], None),
    ("kernel", ["[k]"], None),
]


def categorize(sym, src):
    for cat, subs, file_sub in RULES:
        if file_sub is not None and (src is None or file_sub not in src):
            continue
        if any(s in sym for s in subs):
            return cat
    return "other"


def from_callgrind(path):
    out = subprocess.run(["callgrind_annotate", "--inclusive=no", "--auto=no", "--threshold=100", path],
                         check=True, capture_output=True, text=True).stdout
    rows = []
    for line in out.splitlines():
        m = re.match(r"\s*([\d,]+) \(\s*[\d.]+%\)\s+(.*?):(.*?)( \[.*\])?$", line)
        if m and "PROGRAM TOTALS" not in line:
            rows.append((m.group(3), m.group(2), int(m.group(1).replace(",", ""))))
    return rows, "Ir"


def from_perf(path):
    out = subprocess.run(["perf", "report", "-i", path, "--no-children", "--sort", "sym", "--stdio", "-F", "sample,sym"],
                         check=True, capture_output=True, text=True).stdout
    rows = []
    for line in out.splitlines():
        m = re.match(r"\s*(\d+)\s+(\[[.k]\])\s+(.*)$", line)
        if m:
            sym = m.group(3).strip()
            rows.append((sym if m.group(2) == "[.]" else "[k] " + sym, None, int(m.group(1))))
    return rows, "samples"


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("file")
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--markdown", action="store_true")
    args = ap.parse_args()
    with open(args.file, "rb") as f:
        head = f.read(64)
    rows, unit = from_callgrind(args.file) if b"callgrind" in head or b"version:" in head else from_perf(args.file)
    total = sum(r[2] for r in rows) or 1
    cats, syms = collections.Counter(), collections.Counter()
    for sym, src, n in rows:
        cats[categorize(sym, src)] += n
        syms[sym] += n
    if args.markdown:
        print(f"| category | share ({unit}) |\n|---|---:|")
        for c, n in cats.most_common():
            print(f"| {c} | {100 * n / total:.1f}% |")
        print(f"\n| top symbol (exclusive) | share | category |\n|---|---:|---|")
        for s, n in syms.most_common(args.top):
            print(f"| `{s[:90]}` | {100 * n / total:.1f}% | {categorize(s, None) if s != 'call_mut' else ''} |")
    else:
        print(f"# {args.file}: {total:,} {unit}")
        for c, n in cats.most_common():
            print(f"{100 * n / total:6.2f}%  {c}")
        print("# top symbols (exclusive)")
        for s, n in syms.most_common(args.top):
            print(f"{100 * n / total:6.2f}%  {s[:140]}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
