#!/usr/bin/env python3
"""Benchmark against peers at the same verified tolerance (issue 8): on a fixed list of
fixtures and corpus files, at one absolute tolerance E per file (1e-3 of the bounding-box
diagonal as OpenCASCADE measures it; 0.01 mm on the fixtures), runs

- bubblemesh (the release CLI, all cores),
- OpenCASCADE BRepMesh_IncrementalMesh (OCP), serial and parallel,
- gmsh 4.15 (OpenCASCADE import, Frontal-Delaunay, sizes from curvature, all cores),
- truck-meshalgo 0.4 (benches/truck_peer: truck-stepio 0.3 reads, robust_triangulation meshes),

each in a process of its own (scripts/bench_peer.py for the Python peers), and verifies every
mesh with scripts/crosscheck.py: the largest distance from dense samples of the triangles to
the exact trimmed faces. A mesh *meets E* when that is at most 1.05 E (crosscheck's rule).

Equal verified tolerance: every mesher starts from its own setting for E (bubblemesh -t E,
BRepMesh deflection E, truck tolerance E; gmsh has no chord setting, so it starts from the
elements per 2 pi that put a chord error of E on the model's largest curvature radius), then
the setting is tightened while the mesh misses E, or loosened once if it meets E with room,
by the ratio of E to the verified maximum (at most `--tries` runs). The coarsest mesh that
meets E is compared; a mesher that never meets E is reported as missing, with its figure, and
left out of the ratios. Times are the best of `--repeat` runs at the chosen setting.

Printed per file and in total: triangles, verified max deviation (in E), watertightness,
meshing time, whole-process time, peak RSS, and the ratios bubblemesh / peer.

    .venv/bin/python scripts/bench.py [--bin target/release/bubblemesh]
        [--truck benches/truck_peer/target/release/truck-peer] [--corpus ../shared/step-corpus]
        [--files NAME ...] [--quick] [--repeat 3] [--json OUT.json] [--markdown OUT.md]
        [--flat] [--corpus2 ../shared/step-corpus-2]

`--flat` runs FLAT instead: the other models issue 19 names whose faces are planes, cylinders
and cones (the cross-check list's flat fixtures and three second-corpus files).
"""
import argparse
import json
import math
import os
import pathlib
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
import benchdoc  # noqa: E402
import crosscheck  # noqa: E402

from OCP.BRepAdaptor import BRepAdaptor_Surface  # noqa: E402
from OCP.GeomAbs import (GeomAbs_Cone, GeomAbs_Cylinder, GeomAbs_Plane, GeomAbs_Sphere,  # noqa: E402
                         GeomAbs_Torus)

# (name, where): fixtures at 0.01 mm, corpus files at 1e-3 of their diagonal. A spread of
# doubly curved models (tori, spheres, fillets, free-form B-spline faces) and of models made
# of planes, cylinders and cones only, each small enough for the whole list to run in minutes.
FILES = [
    ("torus", "fixture"), ("sphere", "fixture"), ("fillet_box", "fixture"), ("lofted", "fixture"),
    ("cone", "fixture"), ("holed_plate", "fixture"),
    ("torus_freecad", "corpus"), ("sphere_fusion", "corpus"), ("cubefillet_occ", "corpus"),
    ("abc0035_onshape", "corpus"), ("periodic_fusion", "corpus"),
    ("cone_fusion", "corpus"), ("roundcube_freecad", "corpus"), ("pump_proe2004", "corpus"),
    ("angled_clamp_inv10", "corpus"),
]
QUICK = ["torus", "holed_plate"]
# `--flat`: issue 19's other models made of planes, cylinders and cones (the cross-check list's
# flat fixtures, and second-corpus files at 1e-3 of their diagonal; s1_alibre is left out:
# OpenCASCADE leaves its occurrences unplaced, so the placed mesh cannot be verified on it).
FLAT = [
    ("holed_plate_inch", "fixture"), ("sliver_step", "fixture"), ("assembly", "fixture"),
    ("open_shell", "fixture"), ("swept_closed_profiles", "fixture"), ("cone_sectors", "fixture"),
    ("shifted_lines_cube", "fixture"),
    ("material_onshape", "corpus2"), ("boundarycolors_3dx", "corpus2"),
    ("manybodies_fusion", "corpus2"),
]
FIXTURE_TOLERANCE = 0.01
RELATIVE = 1e-3
# crosscheck.py's rules: a mesh meets E when mesh -> exact <= 1.05 E, and it covers the model
# when exact -> mesh <= 2 E (else surface is missing: truck-stepio drops faces).
ACCEPT = 1.05
COVER = 2.0


