"""Checks a mesh of a STEP model in FreeCAD, beside FreeCAD's own mesher at the same deviation.
Run with freecadcmd (FreeCAD's console; Debian package freecad-python3, installed by
scripts/setup-freecad.sh). freecadcmd takes no script arguments, so they come by environment:

    STEP=model.step MESH=mesh.obj TOLERANCE=0.05 [JSON=out.json] freecadcmd scripts/freecad_check.py

Prints, for our mesh (read by FreeCAD's Mesh module; OBJ, or STL/PLY) and for
MeshPart.meshFromShape(LinearDeflection=TOLERANCE, AngularDeflection=0.5): Mesh.isSolid(),
non-manifold edges and points, self-intersections within each body (connected piece),
orientation, volume and area against the
Part shape's; exits with 1 when our mesh is non-manifold, or not solid for a model made of
closed solids, else 0 (self-intersections are reported: FreeCAD's test also flags triangles
that merely touch along tangent faces, its own meshes of fillets included).
"""
import json
import os
import sys
import time

import FreeCAD  # noqa: F401  (initialises the application)
import Mesh
import MeshPart
import Part


def figures(mesh, shape):
    out = {
        "triangles": mesh.CountFacets,
        "points": mesh.CountPoints,
        "is_solid": bool(mesh.isSolid()),
        "non_manifolds": bool(mesh.hasNonManifolds()),
        # Within each connected piece (a body): bodies of an assembly may touch each other.
        "self_intersections": any(c.hasSelfIntersections() for c in mesh.getSeparateComponents()),
        "non_uniform_orientation": bool(mesh.hasNonUniformOrientedFacets()),
        "area": mesh.Area,
        "area_error": mesh.Area - shape.Area,
    }
    if shape.Solids:
        out["volume"] = mesh.Volume
        out["volume_error"] = mesh.Volume - shape.Volume
    return out


def main():
    step, path, tol = os.environ["STEP"], os.environ["MESH"], float(os.environ["TOLERANCE"])
    shape = Part.Shape()
    shape.read(step)
    ours = figures(Mesh.Mesh(path), shape)
    start = time.perf_counter()
    theirs = MeshPart.meshFromShape(Shape=shape, LinearDeflection=tol, AngularDeflection=0.5)
    seconds = time.perf_counter() - start
    fc = figures(theirs, shape)
    fc["seconds"] = seconds
    closed = bool(shape.Solids) and all(s.isClosed() for s in shape.Shells)
    # FreeCAD's self-intersection test also flags triangles that only touch along tangent
    # faces (its own meshes of fillets get flagged), so it is reported, not failed on.
    bad = ours["non_manifolds"] or (closed and not ours["is_solid"])
    result = {"step": step, "mesh": path, "tolerance": tol, "exact_area": shape.Area,
              "exact_volume": shape.Volume if shape.Solids else None, "closed": closed,
              "bubblemesh": ours, "freecad": fc, "pass": not bad}
    if os.environ.get("JSON"):
        with open(os.environ["JSON"], "w") as f:
            json.dump(result, f, indent=1)
    for name in ("bubblemesh", "freecad"):
        r = result[name]
        print(f"{name:10} {r['triangles']:8d} triangles  solid {r['is_solid']}  non-manifold "
              f"{r['non_manifolds']}  self-intersecting {r['self_intersections']}  area err "
              f"{r['area_error']:+.4g}" + (f"  volume err {r['volume_error']:+.4g}" if "volume_error" in r else ""))
    print("PASS" if result["pass"] else "FAIL")
    return 0 if result["pass"] else 1


code = main()
sys.stdout.flush()
os._exit(code)
