#!/usr/bin/env python3
"""Output sizes per format on real files: every file of ../shared/step-corpus-2 (or the
directories given) meshed at --relative 1e-3 into GLB (with and without normals), binary
STL, PLY, 3MF and OBJ; the bytes of each, per file and in all, with the ratio to the GLB.

    python3 scripts/format_sizes.py [--bin target/release/bubblemesh] [DIR...]

Writes docs/benchmarks/formats.md (sizes are deterministic: a rerun on the same build and
files writes the same table).
"""

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import benchdoc  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
FORMATS = [
    ("GLB", "glb", []),
    ("GLB, no normals", "glb", ["--normals", "none"]),
    ("STL", "stl", []),
    ("PLY", "ply", []),
    ("3MF", "3mf", []),
    ("OBJ", "obj", []),
]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=str(ROOT / "target/release/bubblemesh"))
    ap.add_argument("dirs", nargs="*", default=[str(ROOT.parent / "shared/step-corpus-2")])
    args = ap.parse_args()
    files = sorted(p for d in args.dirs for p in Path(d).glob("*.st*p"))
    if not files:
        sys.exit("no STEP files")
    rows = []
    with tempfile.TemporaryDirectory(prefix="bubblemesh-sizes-") as tmp:
        for f in files:
            sizes = []
            for label, ext, extra in FORMATS:
                out = Path(tmp) / f"{f.stem}.{ext}"
                done = subprocess.run([args.bin, "mesh", str(f), "-o", str(out), "-q",
                                       "--relative", "1e-3", *extra],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                if done.returncode not in (0, 3) or not out.exists():
                    sizes = None
                    break
                sizes.append(out.stat().st_size)
                out.unlink()
            if sizes:
                rows.append((f.stem, sizes))
            print(f.stem, sizes, flush=True)
    head = "| file | " + " | ".join(label for label, _, _ in FORMATS) + " |"
    table = [head, "|---" * (len(FORMATS) + 1) + "|"]
    kib = lambda b: f"{b / 1024:,.1f}"
    for name, sizes in rows:
        table.append(f"| {name} | " + " | ".join(kib(s) for s in sizes) + " |")
    totals = [sum(s[k] for _, s in rows) for k in range(len(FORMATS))]
    table.append("| **all** | " + " | ".join(f"**{kib(t)}**" for t in totals) + " |")
    table.append("| ratio to GLB | " + " | ".join(f"{t / totals[0]:.2f}" for t in totals) + " |")
    body = (f"KiB per file, {len(rows)} files of {', '.join(args.dirs)} at `--relative 1e-3`. "
            "GLB: float positions and exact normals split along face boundaries (a vertex set "
            "per face); without normals one shared vertex set per body. STL: 50 bytes a "
            "triangle, no sharing. PLY: shared vertices per body, a face and body id per "
            "triangle. 3MF: XML text, deflated. OBJ: text, shared vertices per body.\n\n"
            + "\n".join(table) + "\n")
    benchdoc.write(ROOT / "docs/benchmarks/formats.md", "Output sizes per format",
                   "scripts/format_sizes.py", body)
    print("wrote docs/benchmarks/formats.md")


if __name__ == "__main__":
    main()
