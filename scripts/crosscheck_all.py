#!/usr/bin/env python3
"""Meshes the project's STEP fixtures and a list of corpus files with bubblemesh, cross-checks
every mesh against the exact B-rep and against OpenCASCADE's BRepMesh at the same tolerance
(scripts/crosscheck.py), and with FreeCAD where freecadcmd is installed
(scripts/freecad_check.py); prints a Markdown table and exits with 1 if any bubblemesh mesh
fails a check. Run by .ci/run; `--markdown docs/benchmarks/crosscheck.md` writes its table there.

    .venv/bin/python scripts/crosscheck_all.py [--bubblemesh BIN] [--corpus DIR]
        [--corpus2 [DIR]] [--corpus3 [DIR]] [--compressed] [--json OUT.json] [--files NAME ...]

With --compressed, each file is also meshed with `--compress meshopt`, decoded by gltf-transform
and meshoptimizer's decoder (scripts/gltf/decode.mjs: an independent reader, which needs
`npm ci --prefix scripts/gltf`), and the decoded mesh must pass the same checks: quantization
keeps the tolerance, the watertightness and the faces.

Tolerances: 0.05 mm on the fixtures; on a corpus file 1e-3 of its bounding-box diagonal (as
OpenCASCADE measures it), given to both meshers as the same absolute tolerance. The exact
reference (and the shape BRepMesh meshes) is read at E / 100 (crosscheck.read_reference); its largest
edge tolerance is in the table, as a fraction of E.
"""
import argparse
import json
import os
import pathlib
import shutil
import subprocess
import sys
import tempfile
import time

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import crosscheck  # noqa: E402


ROOT = HERE.parent
FIXTURES = ["holed_plate", "holed_plate_inch", "sphere", "torus", "cone", "fillet_box", "lofted",
            "assembly", "open_shell", "sliver_step",
            # STEP text of issue 17's classes that OpenCASCADE also reads right (trims_prism and
            # cone_patches it does not: it drops a face or loses the pcurves of one; the
            # tests check those against their exact planes and cones instead).
            "swept_closed_profiles", "cone_sectors", "torus_patches", "closed_spline_edges",
            "beyond_bspline_edges", "shifted_lines_cube",
            # Failures scripts/stress_models.py found (see docs/validation.md, "Stress campaign").
            "sphere_pole_inside", "coinciding_chords", "pole_chords", "revolved_arc_poles",
            "hyperbola_edges", "whole_revolution", "revolved_arc_sheets", "pinched_loft",
            "seam_vertex_twins", "fillet_vertex_gaps", "pole_seam_fin", "pole_lunes_sphere"]
# A spread of CAD systems and surface kinds that fits CI's time (see docs/validation.md, "Cross-checks").
# Not key_alias: its pcurves stray up to 2 mm from their edges, so OpenCASCADE's faces (bounded
# by the pcurves) and the edges disagree; BRepMesh itself is 5 E off there.
CORPUS = ["cone_fusion", "sphere_fusion", "torus_freecad", "cubefillet_occ", "roundcube_freecad",
          "abc0035_onshape", "m6screw_build123d", "pump_proe2004", "featuretype_sw2013",
          "piattello_nx9", "screw_fusion", "fusee_rhino", "wing_fuselage_onshape"]
# Files whose bubblemesh mesh misses a check, and why (reported in the table, not gating CI).
# (screw_fusion was here at 1.41 E until the reference was read at E / 100
# (crosscheck.read_reference); at the file's own 0.01 mm, its pcurves stood 1.75 E off its edges.)
KNOWN = {
    # bubblemesh is ok and reports the gap (max_boundary_gap 0.55 mm): its mesh meets the
    # vertex, which the faces do not reach (OpenCASCADE's vertex tolerance there was 1.1 mm).
    "fillet_vertex_gaps": "edges ending 0.55 mm from their vertices (the file's gap)",
}
# The second corpus (issue 17), every file OpenCASCADE finds valid, with `--corpus2`; those
# bubblemesh still meshes degraded are known gaps there (docs/validation.md, "Unseen files").
KNOWN_CORPUS2 = {
    # bubblemesh is ok and reports the gap (max_boundary_gap 0.66 mm); its mesh follows the edge.
    "t106blade_ansa": "an edge 0.73 mm off its extrusion surface (the file's gap)",
    # Not bubblemesh's: OpenCASCADE places none of the 11 occurrences, whose links give the
    # assembly as rep_1 (bubblemesh places them and warns); the reference is the unplaced parts.
    "s1_alibre": "OpenCASCADE leaves its 11 occurrences unplaced (links written the other way round)",
}


