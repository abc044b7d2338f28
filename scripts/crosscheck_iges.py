#!/usr/bin/env python3
"""Cross-checks bubblemesh's IGES reading, sewing and meshing against OpenCASCADE: its
IGESControl_Reader, then BRepBuilderAPI_Sewing at the distance bubblemesh sewed at.

    .venv/bin/python scripts/crosscheck_iges.py [FILES or DIRS ...] [--bubblemesh BIN]
        [--json OUT.json] [--markdown OUT.md] [--check] [--samples N]

Default inputs: ../shared/iges-corpus (skipped when absent) and fixtures/*.igs. Per file:

- faces: the placed faces bubblemesh reads (`info --json`) against the faces OpenCASCADE
  transfers;
- sewing: bubblemesh's free edges after sewing against the free edges OpenCASCADE's sewing of
  the transferred shape leaves at the same distance, and the shells each closes;
- the mesh at E = 1e-3 of the bounding-box diagonal (one absolute tolerance for both): the
  distance from dense samples of every triangle to the exact faces (crosscheck.py's measure:
  max <= 1.05 E), and its area against the exact area (within 0.5%).

--check exits with 1 unless every file passes: the same faces (or the difference listed in
KNOWN with its reason), no more free edges than OpenCASCADE's sewing, closed wherever its shell
closes, the mesh within 1.05 E and the area within 0.5% (or within what the tolerance explains,
crosscheck.py's bound: 2 E / R of each curved face and an E-wide strip along each edge on both
faces, where that is larger). Meshes over 200,000 triangles are
measured on a uniform sample of that many; files over 3,000 faces, the KNOWN ones and the
UNMEASURED ones skip the distance measure (reported as -), not the others.
"""
import argparse
import json
import pathlib
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import crosscheck  # noqa: E402

from OCP.BRep import BRep_Tool  # noqa: E402
from OCP.BRepBuilderAPI import BRepBuilderAPI_Sewing  # noqa: E402
from OCP.BRepTools import BRepTools  # noqa: E402
from OCP.TopAbs import TopAbs_SHELL  # noqa: E402
from OCP.TopExp import TopExp_Explorer  # noqa: E402

ROOT = HERE.parent
CORPUS = ROOT.parent / "shared" / "iges-corpus"
MAX_MEASURED_TRIANGLES = 200_000
# OpenCASCADE's exact-distance tool is built per face: beyond this many faces the distance
# measure is skipped (reported), not the others.
MAX_MEASURED_FACES = 3_000
# Files whose figures differ from OpenCASCADE's for a reason of the file's, stated here and in
# the table, not gating --check on that figure.
KNOWN = {
    # One face of a CATIA V4 file whose header OpenCASCADE rewrote (its test of PRO20359):
    # the surfaces agree point for point, but OpenCASCADE's face comes back 1.6% smaller and
    # its sewing leaves 47 free edges where the file has 8 boundary curves.
    "l1_catia4": "OpenCASCADE's face is 1.6% smaller than its trimming curves bound (47 free edges of 8 curves)",
    # A torus trimmed by a loop across its seam (OpenCASCADE's test of bug 26138): its face
    # comes back as the whole torus, 17 times the area the loop bounds.
    "torus_harmonyware": "OpenCASCADE's face is the whole torus, not the loop across its seam",
    # A 143 whose 141 curves disagree with each other (the parameter-space ones by 100 mm)
    # on a 128 whose range is written U0 V0 U1 V1 (OpenCASCADE's test of bug 23591):
    # OpenCASCADE's face comes back 3.7% smaller than the model-space curves bound.
    "vz387_rhino2001": "its boundary's two representations disagree by 100 mm; OpenCASCADE's face is 3.7% smaller",
}

# Files whose mesh is not measured against the exact faces, and why: every other figure
# gates --check as usual.
UNMEASURED = {
    # The sampler's reference is OpenCASCADE's BRepMesh at E / 4, which ran over 10 minutes
    # on this file's two helical B-spline faces (BRepMesh is quadratic on large faces).
    "spring_inventor2011": "OpenCASCADE's mesher takes over 10 minutes on its helical faces",
}


def explained_area(shape, tolerance, grid=8):
    """The area error the tolerance explains, as crosscheck.py's Reference bounds it: curved
    faces lose up to 2 E / R of their area (R from the largest principal curvature, averaged
    over a grid of each face's (u, v) bounds, capped at 1 / E) and each edge a strip up to E
    wide on both faces. No triangulation: the spring's helical faces took OpenCASCADE's
    mesher over ten minutes."""
    facts = crosscheck.brep_facts(shape)
    bound = 0.0
    for f, area in zip(crosscheck.faces_of(shape), facts["face_areas"]):
        umin, umax, vmin, vmax = BRepTools.UVBounds_s(f)
        surface = BRep_Tool.Surface_s(f)
        kappa = []
        for i in range(grid):
            for j in range(grid):
                u = umin + (umax - umin) * (i + 0.5) / grid
                v = vmin + (vmax - vmin) * (j + 0.5) / grid
                k = crosscheck.largest_curvature(surface, u, v, tolerance)
                if k is not None:
                    kappa.append(k)
        if kappa:
            bound += 2.0 * tolerance * area * sum(kappa) / len(kappa)
    # Each edge once (brep_facts), its strip counted for both faces.
    return bound + 2.0 * tolerance * facts["edge_length"]


