#!/usr/bin/env python3
"""STEP read time: bubblemesh (`info`, one thread) against OpenCASCADE's STEPControl_Reader
(ReadFile + TransferRoots, via OCP), on the same files, in the same run.

Usage: .venv/bin/python scripts/bench_read.py [--bin target/release/bubblemesh] [--repeat 3]
       [--markdown docs/benchmarks/read.md] [FILES or DIRS ...]
       (default: ../shared/step-corpus, else fixtures/)

Prints per file the best-of-N wall time of each and the ratio bubblemesh / OpenCASCADE, and the
totals. Both read the whole file into a B-rep; OpenCASCADE's time includes its shape healing,
bubblemesh's its (u, v) loop construction.
"""
import argparse
import pathlib
import subprocess
import sys
import time

from OCP.IFSelect import IFSelect_RetDone
from OCP.STEPControl import STEPControl_Reader

ROOT = pathlib.Path(__file__).resolve().parent.parent


def occ_read(path):
    r = STEPControl_Reader()
    if r.ReadFile(str(path)) != IFSelect_RetDone:
        raise RuntimeError(f"OpenCASCADE cannot read {path}")
    r.TransferRoots()
    return r.OneShape()


def best_of(n, fn):
    best = float("inf")
    for _ in range(n):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=str(ROOT / "target/release/bubblemesh"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--markdown", help="also write the table to this benchmark document")
    ap.add_argument("inputs", nargs="*")
    a = ap.parse_args()
    inputs = [pathlib.Path(p) for p in a.inputs] or [ROOT / "../shared/step-corpus" if (ROOT / "../shared/step-corpus").exists() else ROOT / "fixtures"]
    files = []
    for p in inputs:
        files += sorted(p.glob("*.st*p")) if p.is_dir() else [p]
    if not pathlib.Path(a.bin).exists():
        sys.exit(f"{a.bin} not found: run cargo build --release first")
    print(f"{'file':28s} {'bytes':>9s} {'bubblemesh s':>12s} {'OCC s':>8s} {'ratio':>6s}")
    rows = ["| file | bytes | bubblemesh s | OpenCASCADE s | ratio |", "|---|---:|---:|---:|---:|"]
    tb = to = 0.0
    for f in files:
        run = lambda: subprocess.run([a.bin, "info", "--threads", "1", str(f)], check=False, capture_output=True)
        b = best_of(a.repeat, run)
        o = best_of(a.repeat, lambda: occ_read(f))
        tb += b
        to += o
        print(f"{f.stem:28s} {f.stat().st_size:9d} {b:12.3f} {o:8.3f} {b / o:6.2f}")
        rows.append(f"| {f.stem} | {f.stat().st_size} | {b:.3f} | {o:.3f} | {b / o:.2f} |")
    print(f"{'total':28s} {'':9s} {tb:12.3f} {to:8.3f} {tb / to:6.2f}")
    rows.append(f"| **total ({len(files)} files)** | | **{tb:.3f}** | **{to:.3f}** | **{tb / to:.2f}** |")
    if a.markdown:
        import benchdoc
        benchdoc.write(a.markdown, "Read time against OpenCASCADE",
                       "scripts/bench_read.py --markdown",
                       "bubblemesh `info --threads 1` as a whole process against OpenCASCADE's "
                       "STEPControl_Reader (ReadFile + TransferRoots, in-process), best of "
                       f"{a.repeat}, one thread each; ratios below 1: bubblemesh is faster.\n\n"
                       + "\n".join(rows))


if __name__ == "__main__":
    main()
