#!/usr/bin/env python3
"""Build and run every tmrac benchmark: ``python bench/run.py``.

1. configures and builds the C++ targets with CMake into build/bench (Release, -O3,
   -DTMRAC_BUILD_BENCH=ON; incremental after the first run),
2. runs bench/step_bench (C++ step cost vs flop and latency floors; then the MIMO step of
   SPEC §9, its u_c QP's share and worst case), and bench/mimo_sim_bench (where a step of
   Python's MIMO simulate goes; the binding's held <4, 2> controller bit for bit against the
   dynamic one),
3. runs bench/rt_loop (1 kHz / 10 kHz real-time loop, 3 s per run),
4. runs bench/bench_python.py (tmrac.simulate vs plain Python, NumPy, python-control,
   solve_ivp; ctrl.step binding floor; simulate_many threads; MIMO Example 3 vs plain Python
   and NumPy loops),
printing every table, and writes the whole output to build/bench/results.txt.
Installs `control` and `scipy` with pip if either is missing. No timing asserts.

Options: --native also builds and runs step_bench with -march=native; --quick uses fewer
repetitions; --only {cpp,rt,python} runs one part; --build-dir DIR builds there instead of
build/bench (and writes results.txt there); --siso-base COMMIT also runs bench/siso_compare.py
(the SISO step of this tree against COMMIT's, e.g. 2938b98, the tree before MIMO).
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
import shutil
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BUILD = os.path.join(ROOT, "build", "bench")  # --build-dir replaces it
OUT = []


def say(text=""):
    print(text, flush=True)
    OUT.append(text)


def run(cmd, capture=True, **kw):
    """Runs cmd, echoing its output as it comes; returns the output."""
    say(f"$ {' '.join(cmd)}")
    if not capture:
        subprocess.run(cmd, check=True, **kw)
        return ""
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, **kw)
    lines = []
    for line in proc.stdout:
        line = line.rstrip("\n")
        lines.append(line)
        say(line)
    if proc.wait() != 0:
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}")
    return "\n".join(lines)


def machine():
    model = "(unknown)"
    if shutil.which("lscpu"):
        for line in subprocess.run(["lscpu"], capture_output=True, text=True).stdout.splitlines():
            if line.startswith("Model name"):
                model = line.split(":", 1)[1].strip()
    cxx = "(unknown)"
    for c in ("c++", "g++", "clang++"):
        if shutil.which(c):
            cxx = subprocess.run(
                [c, "--version"], capture_output=True, text=True
            ).stdout.splitlines()[0]
            break
    say(
        f"machine: {model}; {os.cpu_count()} CPUs; {platform.platform()}; compiler {cxx}; "
        f"Python {platform.python_version()}; load average "
        f"{'/'.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    rev = (
        subprocess.run(
            ["git", "-C", ROOT, "rev-parse", "--short", "HEAD"], capture_output=True, text=True
        ).stdout.strip()
        or "(no git)"
    )
    dirty = subprocess.run(
        ["git", "-C", ROOT, "status", "--porcelain", "--untracked-files=no"],
        capture_output=True,
        text=True,
    ).stdout.strip()
    say(
        f"tree: {rev}{' + uncommitted changes' if dirty else ''} (the C++ benchmarks build "
        f"these headers; the Python one imports the installed tmrac)"
    )


def ensure_python_deps():
    missing = [
        m for m in ("control", "scipy", "distributed") if importlib.util.find_spec(m) is None
    ]
    if missing:
        run([sys.executable, "-m", "pip", "install", "--quiet", *missing])


def build(native):
    cfg = [
        "cmake",
        "-S",
        ROOT,
        "-B",
        BUILD,
        "-DTMRAC_BUILD_BENCH=ON",
        "-DCMAKE_BUILD_TYPE=Release",
        f"-DTMRAC_BENCH_NATIVE={'ON' if native else 'OFF'}",
    ]
    run(cfg)
    targets = ["step_bench", "rt_loop", "basis_bench", "mimo_sim_bench"]
    targets += ["step_bench_native"] if native else []
    run(["cmake", "--build", BUILD, "-j", str(min(2, os.cpu_count() or 1)), "--target", *targets])


def exe(name):
    return os.path.join(BUILD, "bench", name)


def main():
    ap = argparse.ArgumentParser(description="Build and run the tmrac benchmarks.")
    ap.add_argument("--native", action="store_true", help="also step_bench with -march=native")
    ap.add_argument("--quick", action="store_true", help="fewer repetitions")
    ap.add_argument("--only", choices=("cpp", "rt", "python"), help="run one part")
    ap.add_argument("--build-dir", help="CMake build directory (default: build/bench)")
    ap.add_argument(
        "--siso-base",
        metavar="COMMIT",
        help="also bench/siso_compare.py: the SISO step against COMMIT's (builds it; minutes)",
    )
    args = ap.parse_args()
    if args.build_dir:
        global BUILD
        BUILD = os.path.abspath(args.build_dir)
    t_all = time.perf_counter()
    phases = []

    def phase(name, fn):
        say(f"\n===== {name} =====")
        t0 = time.perf_counter()
        fn()
        phases.append((name, time.perf_counter() - t0))

    machine()
    if args.only in (None, "cpp", "rt"):
        phase("build (CMake, build/bench)", lambda: build(args.native))
    if args.only in (None, "cpp"):
        reps = ["--reps", "1000"] if args.quick else []
        phase("C++ step cost: step_bench", lambda: run([exe("step_bench"), *reps]))
        if args.native:
            phase(
                "C++ step cost: step_bench_native (-march=native)",
                lambda: run([exe("step_bench_native"), *reps]),
            )
        phase(
            "C++ MIMO simulate, its parts: mimo_sim_bench",
            lambda: run([exe("mimo_sim_bench"), "10" if args.quick else "30"]),
        )
        if args.siso_base:
            script = [sys.executable, os.path.join(ROOT, "bench", "siso_compare.py")]
            phase(
                f"C++ SISO step vs {args.siso_base}: siso_compare.py",
                lambda: run(script + ["--base", args.siso_base]),
            )
    if args.only in (None, "rt"):
        secs = ["--seconds", "1.5" if args.quick else "3"]
        phase("real-time loop: rt_loop", lambda: run([exe("rt_loop"), *secs]))
    if args.only in (None, "python"):
        ensure_python_deps()
        py = [sys.executable, os.path.join(ROOT, "bench", "bench_python.py")]
        phase("Python: bench_python.py", lambda: run(py + (["--quick"] if args.quick else [])))
        quick = ["--quick"] if args.quick else []
        for name in ("bench_objectives.py", "bench_basis.py", "bench_distributed.py"):
            script = [sys.executable, os.path.join(ROOT, "bench", name)]
            if name == "bench_basis.py":
                script += ["--bin", exe("basis_bench")]
            phase(f"Python: {name}", lambda script=script: run(script + quick))

    say("\n===== summary =====")
    for name, t in phases:
        say(f"  {name:<52}{t:7.1f} s")
    say(f"  {'total':<52}{time.perf_counter() - t_all:7.1f} s")
    os.makedirs(BUILD, exist_ok=True)
    with open(os.path.join(BUILD, "results.txt"), "w") as f:
        f.write("\n".join(OUT) + "\n")
    print(f"(written to {os.path.relpath(os.path.join(BUILD, 'results.txt'), ROOT)})")


if __name__ == "__main__":
    main()
