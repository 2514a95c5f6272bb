#!/usr/bin/env python3
"""CPU time of several `render` binaries on one scene, interleaved round by round (issue 15).

Each round runs every binary once (fork + exec, output discarded) and records the process's CPU
seconds (user + system, from wait4's rusage) and its wall time; the best of the rounds is
printed per binary with its speed-up over the first. On a shared machine CPU seconds are what
the render costs with the cores to itself; only ratios from one run are meaningful. A binary may
be a wrapper script that `exec`s render with environment variables (e.g. PND_CPU=baseline).

Usage: python3 scripts/ab_render.py [--rounds 5] [--args "SCENE -o OUT ..."] BIN [BIN ...]
(default args: the anchor scene of scripts/anchor_scene.py at /tmp/anchor.ase with its settings).
Standard library only; never run in CI.
"""

import argparse
import os
import shlex
import sys
import time

DEFAULT_ARGS = ("/tmp/anchor.ase -o /tmp/ab_render.png --width 320 --height 240 --spp 64 --max-depth 4 "
                "--sampler uniform --filter box --light-radius 0.2 --threads 2")


def run(binary, args):
    t0 = time.perf_counter()
    pid = os.fork()
    if pid == 0:
        fd = os.open(os.devnull, os.O_WRONLY)
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        os.execv(binary, [binary] + args)
    _, status, ru = os.wait4(pid, 0)
    if status != 0:
        sys.exit(f"{binary} failed (status {status})")
    return ru.ru_utime + ru.ru_stime, time.perf_counter() - t0


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("binaries", nargs="+")
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--args", default=DEFAULT_ARGS)
    a = ap.parse_args()
    args = shlex.split(a.args)
    with open("/proc/loadavg") as f:
        print("# load average at start:", " ".join(f.read().split()[:3]))
    res = {b: [] for b in a.binaries}
    for _ in range(a.rounds):
        for b in a.binaries:
            res[b].append(run(b, args))
    base = min(c for c, _ in res[a.binaries[0]])
    print("binary,best_cpu_s,best_wall_s,speedup_cpu")
    for b in a.binaries:
        cpu, wall = min(c for c, _ in res[b]), min(w for _, w in res[b])
        print(f"{b},{cpu:.2f},{wall:.2f},{base / cpu:.3f}")
    with open("/proc/loadavg") as f:
        print("# load average at end:", " ".join(f.read().split()[:3]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
