#!/usr/bin/env python3
"""pnd's `render` against Mitsuba 3 on the anchor scene (issue 15): speed and image agreement.

The scene comes from scripts/anchor_scene.py: pnd renders the ASE file it writes, Mitsuba a dict
built from the same description (the same rounded numbers):
  * geometry: the plane and the 16,128-triangle sphere as PLY meshes with the same per-vertex
    normals (pnd reads them as per-corner *MESH_NORMALS), diffuse BSDFs wrapped in `twosided`
    (pnd's opaque lobes are two-sided);
  * light: pnd turns the omni light of intensity I into a sphere of radius r = 0.2 emitting
    L = I / (pi r^2) from its outside (crates/render/src/light.rs); Mitsuba gets a `sphere` of the
    same centre and radius with an `area` emitter of radiance L and a black BSDF (pnd's lights
    absorb what hits them);
  * camera: `perspective`, horizontal fov 45 degrees (`fov_axis` x), the ASE camera's position,
    view direction and up; box pixel filter and independent samples on both sides
    (`--filter box --sampler uniform` for pnd, `rfilter: box` and `independent` for Mitsuba);
  * depth: pnd's --max-depth counts scattering events (1 = direct lighting; the integrator stops
    at the hit after the last one, after adding its emission), Mitsuba's `max_depth` counts path
    segments (1 = visible emitters only, 2 = direct lighting), so Mitsuba gets max_depth = pnd + 1
    = 5. Russian roulette: pnd starts after three scattering events with survival
    min(max(throughput), 0.95), which is Mitsuba's rule with rr_depth = 3.
  * threads: 2 on both (`--threads 2`, dr.set_thread_count(2)).

Reported per renderer: Msamples/s = width*height*spp / seconds (wall clock), and, since the machine
is shared, the same per CPU second times the thread count (what the render would reach with the
cores to itself). Mitsuba: the `mi.render` call only (with dr.eval/sync), for seeds 0, 1, ...
(seed 0 is cold: for llvm_ad_rgb it includes tracing and compiling the kernel). pnd: the whole process (parse, BVH, render, PNG and EXR writing) and the
frame time it prints itself (BVH build, render, image writing; no parsing). The runs are back to
back in one process; the load average is printed next to every timing.

Image agreement: each image is divided by its mean (total energy normalised; the ratio of the
means is printed as well), then the relative L1 and RMSE of pnd(seed 0) against Mitsuba(seed 0)
are compared with the same metrics between seeds 0 and 1 of each renderer (the noise level).
For independent images E|a-b|^2 = var_a + var_b + bias^2, so "excess" = cross RMSE /
sqrt((pnd-pnd^2 + mi-mi^2) / 2) is about 1 when the renderers agree within noise; the same is shown
on 8x8-pixel block means, where noise is 8x lower and a systematic difference would stand out.

Requirements: `pip install mitsuba numpy`; the llvm variant needs Debian's `libllvm19`
(`apt-get install -y libllvm19`). Without mitsuba the script prints one line and exits 0. Never
run in CI. Usage:
    python3 scripts/compare_mitsuba.py [--out DIR] [--render target/release/render] [--no-build]
        [--variants scalar_rgb,llvm_ad_rgb] [--spp 64] [--repeats 3] [--interleave]
"""

import argparse
import json
import os
import re
import resource
import struct
import subprocess
import sys
import time

if "DRJIT_LIBLLVM_PATH" not in os.environ:
    for cand in ("/usr/lib/x86_64-linux-gnu/libLLVM-19.so", "/usr/lib/x86_64-linux-gnu/libLLVM.so.19.1"):
        if os.path.exists(cand):
            os.environ["DRJIT_LIBLLVM_PATH"] = cand
            break

try:
    import drjit as dr
    import mitsuba as mi
    import numpy as np
except ImportError as e:  # pragma: no cover - optional tool
    print(f"compare_mitsuba: skipped ({e.name or e} is not importable; pip install mitsuba numpy)")
    sys.exit(0)

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
import anchor_scene  # noqa: E402

BLOCK = 8


def load_avg():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def write_ply(path, positions, normals, faces):
    with open(path, "wb") as f:
        f.write(
            (
                "ply\nformat binary_little_endian 1.0\n"
                f"element vertex {len(positions)}\n"
                "property float x\nproperty float y\nproperty float z\n"
                "property float nx\nproperty float ny\nproperty float nz\n"
                f"element face {len(faces)}\nproperty list uchar int vertex_indices\nend_header\n"
            ).encode("ascii")
        )
        for p, n in zip(positions, normals):
            f.write(struct.pack("<6f", *p, *n))
        for a, b, c in faces:
            f.write(struct.pack("<B3i", 3, a, b, c))


