#!/usr/bin/env python3
"""Render and BVH-traversal speed for three CPU targets, measured back to back (issue 15).

Builds `render` and `pnd-bench` in release mode three times, each in its own target directory so
that the builds do not invalidate each other:
  default  target/          (x86-64 baseline: SSE2 only)
  v3       target-v3/       RUSTFLAGS="-C target-cpu=x86-64-v3" (AVX2, FMA, BMI2; Haswell and later)
  native   target-native/   RUSTFLAGS="-C target-cpu=native" (this machine; not portable)
then runs --rounds rounds; in each round every variant renders the anchor scene
(scripts/anchor_scene.py, whole process and the frame time `render` prints) and runs
`pnd-bench raytrace --no-write` (single-threaded Mrays/s per mesh and ray kind). The best round of
each variant (by wall clock, and by CPU seconds, which the other users of a shared machine
disturb less) is reported with its ratio to the default target, and the load average with each run;
the EXR images of all variants are compared byte for byte (a pure code-generation change must
not change a bit).
Optional tool, never run in CI; standard library only.

Usage: python3 scripts/cpu_targets.py [--no-build] [--rounds 3] [--variants default,v3,native]
           [--out target/cpu_targets] [--raytrace-repeats 3]
"""

import argparse
import csv
import hashlib
import json
import os
import re
import resource
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
sys.path.insert(0, HERE)
import anchor_scene  # noqa: E402

VARIANTS = {"default": ("target", None), "v3": ("target-v3", "-C target-cpu=x86-64-v3"),
            "native": ("target-native", "-C target-cpu=native")}


def load_avg():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def build(name):
    tdir, flags = VARIANTS[name]
    env = dict(os.environ, CARGO_TARGET_DIR=os.path.join(ROOT, tdir))
    env.pop("RUSTFLAGS", None)
    if flags:
        env["RUSTFLAGS"] = flags
    subprocess.run(["cargo", "build", "--release", "-q", "-p", "render", "-p", "pnd-bench"], cwd=ROOT, env=env, check=True)


def exe(name, binary):
    return os.path.join(ROOT, VARIANTS[name][0], "release", binary)


def run_render(name, ase, out):
    exr = os.path.join(out, f"anchor_{name}.exr")
    cmd = [exe(name, "render"), ase, "-o", os.path.join(out, f"anchor_{name}.png"), "--exr", exr, *anchor_scene.RENDER_FLAGS]
    load = load_avg()
    r0, t0 = resource.getrusage(resource.RUSAGE_CHILDREN), time.perf_counter()
    p = subprocess.run(cmd, check=True, capture_output=True, text=True)
    secs, r1 = time.perf_counter() - t0, resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (r1.ru_utime + r1.ru_stime) - (r0.ru_utime + r0.ru_stime)
    m = re.search(r"frame \d+: .* in ([0-9.]+) s", p.stderr)
    with open(exr, "rb") as f:
        digest = hashlib.sha256(f.read()).hexdigest()[:16]
    return {"process_s": secs, "cpu_s": cpu, "frame_s": float(m.group(1)), "load": load, "exr_sha256": digest}


def run_raytrace(name, out, repeats):
    cmd = [exe(name, "pnd-bench"), "raytrace", "--no-write", "--data", os.path.join(out, f"rt_{name}"), "--repeats", str(repeats)]
    p = subprocess.run(cmd, check=True, capture_output=True, text=True)
    lines = [l for l in p.stdout.splitlines() if not l.startswith("#")]
    return {f"{r['mesh']}/{r['kind']}": {"mrays_s": float(r["best_mrays_s"]), "cpu_mrays_s": float(r["cpu_mrays_s"]),
                                         "load": r["load_avg"]} for r in csv.DictReader(lines)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--no-build", action="store_true")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--variants", default="default,v3,native")
    ap.add_argument("--out", default=os.path.join(ROOT, "target", "cpu_targets"))
    ap.add_argument("--raytrace-repeats", type=int, default=3)
    args = ap.parse_args()
    names = args.variants.split(",")
    os.makedirs(args.out, exist_ok=True)
    if not args.no_build:
        for n in names:
            build(n)
    ase = anchor_scene.write(os.path.join(args.out, "anchor.ase"))
    s = anchor_scene.description()["settings"]
    samples = s["width"] * s["height"] * s["spp"]
    print(f"# load average at start: {load_avg()}")
    renders = {n: [] for n in names}
    rays = {n: [] for n in names}
    for r in range(args.rounds):
        for n in names:
            renders[n].append(run_render(n, ase, args.out))
            rays[n].append(run_raytrace(n, args.out, args.raytrace_repeats))
            x = renders[n][-1]
            print(f"# round {r} {n}: render {x['process_s']:.3f} s (frame {x['frame_s']:.3f} s, CPU {x['cpu_s']:.3f} s), load {x['load']}")
    print("variant,render_process_s,render_frame_s,msamples_s_process,msamples_s_frame,speedup_frame_vs_default,"
          "best_cpu_s,speedup_cpu_vs_default")
    best = {n: min(renders[n], key=lambda x: x["frame_s"]) for n in names}
    best_cpu = {n: min(x["cpu_s"] for x in renders[n]) for n in names}
    base = best[names[0]]["frame_s"]
    for n in names:
        b = best[n]
        print(f"{n},{b['process_s']:.3f},{b['frame_s']:.3f},{samples / b['process_s'] / 1e6:.3f},{samples / b['frame_s'] / 1e6:.3f},"
              f"{base / b['frame_s']:.3f},{best_cpu[n]:.3f},{best_cpu[names[0]] / best_cpu[n]:.3f}")
    keys = list(rays[names[0]][0])
    print("mesh/kind," + ",".join(f"{n}_mrays_s" for n in names) + "," + ",".join(f"{n}/default" for n in names[1:]) + ","
          + ",".join(f"{n}_cpu_mrays_s" for n in names) + "," + ",".join(f"{n}/default_cpu" for n in names[1:]))
    table = {}
    for k in keys:
        bestk = {n: max(rd[k]["mrays_s"] for rd in rays[n]) for n in names}
        cpuk = {n: max(rd[k]["cpu_mrays_s"] for rd in rays[n]) for n in names}
        table[k] = {"wall": bestk, "cpu": cpuk}
        print(f"{k}," + ",".join(f"{bestk[n]:.3f}" for n in names) + "," + ",".join(f"{bestk[n] / bestk[names[0]]:.3f}" for n in names[1:])
              + "," + ",".join(f"{cpuk[n]:.3f}" for n in names) + "," + ",".join(f"{cpuk[n] / cpuk[names[0]]:.3f}" for n in names[1:]))
    digests = {n: {x["exr_sha256"] for x in renders[n]} for n in names}
    same = len(set().union(*digests.values())) == 1
    print(f"# EXR images (sha256 prefix): {digests}; bit-identical across targets: {same}")
    print(f"# load average at end: {load_avg()}")
    with open(os.path.join(args.out, "cpu_targets.json"), "w") as f:
        json.dump({"renders": renders, "raytrace_best": table}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