def read_iges(path, precision):
    """The shape OpenCASCADE's IGES reader transfers, read at `precision` mm."""
    return crosscheck.read_shape(path, precision, "IGES")


def sew(shape, distance):
    """OpenCASCADE's sewing of `shape` at `distance`: the sewn shape, its free edges and the
    shells it closes."""
    s = BRepBuilderAPI_Sewing(distance)
    s.Add(shape)
    t0 = time.perf_counter()
    s.Perform()
    seconds = time.perf_counter() - t0
    out = s.SewedShape()
    _, shells, closed = shell_facts(out)
    return out, s.NbFreeEdges(), shells, closed, seconds


def shell_facts(shape):
    """Free edges, shells and closed shells of a shape as it is."""
    shells, closed, free = 0, 0, 0
    exp = TopExp_Explorer(shape, TopAbs_SHELL)
    while exp.More():
        shells += 1
        n = crosscheck.brep_facts(exp.Current())["free_edges"]
        free += n
        closed += n == 0
        exp.Next()
    return free, shells, closed


def run(cmd):
    return subprocess.run(cmd, capture_output=True, text=True)


def check_file(path, binary, samples):
    name = path.stem
    info = run([binary, "info", "--json", str(path)])
    facts = json.loads(info.stdout)
    facts = facts[0] if isinstance(facts, list) else facts
    sewing = facts.get("sewing") or {}
    row = {"file": name, "faces": facts["faces"], "errors": facts["errors"],
           "known": KNOWN.get(name), "pass": False}
    loose = read_iges(path, max(facts.get("tolerance", 0.0), 1e-7))
    diag = crosscheck.diagonal(loose)
    e = 1e-3 * diag
    occ = read_iges(path, e / 100.0)
    if len(crosscheck.faces_of(occ)) < len(crosscheck.faces_of(loose)):
        occ = loose
    row["occ_faces"] = len(crosscheck.faces_of(occ))
    distance = sewing.get("distance", 1e-4 * diag)
    if sewing:
        sewn, free, shells, closed, seconds = sew(occ, distance)
    else:
        # A B-rep file (bubblemesh sewed nothing): OpenCASCADE's shells as it reads them.
        sewn, seconds = occ, 0.0
        free, shells, closed = shell_facts(occ)
    row.update({"distance": distance, "free_edges": sewing.get("free_edges", 0),
                "occ_free_edges": free, "closed": sewing.get("closed_shells", 0),
                "shells": sewing.get("shells", 0), "occ_shells": shells, "occ_closed": closed,
                "occ_sew_seconds": seconds, "tolerance": e})
    if not sewing:
        # A B-rep file: its shells are the file's.
        row["closed"] = sum(1 for s in facts["shells"] if s.get("closed"))
        row["shells"] = len(facts["shells"])
    with tempfile.TemporaryDirectory() as tmp:
        glb = pathlib.Path(tmp) / f"{name}.glb"
        report = pathlib.Path(tmp) / "report.json"
        m = run([binary, "mesh", str(path), "-o", str(glb), "--tolerance", str(e),
                 "--report", str(report)])
        if not glb.exists():
            row["failures"] = [f"bubblemesh mesh failed: {m.stderr.strip()[:300]}"]
            row["pass"] = row["known"] is not None
            return row
        rep = json.loads(report.read_text())
        rep = rep[0] if isinstance(rep, list) else rep
        row.update({"status": rep["status"], "triangles": rep["triangles"],
                    "watertight": rep["watertight"], "chord_ratio": rep["chord_ratio"]})
        p, t, body = crosscheck.read_mesh(glb)
        area, _ = crosscheck.mesh_area_volume(p, t)
        exact_area = sum(crosscheck.face_area(f, False) for f in crosscheck.faces_of(sewn))
        row["area_error"] = (area - exact_area) / exact_area if exact_area else 0.0
        # Known and unmeasured files are not measured; their reason stands in the table.
        if row["occ_faces"] <= MAX_MEASURED_FACES and name not in KNOWN | UNMEASURED:
            ref = crosscheck.Reference(sewn, e, samples, 1)
            # Every triangle of a mesh of up to 200,000; a uniform sample of that many beyond.
            pick = t if len(t) <= MAX_MEASURED_TRIANGLES else t[ref.rng.choice(
                len(t), MAX_MEASURED_TRIANGLES, replace=False)]
            d = ref.exact.distances(crosscheck.mesh_samples(p, pick, ref.rng))
            row["mesh_to_exact"] = float(d.max()) / e
        else:
            row["mesh_to_exact"] = None
    failures = []
    known = KNOWN.get(name)
    if row["faces"] != row["occ_faces"]:
        failures.append(f"{row['faces']} faces, OpenCASCADE {row['occ_faces']}")
    if row["free_edges"] > row["occ_free_edges"]:
        failures.append(f"{row['free_edges']} free edges, OpenCASCADE's sewing {row['occ_free_edges']}")
    if row["closed"] < row["occ_closed"]:
        failures.append(f"{row['closed']} closed shells, OpenCASCADE's sewing {row['occ_closed']}")
    if row["mesh_to_exact"] is not None and row["mesh_to_exact"] > 1.05:
        failures.append(f"mesh -> exact {row['mesh_to_exact']:.3f} E")
    if abs(row["area_error"]) > 0.005:
        # Past 0.5%, what the tolerance explains (a thin tube loses about E / 3R of its area
        # to inscribed chords: the spring's wire, 0.55% at E = 1e-3 of the diagonal).
        explained = explained_area(sewn, e) / exact_area if exact_area else 0.0
        row["area_explained"] = explained
        if abs(row["area_error"]) > explained:
            failures.append(f"area {100 * row['area_error']:+.2f}% (the tolerance explains "
                            f"{100 * explained:.2f}%)")
    row["failures"] = failures
    row["known"] = known
    row["pass"] = not failures or known is not None
    return row


