#!/usr/bin/env python3
"""One peer mesher run for scripts/bench.py, in a process of its own so that its whole-process
time and peak memory are its own: reads the STEP file, meshes it, writes the triangles as OBJ
(millimetres, as OpenCASCADE reads the file) and prints one JSON line with the timings.

    python bench_peer.py occ   MODEL.step DEFLECTION_MM {serial|parallel} OUT.obj
    python bench_peer.py gmsh  MODEL.step ELEMENTS_PER_2PI MAX_SIZE_MM THREADS OUT.obj

occ: BRepMesh_IncrementalMesh at linear deflection DEFLECTION, angular deflection 0.5 rad (its
documented default), relative off. gmsh: OpenCASCADE kernel import, Frontal-Delaunay
(Mesh.Algorithm 6), sizes from curvature (Mesh.MeshSizeFromCurvature = elements per 2 pi),
capped at MAX_SIZE, not extended from the boundary.
"""
import json
import sys
import time


def write_obj(path, p, t):
    with open(path, "w") as f:
        f.write("".join(f"v {x!r} {y!r} {z!r}\n" for x, y, z in p))
        f.write("".join(f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in t))


def run_occ(step, deflection, mode, out):
    sys.path.insert(0, __file__.rsplit("/", 1)[0])
    import crosscheck
    from OCP.BRepMesh import BRepMesh_IncrementalMesh

    start = time.perf_counter()
    shape = crosscheck.read_step(step)
    read_s = time.perf_counter() - start
    start = time.perf_counter()
    BRepMesh_IncrementalMesh(shape, float(deflection), False, 0.5, mode == "parallel")
    mesh_s = time.perf_counter() - start
    p, t, _ = crosscheck.occ_triangles(shape)
    write_obj(out, p.tolist(), t.tolist())
    return {"read_s": read_s, "mesh_s": mesh_s, "triangles": len(t),
            "planar_min_angle": planar_min_angle(shape)}


def smallest_angles(p, t):
    """Each triangle's smallest angle, degrees."""
    import numpy as np
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]

    def angle(x, y, z):
        u, v = y - x, z - x
        return np.degrees(np.arctan2(np.linalg.norm(np.cross(u, v), axis=1), (u * v).sum(1)))
    return np.minimum(np.minimum(angle(a, b, c), angle(b, c, a)), angle(c, a, b))


def planar_min_angle(shape):
    """The smallest angle of the triangles BRepMesh left on the planar faces (None if none)."""
    import crosscheck
    from OCP.BRepAdaptor import BRepAdaptor_Surface
    from OCP.GeomAbs import GeomAbs_Plane
    worst = None
    for f in crosscheck.faces_of(shape):
        found = crosscheck.face_triangulation(f)
        if found is None or BRepAdaptor_Surface(f).GetType() != GeomAbs_Plane or len(found[1]) == 0:
            continue
        a = float(smallest_angles(*found).min())
        worst = a if worst is None else min(worst, a)
    return worst


def run_gmsh(step, per_2pi, max_size, threads, out):
    import gmsh

    gmsh.initialize(["-noenv"], readConfigFiles=False)
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.option.setNumber("General.NumThreads", int(threads))
        start = time.perf_counter()
        gmsh.model.occ.importShapes(step)
        gmsh.model.occ.synchronize()
        read_s = time.perf_counter() - start
        gmsh.option.setNumber("Mesh.Algorithm", 6)
        gmsh.option.setNumber("Mesh.MeshSizeFromCurvature", float(per_2pi))
        gmsh.option.setNumber("Mesh.MeshSizeMax", float(max_size))
        # As gmsh's documentation advises for curvature sizing: sizes from curvature alone,
        # not also from the points' characteristic lengths spread in from the boundary (which
        # fills flat faces with the sizes of the curves around them).
        gmsh.option.setNumber("Mesh.MeshSizeExtendFromBoundary", 0)
        gmsh.option.setNumber("Mesh.MeshSizeFromPoints", 0)
        start = time.perf_counter()
        gmsh.model.mesh.generate(2)
        mesh_s = time.perf_counter() - start
        tags, coords, _ = gmsh.model.mesh.getNodes()
        index = {int(tag): i for i, tag in enumerate(tags)}
        p = [coords[3 * i:3 * i + 3].tolist() for i in range(len(tags))]
        t = []
        for dim, surface in gmsh.model.getEntities(2):
            types, _, nodes = gmsh.model.mesh.getElements(dim, surface)
            for kind, conn in zip(types, nodes):
                if kind == 2:  # 3-node triangle
                    t.extend([index[int(conn[k])], index[int(conn[k + 1])], index[int(conn[k + 2])]]
                             for k in range(0, len(conn), 3))
        write_obj(out, p, t)
        return {"read_s": read_s, "mesh_s": mesh_s, "triangles": len(t)}
    finally:
        gmsh.finalize()


def main(argv):
    if len(argv) >= 5 and argv[0] == "occ":
        result = run_occ(argv[1], argv[2], argv[3], argv[4])
    elif len(argv) >= 6 and argv[0] == "gmsh":
        result = run_gmsh(argv[1], argv[2], argv[3], argv[4], argv[5])
    else:
        print(__doc__, file=sys.stderr)
        return 2
    print(json.dumps(result))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
