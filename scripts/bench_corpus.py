#!/usr/bin/env python3
"""Meshing time on a whole corpus against OpenCASCADE's BRepMesh (issue 18's per-file target):
for every STEP file of a directory (default ../shared/step-corpus-2), at E = 1e-3 of the
file's bounding-box diagonal as OpenCASCADE measures it,

- bubblemesh (the release CLI, all cores) `mesh FILE -t E`: its meshing stages (the report's
  metric + edges + faces seconds) and its whole process (read, mesh, write GLB), wall time;
- BRepMesh_IncrementalMesh(shape, E, relative off, angular 0.5 rad, parallel) on the shape
  read at E / 100 (crosscheck.read_reference): the call alone, in this process.

Each figure is the best of `--repeat` runs (BRepMesh's shape is cleaned of its triangulation
between runs). The meshes are not verified here: at their nominal settings both meet E on
these files within a few percent (scripts/bench.py verifies and tightens; this one measures
the time of the setting a user types). Prints per file the ratios, then the total, the median
and the share of files at or below BRepMesh's time.

    .venv/bin/python scripts/bench_corpus.py [--bin target/release/bubblemesh]
        [--corpus ../shared/step-corpus-2] [--repeat 3] [--markdown docs/benchmarks/corpus.md]
"""
import argparse
import json
import pathlib
import statistics
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import benchdoc  # noqa: E402
import crosscheck  # noqa: E402

from OCP.BRepMesh import BRepMesh_IncrementalMesh  # noqa: E402
from OCP.BRepTools import BRepTools  # noqa: E402

RELATIVE = 1e-3


def occ_time(step, repeat):
    """(E, best BRepMesh parallel call seconds, triangles) for the file."""
    loose = crosscheck.read_step(step)
    tolerance = RELATIVE * crosscheck.diagonal(loose)
    shape = crosscheck.read_reference(step, tolerance, loose)
    best = None
    for _ in range(repeat):
        BRepTools.Clean_s(shape)
        start = time.perf_counter()
        BRepMesh_IncrementalMesh(shape, tolerance, False, 0.5, True)
        took = time.perf_counter() - start
        best = took if best is None else min(best, took)
    _, t, _ = crosscheck.occ_triangles(shape)
    return tolerance, best, len(t)


def bubblemesh_time(binary, step, tolerance, repeat, tmp):
    """(best meshing-stage seconds, best process seconds, triangles, status) at -t E."""
    out, report = tmp / "out.glb", tmp / "report.json"
    best_mesh = best_process = None
    row = None
    for _ in range(repeat):
        start = time.perf_counter()
        run = subprocess.run([binary, "mesh", str(step), "-o", str(out), "-t", repr(tolerance),
                              "--report", str(report), "-q", "--allow-degraded"],
                             capture_output=True, text=True)
        took = time.perf_counter() - start
        if not report.exists():
            return None, None, None, f"failed: {run.stderr.strip()[:80]}"
        row = json.loads(report.read_text())[0]
        report.unlink()
        s = row.get("seconds") or {}
        mesh = s.get("metric", 0.0) + s.get("edges", 0.0) + s.get("faces", 0.0)
        best_mesh = mesh if best_mesh is None else min(best_mesh, mesh)
        best_process = took if best_process is None else min(best_process, took)
    return best_mesh, best_process, row.get("triangles"), row.get("status")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", default=str(ROOT / "target/release/bubblemesh"))
    ap.add_argument("--corpus", default=str(ROOT.parent / "shared/step-corpus-2"))
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--markdown")
    args = ap.parse_args(argv)
    files = sorted(p for p in pathlib.Path(args.corpus).iterdir()
                   if p.suffix.lower() in (".step", ".stp"))
    if not files:
        raise SystemExit(f"{args.corpus}: no STEP files")
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        for step in files:
            tolerance, occ_s, occ_tri = occ_time(step, args.repeat)
            mesh_s, process_s, tri, status = bubblemesh_time(args.bin, step, tolerance,
                                                             args.repeat, tmp)
            rows.append(dict(file=step.stem, tolerance=tolerance, occ_s=occ_s, occ_tri=occ_tri,
                             mesh_s=mesh_s, process_s=process_s, tri=tri, status=status))
            r = rows[-1]
            if mesh_s is None:
                print(f"{step.stem:32s} {status}", flush=True)
            else:
                print(f"{step.stem:32s} E {tolerance:.4g}  mesh {mesh_s:.3f} s  process "
                      f"{process_s:.3f} s  BRepMesh {occ_s:.3f} s  ratio {mesh_s / occ_s:.2f}  "
                      f"tri {tri} / {occ_tri}  {status}", flush=True)
    body = table(rows)
    print(body)
    if args.markdown:
        benchdoc.write(args.markdown, "Meshing time on a corpus against BRepMesh",
                       "scripts/bench_corpus.py --markdown " + args.markdown, body)


def table(rows):
    done = [r for r in rows if r["mesh_s"] is not None and r["occ_s"]]
    lines = ["| file | E mm | bubblemesh tri | BRepMesh tri | bubblemesh mesh s | "
             "bubblemesh process s | BRepMesh parallel s | mesh / BRepMesh | "
             "process / BRepMesh | status |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        if r["mesh_s"] is None:
            lines.append(f"| {r['file']} | {r['tolerance']:.4g} | - | {r['occ_tri']} | - | - | "
                         f"{r['occ_s']:.4f} | - | - | {r['status']} |")
            continue
        lines.append(f"| {r['file']} | {r['tolerance']:.4g} | {r['tri']} | {r['occ_tri']} | "
                     f"{r['mesh_s']:.4f} | {r['process_s']:.3f} | {r['occ_s']:.4f} | "
                     f"{r['mesh_s'] / r['occ_s']:.2f} | {r['process_s'] / r['occ_s']:.2f} | "
                     f"{r['status']} |")
    ratios = [r["mesh_s"] / r["occ_s"] for r in done]
    process = [r["process_s"] / r["occ_s"] for r in done]
    mesh, occ = sum(r["mesh_s"] for r in done), sum(r["occ_s"] for r in done)
    proc = sum(r["process_s"] for r in done)
    lines += ["", "| files | bubblemesh mesh s | bubblemesh process s | BRepMesh s | "
              "total mesh ratio | median per file | files at or below 1 | "
              "total process ratio | files with process at or below 1.5 |",
              "|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
              f"| {len(done)} | {mesh:.2f} | {proc:.2f} | {occ:.2f} | {mesh / occ:.2f} | "
              f"{statistics.median(ratios):.2f} | "
              f"{sum(x <= 1.0 for x in ratios)} ({100 * sum(x <= 1.0 for x in ratios) / len(done):.0f}%) | "
              f"{proc / occ:.2f} | {sum(x <= 1.5 for x in process)} |"]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
