#!/usr/bin/env python3
"""End to end against what a user runs instead (issue 34): STEP in, GLB out, at the same E.

For every STEP file of the corpora given (default ../shared/step-corpus-2 and -3):

- bubblemesh (the release CLI, all cores) `mesh FILE -o OUT.glb --relative 1e-3`: the whole
  process, wall time, as a user would run it; E is the tolerance its report states;
- trimesh's converter, PyPI `cascadio.step_to_glb(FILE, OUT.glb, tol_linear=E,
  tol_relative=False)` (OpenCASCADE's STEP reader, BRepMesh in parallel, its glTF writer):
  the call alone, timed inside one long-lived Python worker after `import cascadio`, so
  neither the interpreter's start nor the import is charged to it.

Each figure is the best of `--repeat` runs. Triangles are counted from both GLBs (their index
accessors). Prints a row per file, then the totals: bubblemesh / cascadio in total, the median
per file, and the files where bubblemesh is at or below cascadio.

    .venv/bin/python scripts/bench_e2e.py [--bin target/release/bubblemesh] [--repeat 3]
        [--corpus DIR ...] [--limit N] [--markdown docs/benchmarks/e2e.md]
"""
import argparse
import json
import pathlib
import statistics
import struct
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import benchdoc  # noqa: E402

RELATIVE = 1e-3

# The cascadio side runs in its own interpreter: it brings its own OpenCASCADE, which must not
# meet build123d's OCP in one process, and a crash in it must not end the benchmark.
WORKER = r"""
import os, sys, time
# OpenCASCADE writes its messages to the C stdout: answers go to a copy of the pipe, fd 1 to
# stderr, so that no message is taken for an answer.
answers = os.fdopen(os.dup(1), "w")
os.dup2(2, 1)
import cascadio
for line in sys.stdin:
    step, out, tol = line.rstrip("\n").split("\t")
    start = time.perf_counter()
    try:
        code = cascadio.step_to_glb(step, out, tol_linear=float(tol), tol_relative=False)
        took = time.perf_counter() - start
        print(f"{took!r}\t{code}", file=answers, flush=True)
    except Exception as e:  # reported as the file's failure, the worker goes on
        print(f"nan\t{type(e).__name__}: {e}", file=answers, flush=True)
"""


def glb_triangles(path):
    """Triangles a GLB shows: each scene node's mesh counted once per node that places it
    (instances count, as in the report), from the index accessors (standard library)."""
    data = pathlib.Path(path).read_bytes()
    if len(data) < 20 or data[:4] != b"glTF":
        return None
    length, kind = struct.unpack_from("<II", data, 12)
    if kind != 0x4E4F534A:  # JSON
        return None
    doc = json.loads(data[20:20 + length])
    accessors = doc.get("accessors", [])

    def mesh_triangles(mesh):
        count = 0
        for prim in mesh.get("primitives", []):
            if prim.get("mode", 4) != 4:
                continue
            key = prim["indices"] if "indices" in prim else prim["attributes"]["POSITION"]
            count += accessors[key]["count"] // 3
        return count

    meshes = [mesh_triangles(m) for m in doc.get("meshes", [])]
    nodes = doc.get("nodes", [])

    def under(index):
        node = nodes[index]
        copies = node.get("extensions", {}).get("EXT_mesh_gpu_instancing")
        copies = accessors[next(iter(copies["attributes"].values()))]["count"] if copies else 1
        own = meshes[node["mesh"]] * copies if "mesh" in node else 0
        return own + sum(under(child) for child in node.get("children", []))

    scenes = doc.get("scenes", [])
    roots = scenes[doc.get("scene", 0)].get("nodes", []) if scenes else range(len(nodes))
    return sum(under(i) for i in roots)


class Cascadio:
    """One Python process with cascadio imported, converting a file per request."""

    def __init__(self, python):
        self.python = python
        self.proc = subprocess.Popen([python, "-c", WORKER], stdin=subprocess.PIPE,
                                     stdout=subprocess.PIPE, text=True)

    def convert(self, step, out, tolerance):
        self.proc.stdin.write(f"{step}\t{out}\t{tolerance!r}\n")
        self.proc.stdin.flush()
        line = self.proc.stdout.readline()
        if not line:  # the worker died on this file: start another for the next
            self.proc.wait()
            self.__init__(self.python)
            return None, "cascadio's process ended"
        took, code = line.rstrip("\n").split("\t", 1)
        took = float(took)
        return (None if took != took else took), code

    def close(self):
        self.proc.stdin.close()
        self.proc.wait()


def bubblemesh_run(binary, step, repeat, tmp):
    """(best process seconds, E, triangles, status) for `mesh FILE --relative 1e-3`."""
    out, report = tmp / "bubblemesh.glb", tmp / "report.json"
    best, row = None, None
    for _ in range(repeat):
        start = time.perf_counter()
        run = subprocess.run([binary, "mesh", str(step), "-o", str(out), "--relative",
                              repr(RELATIVE), "--report", str(report), "-q",
                              "--allow-degraded"], capture_output=True, text=True)
        took = time.perf_counter() - start
        if not report.exists():
            return None, None, None, f"failed: {run.stderr.strip()[:80]}"
        row = json.loads(report.read_text())[0]
        report.unlink()
        best = took if best is None else min(best, took)
    return best, row["tolerance"], row.get("triangles"), row.get("status")


