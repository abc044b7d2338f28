#!/usr/bin/env python3
"""Read time: bubblemesh (`info`, one thread) against OpenCASCADE's STEPControl_Reader or
IGESControl_Reader (ReadFile + TransferRoots, via OCP), on the same files, in the same run. For
an IGES file bubblemesh sewed (its faces share no edge), OpenCASCADE's time also holds
BRepBuilderAPI_Sewing of the transferred shape at the distance bubblemesh sewed at.

Usage: .venv/bin/python scripts/bench_read.py [--bin target/release/bubblemesh] [--repeat 3]
       [--markdown docs/benchmarks/read.md] [FILES or DIRS ...]
       (default: ../shared/step-corpus, else fixtures/; .step, .stp, .igs, .iges files)

Prints per file the best-of-N wall time of each and the ratio bubblemesh / OpenCASCADE, and the
totals. Both read the whole file into a B-rep; OpenCASCADE's time includes its shape healing,
bubblemesh's its (u, v) loop construction.
"""
import argparse
import json
import pathlib
import subprocess
import sys
import time

from OCP.BRepBuilderAPI import BRepBuilderAPI_Sewing
from OCP.IFSelect import IFSelect_RetDone
from OCP.IGESControl import IGESControl_Reader
from OCP.STEPControl import STEPControl_Reader

ROOT = pathlib.Path(__file__).resolve().parent.parent


def is_iges(path):
    return path.suffix.lower() in (".igs", ".iges")


def occ_read(path, sew_distance=None):
    r = IGESControl_Reader() if is_iges(path) else STEPControl_Reader()
    if r.ReadFile(str(path)) != IFSelect_RetDone:
        raise RuntimeError(f"OpenCASCADE cannot read {path}")
    r.TransferRoots()
    shape = r.OneShape()
    if sew_distance is not None:
        s = BRepBuilderAPI_Sewing(sew_distance)
        s.Add(shape)
        s.Perform()
        shape = s.SewedShape()
    return shape


def sewing_distance(binary, path):
    """The distance bubblemesh sewed `path` at, None where it sewed nothing."""
    if not is_iges(path):
        return None
    out = subprocess.run([binary, "info", "--json", str(path)], capture_output=True, text=True)
    facts = json.loads(out.stdout)[0]
    return (facts.get("sewing") or {}).get("distance")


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
        files += sorted(q for q in p.iterdir()
                        if q.suffix.lower() in (".step", ".stp", ".igs", ".iges")) if p.is_dir() else [p]
    if not pathlib.Path(a.bin).exists():
        sys.exit(f"{a.bin} not found: run cargo build --release first")
    print(f"{'file':28s} {'bytes':>9s} {'bubblemesh s':>12s} {'OCC s':>8s} {'ratio':>6s}")
    rows = ["| file | bytes | bubblemesh s | OpenCASCADE s | ratio |", "|---|---:|---:|---:|---:|"]
    tb = to = 0.0
    for f in files:
        run = lambda: subprocess.run([a.bin, "info", "--threads", "1", str(f)], check=False, capture_output=True)
        b = best_of(a.repeat, run)
        d = sewing_distance(a.bin, f)
        o = best_of(a.repeat, lambda: occ_read(f, d))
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
                       "STEPControl_Reader or IGESControl_Reader (ReadFile + TransferRoots, "
                       "in-process; for an IGES file bubblemesh sews, then BRepBuilderAPI_Sewing "
                       "at the same distance), best of "
                       f"{a.repeat}, one thread each; ratios below 1: bubblemesh is faster.\n\n"
                       + "\n".join(rows))


if __name__ == "__main__":
    main()
