#!/usr/bin/env python3
"""Output sizes per format on real files: every file of ../shared/step-corpus and
step-corpus-2 (or the directories given) meshed at --relative 1e-3 into GLB (with and without
normals, plain and `--compress meshopt`, and the compressed one gzipped as a web server would
send it), binary STL, PLY, 3MF and OBJ; the bytes of each, per file and in all, with the ratio
to the GLB.

    python3 scripts/format_sizes.py [--bin target/release/bubblemesh] [DIR...]

Writes docs/benchmarks/formats.md (sizes are deterministic: a rerun on the same build and
files writes the same table).
"""

import argparse
import gzip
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
    ("GLB meshopt", "glb", ["--compress", "meshopt"]),
    ("GLB meshopt, no normals", "glb", ["--compress", "meshopt", "--normals", "none"]),
    # The meshopt GLB again, gzipped at level 9 (its bitstream is made to compress further).
    ("GLB meshopt + gzip", "glb", ["--compress", "meshopt", "gzip"]),
    ("STL", "stl", []),
    ("PLY", "ply", []),
    ("3MF", "3mf", []),
    ("OBJ", "obj", []),
]


def glb_instancing(binary, step, tmp):
    """(placed bodies, products, triangles drawn, triangles stored) of the default GLB: each
    product's mesh is stored once and drawn by every occurrence."""
    import json
    import struct
    out = tmp / f"{step.stem}.inst.glb"
    done = subprocess.run([binary, "mesh", str(step), "-o", str(out), "-q", "--relative", "1e-3"],
                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    if done.returncode not in (0, 3) or not out.exists():
        return None
    data = out.read_bytes()
    out.unlink()
    length = struct.unpack("<I", data[12:16])[0]
    doc = json.loads(data[20:20 + length])

    def triangles(m):
        return sum(doc["accessors"][p["indices"]]["count"] // 3
                   for p in doc["meshes"][m]["primitives"] if p.get("mode", 4) == 4)

    drawn, placed = 0, 0
    stack = list(doc["scenes"][doc.get("scene", 0)]["nodes"])
    while stack:
        node = doc["nodes"][stack.pop()]
        if "mesh" in node:
            placed += 1
            drawn += triangles(node["mesh"])
        stack.extend(node.get("children", []))
    stored = sum(triangles(m) for m in range(len(doc.get("meshes", []))))
    return placed, len(doc.get("meshes", [])), drawn, stored


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--bin", default=str(ROOT / "target/release/bubblemesh"))
    ap.add_argument("dirs", nargs="*", default=[str(ROOT.parent / "shared" / d)
                                                for d in ("step-corpus", "step-corpus-2")])
    args = ap.parse_args()
    files = sorted(p for d in args.dirs for p in Path(d).glob("*.st*p"))
    if not files:
        sys.exit("no STEP files")
    rows = []
    assemblies = []
    with tempfile.TemporaryDirectory(prefix="bubblemesh-sizes-") as tmp:
        for f in files:
            instancing = glb_instancing(args.bin, f, Path(tmp))
            if instancing and instancing[0] > instancing[1]:
                assemblies.append((f.stem, *instancing))
            sizes = []
            for label, ext, extra in FORMATS:
                out = Path(tmp) / f"{f.stem}.{ext}"
                options = [e for e in extra if e != "gzip"]
                done = subprocess.run([args.bin, "mesh", str(f), "-o", str(out), "-q",
                                       "--relative", "1e-3", *options],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
                if done.returncode not in (0, 3) or not out.exists():
                    sizes = None
                    break
                if "gzip" in extra:
                    sizes.append(len(gzip.compress(out.read_bytes(), 9, mtime=0)))
                else:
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
    shown = [os.path.relpath(d, ROOT) for d in args.dirs]
    body = (f"KiB per file, {len(rows)} files of {', '.join(shown)} at `--relative 1e-3`. "
            "GLB: float positions and exact normals split along face boundaries (a vertex set "
            "per face); without normals one shared vertex set per body. GLB meshopt: "
            "`--compress meshopt`, positions on a 16-bit grid per mesh (where its step keeps "
            "every face within its tolerance), normals in 8 bits, every view compressed "
            "(EXT_meshopt_compression). STL: 50 bytes a "
            "triangle, no sharing. PLY: shared vertices per body, a face and body id per "
            "triangle. 3MF: XML text, deflated. OBJ: text, shared vertices per body.\n\n"
            + "\n".join(table) + "\n")
    if assemblies:
        body += ("\n## Instancing\n\nFiles whose bodies repeat a product: the default GLB stores each "
                 "product's mesh once and every occurrence's node draws it.\n\n"
                 "| file | placed bodies | products | triangles drawn | triangles stored | "
                 "drawn / stored |\n|---|---|---|---|---|---|\n")
        for name, placed, products, drawn, stored in assemblies:
            body += (f"| {name} | {placed} | {products} | {drawn:,} | {stored:,} | "
                     f"{drawn / stored:.2f} |\n")
    benchdoc.write(ROOT / "docs/benchmarks/formats.md", "Output sizes per format",
                   "scripts/format_sizes.py", body)
    print("wrote docs/benchmarks/formats.md")


if __name__ == "__main__":
    main()