def mitsuba_scene(desc, work, spp):
    s = desc["settings"]
    light = desc["light"]
    r = light["radius"]
    radiance = [c * light["intensity"] / (np.pi * r * r) for c in light["color"]]
    right, up, back, pos = desc["camera"]["frame"]
    target = [p - b for p, b in zip(pos, back)]
    try:
        to_world = mi.ScalarTransform4f().look_at(origin=list(pos), target=target, up=list(up))
    except TypeError:
        to_world = mi.ScalarTransform4f.look_at(origin=list(pos), target=target, up=list(up))
    scene = {
        "type": "scene",
        "integrator": {"type": "path", "max_depth": s["max_depth"] + 1, "rr_depth": 3},
        "sensor": {
            "type": "perspective",
            "fov": desc["camera"]["fov_x_deg"],
            "fov_axis": "x",
            "to_world": to_world,
            "sampler": {"type": "independent", "sample_count": spp},
            "film": {
                "type": "hdrfilm",
                "width": s["width"],
                "height": s["height"],
                "rfilter": {"type": "box"},
                "pixel_format": "rgb",
            },
        },
        "light": {
            "type": "sphere",
            "center": list(light["position"]),
            "radius": r,
            "emitter": {"type": "area", "radiance": {"type": "rgb", "value": radiance}},
            "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.0, 0.0, 0.0]}},
        },
    }
    for m in desc["meshes"]:
        path = os.path.join(work, f"{m['name']}.ply")
        write_ply(path, m["positions"], m["normals"], m["faces"])
        rgb = list(desc["materials"][m["material"]]["diffuse"])
        scene[m["name"]] = {
            "type": "ply",
            "filename": path,
            "face_normals": False,
            "bsdf": {"type": "twosided", "bsdf": {"type": "diffuse", "reflectance": {"type": "rgb", "value": rgb}}},
        }
    return scene


def render_mitsuba(variant, desc, work, spp, seeds):
    mi.set_variant(variant)
    dr.set_thread_count(desc["settings"]["threads"])
    scene = mi.load_dict(mitsuba_scene(desc, work, spp))
    out = []
    for seed in seeds:
        load = load_avg()
        c0, t0 = time.process_time(), time.perf_counter()
        img = mi.render(scene, spp=spp, seed=seed)
        dr.eval(img)
        dr.sync_thread()
        secs, cpu = time.perf_counter() - t0, time.process_time() - c0
        arr = np.array(img, dtype=np.float64)[..., :3]
        mi.Bitmap(img).write(os.path.join(work, f"mitsuba_{variant}_{seed}.exr"))
        out.append({"seed": seed, "seconds": secs, "cpu_seconds": cpu, "load": load, "image": arr})
    return out


def read_exr(path):
    return np.array(mi.Bitmap(path), dtype=np.float64)[..., :3]


def render_pnd(exe, ase, work, seeds, spp):
    flags = list(anchor_scene.RENDER_FLAGS)
    flags[flags.index("--spp") + 1] = str(spp)
    out = []
    for seed in seeds:
        png, exr = os.path.join(work, f"pnd_{seed}.png"), os.path.join(work, f"pnd_{seed}.exr")
        cmd = [exe, ase, "-o", png, "--exr", exr, "--seed", str(seed), *flags]
        load = load_avg()
        r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
        p = subprocess.run(cmd, check=True, capture_output=True, text=True)
        secs, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
        m = re.search(r"frame \d+: wrote .* in ([0-9.]+) s", p.stderr)
        out.append({"seed": seed, "seconds": secs, "cpu_seconds": cpu, "frame_seconds": float(m.group(1)) if m else None, "load": load,
                    "image": read_exr(exr), "command": " ".join(cmd)})
    return out


