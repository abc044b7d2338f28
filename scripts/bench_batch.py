#!/usr/bin/env python3
"""Batch throughput: files per second and triangles per second of `bubblemesh mesh` over a
file list (by default both shared corpora at --relative 1e-3), with 1 and 2 files at once
(`--jobs`), in one process and with each file in a child process (`--isolate`), and the
overhead of isolation. Each configuration is the whole CLI process, timed from outside, with
a manifest (its lines give the triangles and the per-file seconds); every configuration must
write the same outputs (SHA-256 of each), or the script fails.

    .venv/bin/python scripts/bench_batch.py --bin target/release/bubblemesh [--quick] [--repeat N]

Writes docs/benchmarks/batch.md (with --quick, fixtures/ only, and prints instead).
"""

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import benchdoc  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
CONFIGS = [
    ("in-process", 1, []),
    ("in-process", 2, []),
    ("--isolate", 1, ["--isolate"]),
    ("--isolate", 2, ["--isolate"]),
]


def corpus_files(quick):
    if quick:
        return sorted(str(p) for p in (ROOT / "fixtures").glob("*.step"))
    files = []
    for name in ("step-corpus", "step-corpus-2"):
        d = ROOT.parent / "shared" / name
        files += sorted(str(p) for p in d.glob("*.st*p"))
    return files


def run(binary, files, jobs, extra, options, scratch):
    out = Path(scratch) / "out"
    shutil.rmtree(out, ignore_errors=True)
    manifest = Path(scratch) / "m.jsonl"
    manifest.unlink(missing_ok=True)
    listing = Path(scratch) / "files.txt"
    listing.write_text("".join(f + "\n" for f in files))
    cmd = [binary, "mesh", "--files-from", str(listing), "-o", str(out), "-q",
           "--manifest", str(manifest), "--jobs", str(jobs), *extra, *options]
    t0 = time.monotonic()
    done = subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    wall = time.monotonic() - t0
    if done.returncode not in (0, 1, 3):
        sys.exit(f"{' '.join(cmd)}: exit {done.returncode}: {done.stderr[-2000:]}")
    lines = [json.loads(line) for line in manifest.read_text().splitlines()]
    outputs = {e["key"]: [o["sha256"] for o in e["outputs"]] for e in lines}
    triangles = sum(e["triangles"] for e in lines)
    peak = max((e["peak_memory_bytes"] or 0) for e in lines)
    return wall, len(lines), triangles, outputs, peak


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=str(ROOT / "target/release/bubblemesh"))
    ap.add_argument("--quick", action="store_true", help="fixtures/ only; print, write nothing")
    ap.add_argument("--repeat", type=int, default=1, help="runs per configuration (best kept)")
    ap.add_argument("--relative", default="1e-3")
    args = ap.parse_args()
    files = corpus_files(args.quick)
    if not files:
        sys.exit("no input files (the shared corpora are not beside the checkout)")
    options = ["--relative", args.relative]
    rows = []
    reference = None
    with tempfile.TemporaryDirectory(prefix="bubblemesh-bench-batch-") as scratch:
        for label, jobs, extra in CONFIGS:
            best = None
            for _ in range(args.repeat):
                r = run(args.bin, files, jobs, extra, options, scratch)
                best = r if best is None or r[0] < best[0] else best
            wall, n, triangles, outputs, peak = best
            if reference is None:
                reference = outputs
            elif outputs != reference:
                sys.exit(f"{label} --jobs {jobs}: outputs differ from the first configuration's")
            rows.append((label, jobs, wall, n, triangles, peak))
            print(f"{label:10} jobs {jobs}: {n} files in {wall:.2f} s: {n / wall:.2f} files/s, "
                  f"{triangles / wall:,.0f} triangles/s", flush=True)
    base = {jobs: wall for label, jobs, wall, *_ in rows if label == "in-process"}
    one = rows[0][2]
    table = ["| mode | jobs | files | wall s | files/s | triangles/s | vs 1 job in-process "
             "| isolation overhead | largest peak per file |",
             "|---|---|---|---|---|---|---|---|---|"]
    for label, jobs, wall, n, triangles, peak in rows:
        overhead = f"{wall / base[jobs] - 1:+.1%}" if label != "in-process" else ""
        table.append(f"| {label} | {jobs} | {n} | {wall:.2f} | {n / wall:.2f} | "
                     f"{triangles / wall:,.0f} | {one / wall:.2f}x | {overhead} | "
                     f"{peak / 2**20:.0f} MiB |")
    scope = "fixtures/*.step" if args.quick else "../shared/step-corpus and step-corpus-2"
    body = (f"All {len(files)} files of {scope} at `--relative {args.relative}`, each "
            f"configuration one whole `bubblemesh mesh --files-from LIST --manifest` process "
            f"(best of {args.repeat}), outputs byte-identical across configurations (checked). "
            "Isolation overhead: the wall time over the in-process run with as many jobs. "
            "Peak per file: from the manifest (a file's own where files ran alone or isolated, "
            "the process's with two in-process jobs).\n\n" + "\n".join(table) + "\n")
    if args.quick:
        print(body)
    else:
        benchdoc.write(ROOT / "docs/benchmarks/batch.md", "Batch throughput",
                       "scripts/bench_batch.py", body)
        print("wrote docs/benchmarks/batch.md")


if __name__ == "__main__":
    main()