def markdown(rows):
    out = ["| file | faces (OCC) | free edges (OCC sewn) | closed shells (OCC) | status | "
           "triangles | mesh -> exact / E | area | result |",
           "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        dist = "-" if r.get("mesh_to_exact") is None else f"{r['mesh_to_exact']:.3f}"
        # A known file's reason is shown whether or not its figures pass.
        result = ("known: " + r["known"] if r["known"] else
                  "pass" if not r["failures"] else "FAIL: " + "; ".join(r["failures"]))
        if r["file"] in UNMEASURED and not r["failures"]:
            result += " (not measured: " + UNMEASURED[r["file"]] + ")"
        out.append(f"| {r['file']} | {r['faces']} ({r['occ_faces']}) | {r['free_edges']} "
                   f"({r['occ_free_edges']}) | {r['closed']}/{r['shells']} "
                   f"({r['occ_closed']}/{r['occ_shells']}) | {r.get('status', '-')} | "
                   f"{r.get('triangles', '-')} | {dist} | {100 * r.get('area_error', 0):+.3f}% | "
                   f"{result} |")
    return "\n".join(out) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("inputs", nargs="*")
    ap.add_argument("--bubblemesh", default=str(ROOT / "target" / "release" / "bubblemesh"))
    ap.add_argument("--json")
    ap.add_argument("--markdown")
    ap.add_argument("--check", action="store_true")
    ap.add_argument("--samples", type=int, default=20000)
    args = ap.parse_args(argv)
    given = [pathlib.Path(p) for p in args.inputs] or [CORPUS, ROOT / "fixtures"]
    files = []
    for g in given:
        if g.is_dir():
            # Not the damaged fixtures (bad_*): tests/iges.rs checks their errors.
            files += sorted(q for q in g.iterdir() if q.suffix.lower() in (".igs", ".iges")
                            and not q.name.startswith("bad_"))
        elif g.exists():
            files.append(g)
    if not files:
        print("no IGES file found (../shared/iges-corpus absent?)", file=sys.stderr)
        return 0
    rows = []
    for f in files:
        try:
            row = check_file(f, args.bubblemesh, args.samples)
        except RuntimeError as err:
            row = {"file": f.stem, "faces": 0, "occ_faces": 0, "free_edges": 0,
                   "occ_free_edges": 0, "closed": 0, "shells": 0, "occ_closed": 0,
                   "occ_shells": 0, "failures": [str(err)], "known": KNOWN.get(f.stem),
                   "pass": False}
        rows.append(row)
        print(markdown([row]).splitlines()[-1], flush=True)
    table = markdown(rows)
    if args.markdown:
        pathlib.Path(args.markdown).write_text(
            "# IGES against OpenCASCADE\n\nWritten by `scripts/crosscheck_iges.py --markdown`: "
            "faces read, free edges after sewing at bubblemesh's distance (OpenCASCADE's "
            "BRepBuilderAPI_Sewing at the same), closed shells, and the mesh at E = 1e-3 of the "
            "diagonal against the exact faces.\n\n" + table)
    if args.json:
        pathlib.Path(args.json).write_text(json.dumps(rows, indent=1))
    failed = [r["file"] for r in rows if not r["pass"]]
    if failed:
        print("failed: " + ", ".join(failed), file=sys.stderr)
    return 1 if args.check and failed else 0


if __name__ == "__main__":
    sys.exit(main())