def meets(r):
    return r.get("max_e", math.inf) <= ACCEPT and r.get("back_e", math.inf) <= COVER
TIMEOUT = 120.0
# A mesh this many E off has surface missing or misplaced (truck-stepio drops faces): a finer
# setting cannot mend it, so the search stops and the mesher is reported as missing E.
GIVE_UP = 4.0


# Runs a command and reports its own wall time and peak RSS. A child forked from this process
# (hundreds of MB of OpenCASCADE and samples) would count this process's pages before its exec
# in its ru_maxrss; spawned from this small launcher, the floor is the launcher's few MB.
LAUNCHER = """
import os, sys, time
start = time.perf_counter()
pid = os.posix_spawnp(sys.argv[2], sys.argv[2:], os.environ)
_, status, usage = os.wait4(pid, 0)
with open(sys.argv[1], "w") as f:
    f.write("%d %r %d" % (os.waitstatus_to_exitcode(status), time.perf_counter() - start, usage.ru_maxrss))
"""


def run_wait4(cmd, timeout=TIMEOUT):
    """Runs cmd; returns its wall time, its own peak RSS and its output, or status
    "error"/"timeout"."""
    with tempfile.TemporaryDirectory() as d:
        stat = pathlib.Path(d) / "stat"
        # A session of its own, so that a timeout kills the mesher too, not just the launcher
        # (an orphaned peer would go on loading the machine under the next measurements).
        proc = subprocess.Popen([sys.executable, "-S", "-c", LAUNCHER, str(stat), *map(str, cmd)],
                                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                                start_new_session=True)
        try:
            out_text, err_text = proc.communicate(timeout=timeout)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.communicate()
            return {"status": "timeout", "error": f"timed out after {timeout:.0f} s"}
        code, wall, rss = stat.read_text().split()
    code = int(code)
    result = {"wall_s": float(wall), "rss": int(rss) * 1024, "code": code}
    if code != 0:
        result["status"] = "error"
        lines = err_text.strip().splitlines() or [f"exit status {code}"]
        # A Rust panic's message is the line after "panicked at", not the backtrace note.
        panic = [i for i, line in enumerate(lines) if "panicked at" in line]
        line = "panicked: " + " ".join(lines[panic[0]:panic[0] + 2]) if panic else lines[-1]
        result["error"] = line[:200]
    else:
        result["status"] = "ok"
        result["stdout"] = out_text
    return result


class Mesher:
    """A mesher whose setting is a chord tolerance (mm), started at E."""
    name = ""

    def start(self, ctx):
        return ctx.tolerance

    def run_peer(self, cmd, timeout=TIMEOUT):
        """Runs a peer that prints its figures as a JSON line last."""
        r = run_wait4(cmd, timeout)
        if r["status"] == "ok":
            r.update(json.loads(r["stdout"].strip().splitlines()[-1]))
        return r


class Bubblemesh(Mesher):
    name = "bubblemesh"

    def __init__(self, binary):
        self.binary = binary

    def run(self, ctx, setting, out):
        report = out.with_suffix(".json")
        r = run_wait4([self.binary, "mesh", str(ctx.step), "-o", str(out), "-t", repr(setting),
                       "--normals", "none", "-q", "--report", str(report),
                       # A degraded mesh is still measured (its exit code would be 3).
                       "--allow-degraded"])
        if r["status"] != "ok":
            return r
        f = json.loads(report.read_text())[0]
        s = f["seconds"]
        r["mesh_s"] = s["metric"] + s["edges"] + s["faces"]
        r["read_s"] = s["read"]
        r["triangles"] = f["triangles"]
        # On a plane (orthonormal parameters, an isotropic metric) the metric angle is the
        # angle in 3D.
        planar = [face["min_angle_metric_deg"] for face in f["face_reports"]
                  if face["surface"] == "plane" and face["triangles"]]
        r["planar_min_angle"] = min(planar) if planar else None
        return r


class Occ(Mesher):
    def __init__(self, mode):
        self.mode = mode
        self.name = f"occ_{mode}"

    def run(self, ctx, setting, out):
        return self.run_peer([sys.executable, str(HERE / "bench_peer.py"), "occ", str(ctx.step),
                              repr(setting), self.mode, str(out)])


