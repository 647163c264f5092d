#!/usr/bin/env python3
"""The SISO step of this tree against an older commit's, same session, alternately.

    python bench/siso_compare.py                 # against 2938b98 (the tree before MIMO)
    python bench/siso_compare.py --base COMMIT --rounds 7 --reps 1000

Checks COMMIT out as a temporary git worktree, copies bench/siso_compare.cpp into it (the
file uses only API both trees have), builds `siso_compare` in both trees (Release, the bench
flags), then runs old, new, old, new, ... `--rounds` times each, and prints per row the
median over rounds of each build's p50 step, the spread (min-max over rounds of the p50s),
new / old of the medians and of the minima (the minima are the steadier on a shared machine:
a round that another process slowed only raises the median). The rows' u checksums must
match between the builds (same results). The worktree is removed at the end. Timing only,
no asserts.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def sh(cmd, **kw):
    return subprocess.run(cmd, check=True, capture_output=True, text=True, **kw).stdout


def build(tree, build_dir):
    eigen = sh([sys.executable, "-m", "cmeel", "cmake"]).strip()
    sh(["cmake", "-S", tree, "-B", build_dir, "-G", "Ninja", "-DTMRAC_BUILD_BENCH=ON",
        "-DCMAKE_BUILD_TYPE=Release", f"-DCMAKE_PREFIX_PATH={eigen}"])  # fmt: skip
    sh(["cmake", "--build", build_dir, "-j", "2", "--target", "siso_compare"])
    return os.path.join(build_dir, "bench", "siso_compare")


def parse(text):
    rows = {}
    for line in text.splitlines():
        *name, p50, mn, checksum = line.split()
        rows[" ".join(name)] = (float(p50), float(mn), checksum)
    return rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--base", default="2938b98")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--reps", type=int, default=1000)
    ap.add_argument("--keep", metavar="DIR", help="base worktree and build in DIR, kept (and "
                    "reused when it exists) instead of removed")  # fmt: skip
    args = ap.parse_args()
    tmp = args.keep or tempfile.mkdtemp(prefix="tmrac-base-")
    old_tree = os.path.join(tmp, "tree")
    if not os.path.isdir(old_tree):
        sh(["git", "-C", ROOT, "worktree", "add", "--detach", old_tree, args.base])
    try:
        with open(os.path.join(ROOT, "bench", "siso_compare.cpp")) as f:
            src = f.read()
        with open(os.path.join(old_tree, "bench", "siso_compare.cpp"), "w") as f:
            f.write(src)
        cml = os.path.join(old_tree, "bench", "CMakeLists.txt")
        with open(cml) as f:
            has = "siso_compare" in f.read()
        if not has:
            with open(cml, "a") as f:
                f.write("tmrac_add_bench(siso_compare siso_compare.cpp)\n")
        old = build(old_tree, os.path.join(tmp, "build"))
        new = build(ROOT, os.path.join(ROOT, "build", "siso_compare"))
        head = sh(["git", "-C", ROOT, "rev-parse", "--short", "HEAD"]).strip()
        print(f"base {args.base} vs this tree ({head} + working tree); {args.rounds} rounds "
              f"each, alternately; {args.reps} batches of 1000 steps per row; load average "
              f"{'/'.join(f'{x:.2f}' for x in os.getloadavg())}")  # fmt: skip
        runs = {"old": [], "new": []}
        for _ in range(args.rounds):
            for key, exe in (("old", old), ("new", new)):
                runs[key].append(parse(sh([exe, str(args.reps)])))
        print(f"{'row':<26} {'base p50':>9} {'(spread)':>15} {'new p50':>9} {'(spread)':>15} "
              f"{'new/base':>8} {'(minima)':>8}  same u")  # fmt: skip
        worst = worst_min = 0.0
        for name in runs["old"][0]:
            o = [r[name][0] for r in runs["old"]]
            n = [r[name][0] for r in runs["new"]]
            same = {r[name][2] for r in runs["old"] + runs["new"]}
            ratio = statistics.median(n) / statistics.median(o)
            ratio_min = min(n) / min(o)
            worst, worst_min = max(worst, ratio), max(worst_min, ratio_min)
            print(f"{name:<26} {statistics.median(o):9.2f} ({min(o):6.2f}-{max(o):6.2f}) "
                  f"{statistics.median(n):9.2f} ({min(n):6.2f}-{max(n):6.2f}) {ratio:8.3f} "
                  f"{ratio_min:8.3f}  {'yes' if len(same) == 1 else 'NO'}")  # fmt: skip
        print(f"largest new/base: {worst:.3f} (medians), {worst_min:.3f} (minima); load "
              f"average now {'/'.join(f'{x:.2f}' for x in os.getloadavg())}")  # fmt: skip
    finally:
        if not args.keep:
            subprocess.run(["git", "-C", ROOT, "worktree", "remove", "--force", old_tree])
            subprocess.run(["rm", "-rf", tmp], check=False)


if __name__ == "__main__":
    main()
