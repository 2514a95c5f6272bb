#!/usr/bin/env python3
"""Ray traversal of pnd's BVH against Embree on the same triangles and rays (issue 15).

For each mesh (anchor 16k, terrain200k, blob1m: see crates/pnd-bench/src/raytrace.rs) this runs
`pnd-bench raytrace --meshes MESH`, which builds render's `Accel`, generates the primary, bounce
and shadow ray sets, times them single-threaded and writes the mesh, the rays and its per-ray
hits; then it loads the same files into Embree (through `embreex`, single-ray
rtcIntersect1/rtcOccluded1 in one thread), times the same sets the same way (one warm-up pass,
best and median of --repeats passes) and compares the hits: the same triangle, or both missing,
with t within 1e-4 relative (shadow rays: the same occluded flag). pnd and Embree run back to back
per mesh; the load average is printed with every line.

Rates are given per wall-clock second (best and median pass) and per second of the tracing
thread's CPU time (best pass; steadier on a shared machine: pnd-bench reads
CLOCK_THREAD_CPUTIME_ID, this script time.thread_time()). Mrays/s for Embree include the Python binding's per-ray loop (embreex fills one RTCRayHit from
NumPy arrays per ray); the overhead of that loop is measured on a scene whose only triangle no
ray comes near, and reported as "embree_loop_ns" so that a core-only rate can be estimated.

Requirements: `pip install embreex numpy` (skipped with a one-line message when missing). Never
run in CI. Usage:
    python3 scripts/compare_embree.py [--data target/raytrace] [--repeats 5] [--meshes anchor,...]
        [--pnd-bench target/release/pnd-bench] [--no-build] [--robust | --no-robust]
"""

import argparse
import csv
import json
import os
import subprocess
import sys
import time

try:
    import numpy as np
    from embreex import rtcore as rtc
    from embreex import rtcore_scene as rtcs
    from embreex.mesh_construction import TriangleMesh
except ImportError as e:  # pragma: no cover - optional tool
    print(f"compare_embree: skipped ({e.name or e} is not importable; pip install embreex numpy)")
    sys.exit(0)

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MESHES = ["anchor", "terrain200k", "blob1m"]
KINDS = ["primary", "bounce", "shadow"]
REL_T = 1e-4


def load_avg():
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def read_mesh(path):
    with open(path, "rb") as f:
        data = f.read()
    assert data[:8] == b"PNDMESH1", path
    nv, nt = np.frombuffer(data, "<u4", 2, 8)
    pos = np.frombuffer(data, "<f4", nv * 3, 16).reshape(nv, 3)
    idx = np.frombuffer(data, "<u4", nt * 3, 16 + 12 * nv).reshape(nt, 3)
    return np.ascontiguousarray(pos, np.float32), np.ascontiguousarray(idx.astype(np.int32))


def read_rays(path):
    with open(path, "rb") as f:
        data = f.read()
    assert data[:8] == b"PNDRAYS1", path
    kind, n = np.frombuffer(data, "<u4", 2, 8)
    o = np.frombuffer(data, "<f4", n * 3, 16).reshape(n, 3)
    d = np.frombuffer(data, "<f4", n * 3, 16 + 12 * n).reshape(n, 3)
    t = np.frombuffer(data, "<f4", n, 16 + 24 * n)
    return int(kind), np.ascontiguousarray(o), np.ascontiguousarray(d), np.ascontiguousarray(t)


def read_hits(path):
    with open(path, "rb") as f:
        data = f.read()
    assert data[:8] == b"PNDHITS1", path
    (n,) = np.frombuffer(data, "<u4", 1, 8)
    prim = np.frombuffer(data, "<i4", n, 12)
    t = np.frombuffer(data, "<f4", n, 12 + 4 * n)
    return prim, t


def make_scene(robust, vertices, indices):
    try:
        scene = rtcs.EmbreeScene(robust=robust)
    except TypeError:
        scene = rtcs.EmbreeScene()
    TriangleMesh(scene, vertices, indices)
    return scene


def trace(scene, o, d, tmax, shadow):
    # `dists` is used in place by embreex: pass a fresh copy.
    if shadow:
        return scene.run(o, d, dists=tmax.copy(), query="OCCLUDED")
    return scene.run(o, d, dists=tmax.copy(), query="INTERSECT")