def metrics(a, b):
    a, b = a / a.mean(), b / b.mean()
    d = a - b
    h, w = (a.shape[0] // BLOCK) * BLOCK, (a.shape[1] // BLOCK) * BLOCK

    def blocks(x):
        return x[:h, :w].reshape(h // BLOCK, BLOCK, w // BLOCK, BLOCK, -1).mean(axis=(1, 3))

    db = blocks(a) - blocks(b)
    return {"rel_l1": float(np.abs(d).mean()), "rel_rmse": float(np.sqrt((d * d).mean())),
            "block_rel_rmse": float(np.sqrt((db * db).mean()))}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default=os.path.join(ROOT, "target", "compare_mitsuba"))
    ap.add_argument("--render", default=os.path.join(ROOT, "target", "release", "render"))
    ap.add_argument("--no-build", action="store_true", help="do not run cargo build --release -p render first")
    ap.add_argument("--variants", default="scalar_rgb,llvm_ad_rgb")
    ap.add_argument("--spp", type=int, default=anchor_scene.SPP)
    ap.add_argument("--repeats", type=int, default=3, help="timed renders per renderer (seeds 0, 1, ...; at least 2)")
    ap.add_argument("--interleave", action="store_true",
                    help="render seed by seed, pnd then every variant, instead of all of pnd's renders first "
                         "(on a shared machine the renderers then see the same load; Mitsuba loads its scene again each round, untimed)")
    args = ap.parse_args()
    os.makedirs(args.out, exist_ok=True)
    if not args.no_build:
        subprocess.run(["cargo", "build", "--release", "-q", "-p", "render"], cwd=ROOT, check=True)
    desc = anchor_scene.description()
    ase = anchor_scene.write(os.path.join(args.out, "anchor.ase"), desc)
    s = desc["settings"]
    samples = s["width"] * s["height"] * args.spp
    seeds = list(range(max(2, args.repeats)))
    print(f"# anchor scene {s['width']}x{s['height']}, {args.spp} spp, pnd max depth {s['max_depth']} "
          f"(Mitsuba max_depth {s['max_depth'] + 1}, rr_depth 3), {s['threads']} threads; mitsuba {mi.__version__}")
    print(f"# load average at start: {load_avg()}")
    variants = args.variants.split(",")
    runs = {"pnd": []} | {v: [] for v in variants}
    for round_seeds in ([[sd] for sd in seeds] if args.interleave else [seeds]):
        runs["pnd"] += render_pnd(args.render, ase, args.out, round_seeds, args.spp)
        for v in variants:
            runs[v] += render_mitsuba(v, desc, args.out, args.spp, round_seeds)
    threads = s["threads"]
    print("renderer,seed,seconds,msamples_s,cpu_seconds,msamples_per_cpu_s_x_threads,note,load_avg")
    summary = {"samples": samples, "rows": [], "images": {}}
    for name, rs in runs.items():
        for r in rs:
            note = ""
            if name == "pnd":
                note = f"whole process; frame (BVH+render+write) {r['frame_seconds']:.3f} s = {samples / r['frame_seconds'] / 1e6:.3f} Msamples/s"
            elif name.startswith("llvm"):
                note = "render call; cold (trace+compile)" if r["seed"] == seeds[0] else "render call; warm"
            else:
                note = "render call"
            per_cpu = samples / max(r["cpu_seconds"], 1e-9) * threads / 1e6
            print(f"{name},{r['seed']},{r['seconds']:.3f},{samples / r['seconds'] / 1e6:.3f},{r['cpu_seconds']:.3f},{per_cpu:.3f},"
                  f"{note},{r['load']}")
            summary["rows"].append({k: v for k, v in r.items() if k != "image"} | {"renderer": name,
                                   "msamples_s": samples / r["seconds"] / 1e6})
    pnd_best = max(samples / r["seconds"] for r in runs["pnd"])
    pnd_cpu = max(samples / r["cpu_seconds"] for r in runs["pnd"])
    for name in runs:
        if name != "pnd":
            # Cold llvm runs include the kernel compilation: the best run is a warm one.
            best = max(samples / r["seconds"] for r in runs[name])
            cpu = max(samples / r["cpu_seconds"] for r in runs[name])
            print(f"# pnd whole process / {name} render call, best run each: wall {pnd_best / 1e6:.3f} / {best / 1e6:.3f} = "
                  f"{pnd_best / best:.2f}x; per CPU second {pnd_cpu / cpu:.2f}x")
    print("pair,energy_ratio(b/a),rel_l1,rel_rmse,block_rel_rmse,excess_rmse,excess_block_rmse")
    noise = {n: metrics(rs[0]["image"], rs[1]["image"]) for n, rs in runs.items()}
    for n, m in noise.items():
        print(f"{n} seed0 vs seed1 (noise),1.0000,{m['rel_l1']:.5f},{m['rel_rmse']:.5f},{m['block_rel_rmse']:.5f},,")
    for n in runs:
        if n == "pnd":
            continue
        a, b = runs["pnd"][0]["image"], runs[n][0]["image"]
        m = metrics(a, b)
        ex = m["rel_rmse"] / np.sqrt((noise["pnd"]["rel_rmse"] ** 2 + noise[n]["rel_rmse"] ** 2) / 2)
        exb = m["block_rel_rmse"] / np.sqrt((noise["pnd"]["block_rel_rmse"] ** 2 + noise[n]["block_rel_rmse"] ** 2) / 2)
        er = b.mean() / a.mean()
        print(f"pnd vs {n} (seed 0),{er:.4f},{m['rel_l1']:.5f},{m['rel_rmse']:.5f},{m['block_rel_rmse']:.5f},{ex:.3f},{exb:.3f}")
        summary["images"][n] = m | {"energy_ratio": er, "excess_rmse": ex, "excess_block_rmse": exb}
    summary["noise"] = noise
    print(f"# load average at end: {load_avg()}")
    with open(os.path.join(args.out, "compare_mitsuba.json"), "w") as f:
        json.dump(summary, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