class Gmsh(Mesher):
    """Its setting is elements per 2 pi (Mesh.MeshSizeFromCurvature)."""
    name = "gmsh"

    def start(self, ctx):
        # A chord of a circle of radius R split into N per 2 pi strays (2 pi R / N)^2 / (8 R).
        r = max(ctx.largest_radius, ctx.tolerance)
        return max(6.0, math.ceil(2.0 * math.pi * math.sqrt(r / (8.0 * ctx.tolerance))))

    def run(self, ctx, setting, out):
        return self.run_peer([sys.executable, str(HERE / "bench_peer.py"), "gmsh", str(ctx.step),
                              repr(setting), repr(ctx.diagonal / 4.0), str(os.cpu_count() or 1),
                              str(out)])

    def setting(self, ctx, scale):
        # Chord error falls as 1 / N^2: N = N0 / sqrt(scale).
        return max(6.0, math.ceil(self.start(ctx) / math.sqrt(scale)))


class Truck(Mesher):
    name = "truck"

    def __init__(self, binary):
        self.binary = binary

    def run(self, ctx, setting, out):
        # truck-meshalgo can hang (unclamped B-splines evaluate to NaN): a shorter limit.
        return self.run_peer([self.binary, str(ctx.step), repr(setting), str(out)], timeout=60.0)


class Context:
    """A benchmark file: its exact B-rep (crosscheck's reference), E, size, surface kinds."""

    def __init__(self, name, step, tolerance, samples, seed):
        self.name, self.step = name, step
        loose = crosscheck.read_step(step)
        self.diagonal = crosscheck.diagonal(loose)
        self.tolerance = tolerance if tolerance else RELATIVE * self.diagonal
        self.shape = crosscheck.read_reference(step, self.tolerance, loose)
        self.ref = crosscheck.Reference(self.shape, self.tolerance, samples, seed)
        self.kinds, self.largest_radius = surface_kinds(self.shape, self.diagonal)
        self.doubly_curved = bool(self.kinds - {"plane", "cylinder", "cone"})
        self.elliptic = ELLIPTIC.get(name)

    def verify(self, out):
        p, t, body = crosscheck.read_mesh(out)
        if len(t) == 0:
            return {"max_e": math.inf, "watertight": False, "failures": ["no triangles"]}
        fig = crosscheck.evaluate(self.ref, p, t, body)
        extra = {}
        if self.elliptic:
            inside, _ = self.elliptic
            extra["elliptic_triangles"] = int(np.count_nonzero(inside(p[t].mean(axis=1))))
        return {**extra,"max_e": fig["mesh_to_exact"]["max"] / self.tolerance,
                "back_e": fig["exact_to_mesh"]["max"] / self.tolerance,
                # As crosscheck.py judges it: free edges only where the B-rep has them.
                "watertight": not any(f.startswith("not watertight") for f in fig["failures"]),
                "failures": fig["failures"]}


def minimum_triangles(integral_sqrt_k, tolerance):
    """Fewest triangles of chord error E on a surface of positive curvature: a triangle
    inscribed with circumradius r strays r^2 / (2 R) at its circumcentre (R the normal
    curvature radius, the same in every direction once the triangle is equilateral in the
    metric), so it covers at most (3 sqrt 3 / 4) 2 R E; triangles per area are then
    1 / (2.598 R E) = 0.385 sqrt(K) / E, and vertices half as many (six triangles meet at a
    vertex, three vertices make a triangle)."""
    return 0.385 * integral_sqrt_k / tolerance


def _torus_elliptic_integral(major, minor, n=20000):
    # sqrt(K) dA = sqrt(r cos v (R + r cos v)) du dv on the outer half, cos v > 0.
    v = (np.arange(n) + 0.5) / n * math.pi - math.pi / 2
    return 2 * math.pi * float(np.sum(np.sqrt(minor * np.cos(v) * (major + minor * np.cos(v))))) * math.pi / n


# The fixtures whose curvature is known in closed form (scripts/make_fixtures.py): a triangle
# counts as elliptic by its centroid; the integral of sqrt(K) over the elliptic region.
ELLIPTIC = {
    "sphere": (lambda c: np.ones(len(c), bool), 4 * math.pi * 12.0),
    "torus": (lambda c: np.hypot(c[:, 0], c[:, 1]) > 20.0, _torus_elliptic_integral(20.0, 5.0)),
}