def timed(scene, o, d, tmax, shadow, repeats):
    """Best and median wall-clock seconds, best thread CPU seconds, and the process's CPU seconds
    per wall-clock second (about 1 when the trace runs in one thread and has a core)."""
    trace(scene, o, d, tmax, shadow)  # warm-up
    secs, cpu, proc = [], [], []
    for _ in range(repeats):
        p0, c0, t0 = time.process_time(), time.thread_time(), time.perf_counter()
        trace(scene, o, d, tmax, shadow)
        secs.append(time.perf_counter() - t0)
        cpu.append(time.thread_time() - c0)
        proc.append(time.process_time() - p0)
    return min(secs), sorted(secs)[len(secs) // 2], min(cpu), sum(proc) / max(sum(secs), 1e-12)


def loop_overhead_ns(robust, o, d, tmax, repeats):
    """Seconds per ray of embreex's loop on a scene no ray comes near (one far, tiny triangle)."""
    far = np.array([[1e6, 1e6, 1e6], [1e6 + 1e-3, 1e6, 1e6], [1e6, 1e6 + 1e-3, 1e6]], np.float32)
    scene = make_scene(robust, far, np.array([[0, 1, 2]], np.int32))
    _, _, cpu, _ = timed(scene, o, d, tmax, False, repeats)
    return 1e9 * cpu / len(o)


def compare(kind, ours, emb_prim, emb_t):
    prim, t = ours
    n = len(prim)
    if kind == "shadow":
        same = int(np.sum((prim >= 0) == (emb_prim >= 0)))
        return {"agree": same / n, "same_triangle": None, "disagree": n - same, "detail": f"{n - same} flag differences"}
    hit_p, hit_e = prim >= 0, emb_prim >= 0
    both = hit_p & hit_e
    miss_mismatch = int(np.sum(hit_p != hit_e))
    same_tri = both & (prim == emb_prim)
    with np.errstate(invalid="ignore"):
        t_ok = both & (np.abs(t - emb_t) <= REL_T * np.maximum(np.abs(t), 1e-30))
    agree = int(np.sum(~hit_p & ~hit_e)) + int(np.sum(same_tri & t_ok))
    other_tri_same_t = int(np.sum(both & ~same_tri & t_ok))
    t_off = int(np.sum(same_tri & ~t_ok))
    far = int(np.sum(both & ~same_tri & ~t_ok))
    return {
        "agree": agree / n,
        "same_triangle": float(np.sum(same_tri)) / max(int(np.sum(both)), 1),
        "disagree": n - agree,
        "detail": f"{miss_mismatch} hit/miss, {other_tri_same_t} other triangle same t (shared edge), "
        f"{t_off} same triangle t off, {far} other triangle other t",
    }


def run_pnd(exe, data, mesh, repeats):
    cmd = [exe, "raytrace", "--data", data, "--meshes", mesh, "--repeats", str(repeats)]
    out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
    lines = [l for l in out.splitlines() if not l.startswith("#")]
    return {r["kind"]: r for r in csv.DictReader(lines)}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--data", default=os.path.join(ROOT, "target", "raytrace"))
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--meshes", default=",".join(MESHES))
    ap.add_argument("--pnd-bench", default=os.path.join(ROOT, "target", "release", "pnd-bench"))
    ap.add_argument("--no-build", action="store_true", help="do not run cargo build --release -p pnd-bench first")
    ap.add_argument("--robust", action=argparse.BooleanOptionalAction, default=True,
                    help="RTC_SCENE_FLAG_ROBUST (watertight-leaning traversal, embreex's default; on by default)")
    args = ap.parse_args()
    if not args.no_build:
        subprocess.run(["cargo", "build", "--release", "-q", "-p", "pnd-bench"], cwd=ROOT, check=True)
    print(f"# {rtc.EmbreeDevice()!r}, robust={args.robust}; pnd: {args.pnd_bench}")
    print(f"# load average at start: {load_avg()}")
    print("mesh,triangles,kind,rays,pnd_mrays_s,embree_mrays_s,pnd/embree,pnd_cpu_mrays_s,embree_cpu_mrays_s,cpu_ratio,"
          "pnd_median,embree_median,median_ratio,embree_cpu_per_wall,hit_agreement,same_triangle_of_both_hit,detail,load_avg")
    results = []
    overhead = None
    for mesh in args.meshes.split(","):
        pnd = run_pnd(args.pnd_bench, args.data, mesh, args.repeats)
        v, idx = read_mesh(os.path.join(args.data, f"{mesh}.mesh"))
        t0 = time.perf_counter()
        scene = make_scene(args.robust, v, idx)
        for kind in KINDS:
            k, o, d, tmax = read_rays(os.path.join(args.data, f"{mesh}_{kind}.rays"))
            if overhead is None and kind == "primary":
                overhead = loop_overhead_ns(args.robust, o, d, tmax, args.repeats)
            shadow = kind == "shadow"
            if kind == "primary":
                trace(scene, o[:1], d[:1], tmax[:1], False)  # commit (BVH build) outside the timing
                build = time.perf_counter() - t0
            best, med, best_cpu, cpu = timed(scene, o, d, tmax, shadow, args.repeats)
            if shadow:
                emb_prim, emb_t = trace(scene, o, d, tmax, True), None
            else:
                r = scene.run(o, d, dists=tmax.copy(), output=1)
                emb_prim, emb_t = r["primID"], np.where(r["primID"] >= 0, r["tfar"], np.inf)
            agreement = compare(kind, read_hits(os.path.join(args.data, f"{mesh}_{kind}.hits")), emb_prim, emb_t)
            n = len(o)
            e_best, e_med, e_cpu = n / best / 1e6, n / med / 1e6, n / best_cpu / 1e6
            p = {k: (v if k in ("mesh", "kind", "load_avg") else float(v)) for k, v in pnd[kind].items()}
            row = {
                "mesh": mesh, "triangles": int(len(idx)), "kind": kind, "rays": n,
                "pnd_best_mrays_s": p["best_mrays_s"], "pnd_median_mrays_s": p["median_mrays_s"],
                "pnd_cpu_mrays_s": p["cpu_mrays_s"], "embree_cpu_mrays_s": e_cpu,
                "embree_best_mrays_s": e_best, "embree_median_mrays_s": e_med,
                "ratio_best": p["best_mrays_s"] / e_best, "ratio_median": p["median_mrays_s"] / e_med,
                "ratio_cpu": p["cpu_mrays_s"] / e_cpu,
                "embree_cpu_per_wall": cpu, "embree_build_s": build, "pnd_build_s": p["build_s"],
                "pnd_load": p["load_avg"], "load": load_avg(), **agreement,
            }
            results.append(row)
            same = "-" if agreement["same_triangle"] is None else f"{agreement['same_triangle']:.5f}"
            print(f"{mesh},{len(idx)},{kind},{n},{p['best_mrays_s']:.3f},{e_best:.3f},{row['ratio_best']:.2f},"
                  f"{p['cpu_mrays_s']:.3f},{e_cpu:.3f},{row['ratio_cpu']:.2f},"
                  f"{p['median_mrays_s']:.3f},{e_med:.3f},{row['ratio_median']:.2f},{cpu:.2f},"
                  f"{agreement['agree']:.5f},{same},{agreement['detail']},{row['load']}")
        sc = pnd["shadow_closest_hit"]
        print(f"# {mesh}: pnd shadow rays as closest-hit queries: {float(sc['cpu_mrays_s']):.3f} Mrays/s per CPU second "
              f"(any-hit: {float(pnd['shadow']['cpu_mrays_s']):.3f})")
        print(f"# {mesh}: BVH build pnd {float(pnd['primary']['build_s']):.3f} s, Embree {build:.3f} s (Embree may use several threads)")
    print(f"# embreex per-ray loop overhead (scene no ray comes near): {overhead:.1f} ns/ray")
    print(f"# load average at end: {load_avg()}")
    with open(os.path.join(args.data, "compare_embree.json"), "w") as f:
        json.dump({"embree": repr(rtc.EmbreeDevice()), "robust": args.robust, "embree_loop_ns": overhead, "rows": results}, f, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