def cascadio_run(worker, step, tolerance, repeat, tmp):
    """(best call seconds, triangles, why it failed or None) of cascadio.step_to_glb at
    tol_linear = E."""
    out = tmp / "cascadio.glb"
    best = None
    for _ in range(repeat):
        out.unlink(missing_ok=True)
        took, code = worker.convert(step, out, tolerance)
        if took is None or code != "0" or not out.exists():
            return None, None, f"cascadio failed: {code}"
        best = took if best is None else min(best, took)
    return best, glb_triangles(out), None


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", default=str(ROOT / "target/release/bubblemesh"))
    ap.add_argument("--corpus", action="append",
                    help="a directory of STEP files (repeatable; default step-corpus-2 and -3)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--limit", type=int, help="the first N files only (a quick check)")
    ap.add_argument("--python", default=sys.executable,
                    help="the interpreter that has cascadio (default: this one)")
    ap.add_argument("--markdown")
    args = ap.parse_args(argv)
    corpora = args.corpus or [str(ROOT.parent / "shared/step-corpus-2"),
                              str(ROOT.parent / "shared/step-corpus-3")]
    files = [p for c in corpora if pathlib.Path(c).is_dir()
             for p in sorted(pathlib.Path(c).iterdir())
             if p.suffix.lower() in (".step", ".stp")]
    if args.limit:
        files = files[:args.limit]
    if not files:
        raise SystemExit(f"{', '.join(corpora)}: no STEP files")
    worker = Cascadio(args.python)
    rows = []
    try:
        with tempfile.TemporaryDirectory() as tmp:
            tmp = pathlib.Path(tmp)
            for step in files:
                bm_s, tolerance, tri, status = bubblemesh_run(args.bin, step, args.repeat, tmp)
                if bm_s is None:
                    rows.append(dict(file=step.stem, tolerance=None, bm_s=None, tri=None,
                                     cas_s=None, cas_tri=None, status=status))
                    print(f"{step.stem:32s} {status}", flush=True)
                    continue
                bm_tri = glb_triangles(tmp / "bubblemesh.glb")
                cas_s, cas_tri, failed = cascadio_run(worker, step, tolerance, args.repeat, tmp)
                rows.append(dict(file=step.stem, tolerance=tolerance, bm_s=bm_s,
                                 tri=bm_tri if bm_tri is not None else tri, cas_s=cas_s,
                                 cas_tri=cas_tri, status=failed or status))
                r = rows[-1]
                ratio = f"{bm_s / cas_s:.2f}" if cas_s else "-"
                print(f"{step.stem:32s} E {tolerance:.4g}  bubblemesh {bm_s:.3f} s  cascadio "
                      f"{cas_s if cas_s is None else round(cas_s, 3)} s  ratio {ratio}  "
                      f"tri {r['tri']} / {cas_tri}  {r['status']}", flush=True)
    finally:
        worker.close()
    body = table(rows)
    print(body)
    if args.markdown:
        benchdoc.write(args.markdown, "End to end against cascadio.step_to_glb",
                       "scripts/bench_e2e.py --markdown " + args.markdown, body)


def table(rows):
    lines = ["| file | E mm | bubblemesh tri | cascadio tri | bubblemesh process s | "
             "cascadio call s | bubblemesh / cascadio | status |",
             "|---|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        cells = [r["file"], "-" if r["tolerance"] is None else f"{r['tolerance']:.4g}",
                 "-" if r["tri"] is None else str(r["tri"]),
                 "-" if r["cas_tri"] is None else str(r["cas_tri"]),
                 "-" if r["bm_s"] is None else f"{r['bm_s']:.3f}",
                 "-" if r["cas_s"] is None else f"{r['cas_s']:.3f}",
                 f"{r['bm_s'] / r['cas_s']:.2f}" if r["bm_s"] and r["cas_s"] else "-",
                 r["status"]]
        lines.append("| " + " | ".join(cells) + " |")
    done = [r for r in rows if r["bm_s"] and r["cas_s"]]
    if not done:
        return "\n".join(lines) + "\n"
    ratios = [r["bm_s"] / r["cas_s"] for r in done]
    bm, cas = sum(r["bm_s"] for r in done), sum(r["cas_s"] for r in done)
    tri = sum(r["tri"] or 0 for r in done)
    cas_tri = sum(r["cas_tri"] or 0 for r in done)
    at_or_below = sum(x <= 1.0 for x in ratios)
    worst = sorted(done, key=lambda r: r["bm_s"] / r["cas_s"], reverse=True)[:5]
    lines += ["", "| files | bubblemesh s | cascadio s | total ratio | median per file | "
              "files at or below 1 | triangles ratio | worst |",
              "|---:|---:|---:|---:|---:|---:|---:|---|",
              f"| {len(done)} | {bm:.2f} | {cas:.2f} | {bm / cas:.2f} | "
              f"{statistics.median(ratios):.2f} | {at_or_below} "
              f"({100 * at_or_below / len(done):.0f}%) | "
              f"{tri / cas_tri if cas_tri else float('nan'):.2f} | "
              + ", ".join(f"{r['file']} {r['bm_s'] / r['cas_s']:.1f}x" for r in worst) + " |"]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    main()