def surface_kinds(shape, diag):
    """Surface kinds of the faces, and the largest curvature radius among curved analytic
    faces (the diagonal where there is a free-form face, whose radius is unknown here)."""
    names = {GeomAbs_Plane: "plane", GeomAbs_Cylinder: "cylinder", GeomAbs_Cone: "cone",
             GeomAbs_Sphere: "sphere", GeomAbs_Torus: "torus"}
    kinds, radius = set(), 0.0
    for f in crosscheck.faces_of(shape):
        s = BRepAdaptor_Surface(f)
        kind = names.get(s.GetType(), "free-form")
        kinds.add(kind)
        if kind == "cylinder":
            radius = max(radius, s.Cylinder().Radius())
        elif kind == "sphere":
            radius = max(radius, s.Sphere().Radius())
        elif kind == "torus":
            radius = max(radius, s.Torus().MajorRadius() + s.Torus().MinorRadius())
        elif kind == "cone":
            radius = max(radius, diag / 4.0)
        elif kind == "free-form":
            radius = max(radius, diag / 2.0)
    return kinds, radius


def bench_peer(ctx, mesher, tmp, tries, repeat):
    """The coarsest verified mesh of one mesher on one file (see the module's doc). The search
    runs on a scale s of the mesher's setting for E (the chord error is about proportional to
    s): each run aims at 0.95 E from the last figure (a step of at most 4x either way), inside
    the bracket of the largest s that met E and the smallest that missed; it stops once a mesh
    meets E within 15%, or when a mesh is more than GIVE_UP E off."""
    setting_of = getattr(mesher, "setting", lambda ctx, s: mesher.start(ctx) * s)
    suffix = ".glb" if mesher.name == "bubblemesh" else ".obj"
    runs, best = [], None
    met, missed, scale = 0.0, math.inf, 1.0
    for k in range(tries):
        setting = setting_of(ctx, scale)
        out = tmp / f"{ctx.name}.{mesher.name}.{k}{suffix}"
        r = mesher.run(ctx, setting, out)
        r["setting"], r["scale"] = setting, scale
        runs.append(r)
        if r["status"] != "ok":
            break
        r.update(ctx.verify(out))
        r.pop("stdout", None)
        ratio = r["max_e"]
        if not math.isfinite(ratio) or ratio <= 0.0 or ratio > GIVE_UP:
            break  # far off: wrong geometry, not too coarse a setting
        if meets(r):
            met = max(met, scale)
            if best is None or r["triangles"] < best["triangles"]:
                best = r
            if ratio >= 0.85:
                break
        elif r["back_e"] > COVER and ratio <= ACCEPT:
            break  # surface missing: no setting mends that
        else:
            missed = min(missed, scale)
        scale = scale * min(4.0, max(0.25, 0.95 / ratio))
        if not met < scale < missed:
            scale = math.sqrt(met * missed) if met > 0 and math.isfinite(missed) else scale
        if met > 0 and missed < 1.1 * met:
            break
    result = {"runs": runs, "nominal": runs[0]}
    if best is not None:
        # Best-of-N timing at the chosen setting (the search's run counts as the first).
        for i in range(repeat - 1):
            again = mesher.run(ctx, best["setting"], tmp / f"{ctx.name}.{mesher.name}.time{i}{suffix}")
            if again["status"] == "ok":
                for key in ("mesh_s", "wall_s"):
                    best[key] = min(best[key], again[key])
                best["rss"] = max(best["rss"], again["rss"])
        result["best"] = best
    return result