# The third corpus (issue 33), with `--corpus3`: the files OpenCASCADE finds valid.
KNOWN_CORPUS3 = {
    # Not bubblemesh's: two solids of 4 faces each in shape representations that no product
    # places; bubblemesh meshes them at the origin and warns, OpenCASCADE transfers neither
    # (12 faces; tests/corpus.rs lists the count). Measured 2026-12-24: each of the 12 faces
    # both read is within 1.05 E; the 8 others are far from every face of the reference.
    "f1_catia4_debis": "two solids no product places (OpenCASCADE transfers neither)",
    # Not bubblemesh's: face #1095 of head_back, a quarter of a sphere of 60 mm between two
    # meridians (a pole segment at each end), less a half disc: its loop runs up the meridian
    # at u = 0 with the face on its left, toward u = -pi/2, and bubblemesh meshes that quarter.
    # OpenCASCADE takes the other three quarters (34,450 mm^2 against 11,310 less the disc):
    # its head_back solid, a shell 1 mm thick like head_front (22,313 mm^3 there), holds
    # 881,147 mm^3 and overlaps head_front; bubblemesh's holds 23,633. The mesh is 1 mm (1.75
    # E) off the reference on that quarter, where the reference has only the inner wall, and
    # 2.6e4 mm^2 short of its area. Measured 2026-12-24.
    "s1_inventor4": "OpenCASCADE meshes a sphere face's complement (its solid 37 times its volume)",
}


def corpus2_files(folder):
    """The files of a shared corpus whose B-rep OpenCASCADE finds valid (its MANIFEST names
    the verdict `brep_valid`, or `occ_valid` in the third corpus)."""
    lines = (folder / "MANIFEST.tsv").read_text().splitlines()
    head = lines[0].split("\t")
    rows = [dict(zip(head, line.split("\t"))) for line in lines[1:] if line.strip()]
    names = []
    for r in rows:
        if r.get("brep_valid", r.get("occ_valid")) != "True":
            continue
        found = [folder / f"{r['name']}{ext}" for ext in (".step", ".stp", ".STEP", ".STP")]
        names += [f for f in found if f.exists()][:1]
    return sorted(names)


def run_bubblemesh(binary, step, out, tolerance, extra=()):
    start = time.perf_counter()
    # --allow-degraded: a degraded mesh is written and the cross-check judges it.
    subprocess.run([binary, "mesh", str(step), "-o", str(out), "-t", repr(tolerance), "-q",
                    "--allow-degraded", *extra], check=True)
    return time.perf_counter() - start


def decoded_meshopt(binary, step, tolerance, workdir):
    """The file meshed with --compress meshopt and decoded by scripts/gltf/decode.mjs; returns
    the decoded GLB and the compressed file's size."""
    packed, decoded = workdir / (step.stem + ".meshopt.glb"), workdir / (step.stem + ".decoded.glb")
    run_bubblemesh(binary, step, packed, tolerance, ["--compress", "meshopt"])
    subprocess.run(["node", str(HERE / "gltf" / "decode.mjs"), str(packed), str(decoded)],
                   check=True, stdout=subprocess.DEVNULL)
    return decoded, packed.stat().st_size