def fmt_ratio(a, b):
    return f"{a / b:.2f}" if a is not None and b else "-"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bin", default=str(ROOT / "target/release/bubblemesh"))
    ap.add_argument("--truck", default=str(ROOT / "benches/truck_peer/target/release/truck-peer"))
    ap.add_argument("--corpus", default=str(ROOT.parent / "shared/step-corpus"))
    ap.add_argument("--corpus2", default=str(ROOT.parent / "shared/step-corpus-2"))
    ap.add_argument("--flat", action="store_true", help="issue 19's flat models instead (FLAT)")
    ap.add_argument("--files", nargs="*")
    ap.add_argument("--quick", action="store_true", help=f"only {', '.join(QUICK)}")
    ap.add_argument("--peers", nargs="*", default=["bubblemesh", "occ_serial", "occ_parallel", "gmsh", "truck"])
    ap.add_argument("--tries", type=int, default=5)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--samples", type=int, default=20000)
    ap.add_argument("--json")
    ap.add_argument("--markdown")
    ap.add_argument("--check", action="store_true",
                    help="exit 1 unless bubblemesh meets E on every file and every peer ran")
    ap.add_argument("--from-json", help="print the tables of an earlier --json run (no meshing)")
    args = ap.parse_args(argv)
    if args.from_json:
        results = json.loads(pathlib.Path(args.from_json).read_text())
        peers = list(results[0]["peers"]) if results else []
        table = markdown(results, peers)
        print(table)
        if args.markdown:
            benchdoc.write(args.markdown, "Meshers at the same verified tolerance",
                           "scripts/bench.py --from-json --markdown", table)
        return 0

    files = FLAT if args.flat else FILES
    if args.quick:
        files = [f for f in FILES if f[0] in QUICK]
    if args.files:
        files = [f for f in FILES + FLAT if f[0] in args.files]
    corpora = {"corpus": pathlib.Path(args.corpus), "corpus2": pathlib.Path(args.corpus2)}
    meshers = {"bubblemesh": Bubblemesh(args.bin), "occ_serial": Occ("serial"),
               "occ_parallel": Occ("parallel"), "gmsh": Gmsh(), "truck": Truck(args.truck)}
    meshers = [meshers[p] for p in args.peers]

    results = []
    with tempfile.TemporaryDirectory(prefix="bubblemesh-bench-") as tmp:
        tmp = pathlib.Path(tmp)
        for name, where in files:
            step = ROOT / "fixtures" / f"{name}.step" if where == "fixture" else corpora[where] / f"{name}.step"
            if not step.exists():
                print(f"{name}: {step} not found, skipped", file=sys.stderr)
                continue
            ctx = Context(name, step, FIXTURE_TOLERANCE if where == "fixture" else None,
                          args.samples, 1)
            row = {"file": name, "tolerance": ctx.tolerance, "doubly_curved": ctx.doubly_curved,
                   "kinds": sorted(ctx.kinds), "peers": {}}
            if ctx.elliptic:
                row["elliptic_minimum"] = minimum_triangles(ctx.elliptic[1], ctx.tolerance)
            for m in meshers:
                row["peers"][m.name] = bench_peer(ctx, m, tmp, args.tries, args.repeat)
                b = best_of(row, m.name)
                n = row["peers"][m.name]["nominal"]
                print(f"{name:20} {m.name:12} " + (
                    f"{b['triangles']:8d} tri  {b['max_e']:.3f} E  setting {b['setting']:.4g}  "
                    f"mesh {b['mesh_s']:.3f} s  process {b['wall_s']:.2f} s  {b['rss'] / 2**20:.0f} MiB"
                    if b else f"misses E: " + (f"{n.get('max_e', math.nan):.3f} E"
                                               if n["status"] == "ok" else n.get("error", n["status"]))),
                    file=sys.stderr, flush=True)
            results.append(row)

    table = markdown(results, [m.name for m in meshers])
    print(table)
    if args.markdown:
        benchdoc.write(args.markdown, "Meshers at the same verified tolerance"
                       + (": issue 19's flat models" if args.flat else ""),
                       "scripts/bench.py" + (" --flat" if args.flat else "") + " --markdown",
                       table)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(results, indent=1, default=str))
    if args.check:
        bad = [r["file"] for r in results if "bubblemesh" in r["peers"] and not best_of(r, "bubblemesh")]
        ran = [(r["file"], p) for r in results for p, v in r["peers"].items()
               if v["nominal"]["status"] not in ("ok",) and p != "truck"]
        if bad or ran:
            print(f"bubblemesh misses E on {bad}; peers that did not run: {ran}", file=sys.stderr)
            return 1
    return 0


def best_of(row, peer):
    b = row["peers"].get(peer, {}).get("best")
    return b if b and meets(b) else None