def freecad(step, mesh, tolerance, workdir):
    exe = shutil.which("freecadcmd")
    if not exe:
        return None
    out = workdir / "freecad.json"
    env = dict(os.environ, STEP=str(step), MESH=str(mesh), TOLERANCE=repr(tolerance), JSON=str(out))
    subprocess.run([exe, str(HERE / "freecad_check.py")], env=env, stdout=subprocess.DEVNULL,
                   stderr=subprocess.DEVNULL, timeout=600)
    return json.loads(out.read_text()) if out.exists() else {"pass": False, "error": "no result"}


def check_file(binary, step, tolerance, workdir, samples, loose=None, compressed=False):
    glb, obj = workdir / (step.stem + ".glb"), workdir / (step.stem + ".obj")
    seconds = run_bubblemesh(binary, step, glb, tolerance)
    run_bubblemesh(binary, step, obj, tolerance)
    shape = crosscheck.read_reference(step, tolerance, loose)
    ref = crosscheck.Reference(shape, tolerance, samples, seed=1)
    ours = crosscheck.evaluate(ref, *crosscheck.read_mesh(glb))
    ours["seconds"] = seconds
    packed = None
    if compressed:
        decoded, size = decoded_meshopt(binary, step, tolerance, workdir)
        packed = crosscheck.evaluate(ref, *crosscheck.read_mesh(decoded))
        packed["bytes"], packed["plain_bytes"] = size, glb.stat().st_size
    op, ot, occ_seconds, obody = crosscheck.occ_mesh(shape, tolerance)
    occ = crosscheck.evaluate(ref, op, ot, obody)
    occ["seconds"] = occ_seconds
    facts = ref.facts
    return {"file": step.stem, "tolerance": tolerance, "exact": facts, "bubblemesh": ours,
            "occ": occ, "freecad": freecad(step, obj, tolerance, workdir), "meshopt": packed}


def row(r):
    e = r["tolerance"]

    def cells(m):
        # Watertight as the checker measures it (vertices at identical coordinates are one).
        tight = "yes" if not (m["nonmanifold_edges"] or m["degenerate_triangles"]
                              or (r["exact"]["free_edges"] == 0 and m["boundary_edges"])) else "**no**"
        dev = m["mesh_to_exact"]["max"] / e
        area = 100.0 * m["area_error"] / r["exact"]["area"]
        return [f"{m['triangles']:,}", f"{dev:.2f}" + ("" if dev <= 1.05 else " **over**"), tight,
                f"{area:+.3f}%", f"{m['seconds']:.3f}"]

    b, o = r["bubblemesh"], r["occ"]
    fc = r["freecad"]
    fc_cell = "-" if fc is None else ("solid" if fc["bubblemesh"]["is_solid"] else "open") + \
        (", self-int." if fc["bubblemesh"]["self_intersections"] else "") + \
        (" / FreeCAD's: self-int." if fc["freecad"]["self_intersections"] else "") + \
        ("" if fc["pass"] else " **fail**")
    m = r.get("meshopt")
    mo_cell = [] if m is None else [
        f"{m['mesh_to_exact']['max'] / e:.2f}" + ("" if m["pass"] else " **fail**")
        + f", {m['bytes'] / m['plain_bytes']:.2f} of the size"]
    return ([r["file"], str(r["exact"]["faces"]), f"{e:.4g}", f"{r['exact']['edge_tolerance'] / e:.3f}"]
            + cells(b) + cells(o)
            + [f"{b['triangles'] / max(o['triangles'], 1):.2f}", fc_cell] + mo_cell)


HEADER = ["file", "faces", "E (mm)", "B-rep edge tol / E", "bubblemesh triangles", "max dev / E", "watertight", "area err",
          "s", "OCC triangles", "max dev / E", "watertight", "area err", "s", "triangles ratio",
          "FreeCAD on ours"]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--bubblemesh", default=str(ROOT / "target/release/bubblemesh"))
    ap.add_argument("--corpus", default=str(ROOT.parent / "shared/step-corpus"))
    ap.add_argument("--corpus2", nargs="?", const=str(ROOT.parent / "shared/step-corpus-2"),
                    help="also every valid file of the second corpus (default ../shared/step-corpus-2)")
    ap.add_argument("--corpus3", nargs="?", const=str(ROOT.parent / "shared/step-corpus-3"),
                    help="also every valid file of the third corpus (default ../shared/step-corpus-3)")
    ap.add_argument("--compressed", action="store_true",
                    help="also check the --compress meshopt output, decoded by scripts/gltf/decode.mjs")
    ap.add_argument("--json")
    ap.add_argument("--markdown", help="also write the table to this benchmark document")
    ap.add_argument("--files", nargs="*", help="only these (fixture or corpus names)")
    ap.add_argument("--samples", type=int, default=20000)
    args = ap.parse_args()
    jobs = [(ROOT / "fixtures" / f"{n}.step", None) for n in FIXTURES]
    corpus = pathlib.Path(args.corpus)
    if (corpus / "MANIFEST.tsv").exists():
        jobs += [(corpus / f"{n}.step", 1e-3) for n in CORPUS]
    else:
        print(f"corpus not found at {corpus}: fixtures only", file=sys.stderr)
    known = dict(KNOWN)
    for which, given, gaps in (("second", args.corpus2, KNOWN_CORPUS2), ("third", args.corpus3, KNOWN_CORPUS3)):
        if not given:
            continue
        folder = pathlib.Path(given)
        if (folder / "MANIFEST.tsv").exists():
            jobs += [(f, 1e-3) for f in corpus2_files(folder)]
            known.update(gaps)
        else:
            print(f"{which} corpus not found at {folder}: skipped", file=sys.stderr)
    if args.files:
        jobs = [j for j in jobs if j[0].stem in args.files]
    results, failed = [], []
    with tempfile.TemporaryDirectory() as tmp:
        for step, relative in jobs:
            # Read at the file's precision once: for the diagonal and read_reference's check.
            loose = crosscheck.read_step(step)
            tol = 0.05 if relative is None else relative * crosscheck.diagonal(loose)
            tol = float(f"{tol:.3g}")
            work = pathlib.Path(tmp) / step.stem
            work.mkdir()
            started = time.perf_counter()
            r = check_file(args.bubblemesh, step, tol, work, args.samples, loose, args.compressed)
            r["check_seconds"] = time.perf_counter() - started
            results.append(r)
            b = r["bubblemesh"]
            m = r["meshopt"]
            status = "PASS" if b["pass"] and (r["freecad"] is None or r["freecad"]["pass"]) \
                and (m is None or m["pass"]) else "FAIL"
            if status == "FAIL" and step.stem in known:
                status = "KNOWN GAP (" + known[step.stem] + ")"
            print(f"{step.stem}: E {tol}, {b['triangles']} triangles, mesh->exact "
                  f"{b['mesh_to_exact']['max'] / tol:.3f} E, exact->mesh {b['exact_to_mesh']['max'] / tol:.3f} E,"
                  f" OCC {r['occ']['triangles']} triangles ({r['occ']['mesh_to_exact']['max'] / tol:.3f} E)"
                  + ("" if m is None else f", meshopt decoded {m['mesh_to_exact']['max'] / tol:.3f} E"
                     f" {'pass' if m['pass'] else 'FAIL: ' + '; '.join(m['failures'])}") + " "
                  f"{status} {'; '.join(b['failures'])} [{r['check_seconds']:.0f} s]", file=sys.stderr, flush=True)
            if status == "FAIL":
                failed.append(step.stem)
    header = HEADER + (["meshopt decoded: max dev / E"] if args.compressed else [])
    table = "\n".join(["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
                      + ["| " + " | ".join(row(r)) + " |" for r in results])
    print(table)
    if args.markdown:
        import benchdoc
        benchdoc.write(args.markdown, "Cross-checks against OpenCASCADE and FreeCAD",
                       "scripts/crosscheck_all.py --markdown", table)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(results, indent=1))
    if failed:
        print(f"FAILED: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