def markdown(results, peers):
    others = [p for p in peers if p != "bubblemesh"]
    lines = []
    head = "| file | E mm | kind | bubblemesh tri | " + " | ".join(f"{p} tri" for p in others) + \
           " | " + " | ".join(f"tri / {p}" for p in others) + " |"
    lines.append(head)
    lines.append("|" + "---|" * (3 + 1 + 2 * len(others)))
    for r in results:
        b = best_of(r, "bubblemesh")
        cells = [r["file"], f"{r['tolerance']:.4g}", "curved" if r["doubly_curved"] else "prismatic",
                 cell(r, "bubblemesh")]
        cells += [cell(r, p) for p in others]
        cells += [fmt_ratio(b and b["triangles"], (best_of(r, p) or {}).get("triangles")) for p in others]
        lines.append("| " + " | ".join(cells) + " |")
    angled = [r for r in results if any((best_of(r, p) or {}).get("planar_min_angle") is not None
                                        for p in peers)]
    if angled:
        lines.append("")
        lines.append("Smallest angle (degrees) of the triangles on planar faces, at the compared "
                     "setting (gmsh and truck: not measured):")
        lines.append("")
        lines.append("| file | " + " | ".join(f"{p} planar min angle" for p in peers) + " |")
        lines.append("|" + "---|" * (1 + len(peers)))
        for r in angled:
            cells = [r["file"]]
            for p in peers:
                a = (best_of(r, p) or {}).get("planar_min_angle")
                cells.append(f"{a:.2f}" if a is not None else "-")
            lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append("| file | " + " | ".join(f"{p} mesh s" for p in peers) + " | "
                 + " | ".join(f"time / {p}" for p in others) + " | "
                 + " | ".join(f"{p} MiB" for p in peers) + " |")
    lines.append("|" + "---|" * (1 + 2 * len(peers) + len(others)))
    for r in results:
        b = best_of(r, "bubblemesh")
        cells = [r["file"]]
        cells += [f"{best_of(r, p)['mesh_s']:.3f}" if best_of(r, p) else "-" for p in peers]
        cells += [fmt_ratio(b and b["mesh_s"], (best_of(r, p) or {}).get("mesh_s")) for p in others]
        cells += [f"{best_of(r, p)['rss'] / 2**20:.0f}" if best_of(r, p) else "-" for p in peers]
        lines.append("| " + " | ".join(cells) + " |")
    lines.append("")
    lines.append(totals(results, peers))
    rows = [r for r in results if r.get("elliptic_minimum")]
    if rows:
        lines.append("")
        lines.append("| file | region | theoretical minimum tri | " + " | ".join(f"{p} tri / min" for p in peers) + " |")
        lines.append("|" + "---|" * (3 + len(peers)))
        for r in rows:
            cells = [r["file"], "whole sphere" if r["file"] == "sphere" else "outer half (K > 0)",
                     f"{r['elliptic_minimum']:.0f}"]
            for p in peers:
                b = best_of(r, p)
                cells.append(f"{b['elliptic_triangles'] / r['elliptic_minimum']:.2f}" if b else "-")
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def cell(r, peer):
    v = r["peers"].get(peer)
    if v is None:
        return "-"
    b = best_of(r, peer)
    if b:
        closed = not any(f.startswith("not watertight") for f in b.get("failures", []))
        return f"{b['triangles']} ({b['max_e']:.2f} E{'' if closed else ', open'})"
    n = v["nominal"]
    if n["status"] != "ok":
        error = n.get("error", n["status"])
        return "failed: " + ("panicked" if "RUST_BACKTRACE" in error or "panicked" in error
                             else error[:50])
    if n["max_e"] <= ACCEPT:
        return f"surface missing (exact -> mesh {n['back_e']:.1f} E)"
    return f"misses E ({n['max_e']:.2f} E)"


def totals(results, peers):
    """Sums over the files where both bubblemesh and the peer met E, by kind."""
    out = ["| totals (files where both met E) | files | bubblemesh tri | peer tri | tri ratio | "
           "bubblemesh mesh s | peer mesh s | time ratio | bubblemesh process s | peer process s |",
           "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for peer in peers:
        if peer == "bubblemesh":
            continue
        for label, pick in (("curved", True), ("prismatic", False), ("all", None)):
            rows = [r for r in results if (pick is None or r["doubly_curved"] == pick)
                    and best_of(r, "bubblemesh") and best_of(r, peer)]
            if not rows:
                continue
            s = lambda who, key: sum(best_of(r, who)[key] for r in rows)  # noqa: E731
            out.append(f"| {peer}, {label} | {len(rows)} | {s('bubblemesh', 'triangles')} | "
                       f"{s(peer, 'triangles')} | {s('bubblemesh', 'triangles') / s(peer, 'triangles'):.2f} | "
                       f"{s('bubblemesh', 'mesh_s'):.2f} | {s(peer, 'mesh_s'):.2f} | "
                       f"{s('bubblemesh', 'mesh_s') / s(peer, 'mesh_s'):.2f} | "
                       f"{s('bubblemesh', 'wall_s'):.2f} | {s(peer, 'wall_s'):.2f} |")
    return "\n".join(out)


if __name__ == "__main__":
    sys.exit(main())
