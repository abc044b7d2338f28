#!/usr/bin/env python3
"""Tests of the checker itself (run by .ci/run): on a bubblemesh mesh of a fixture it passes;
with 10% of its triangles removed it reports the mesh not watertight and surface missing; with
one vertex moved by 10 E along the surface normal it reports the deviation. Each damaged mesh
makes `crosscheck.py --check` exit with 1. Where ../shared/step-corpus is present: the reference
of screw_fusion (no pcurves in the file, 0.01 mm declared accuracy, E = 5.64 um) is read at
E / 100, so its edges agree with the pcurves OpenCASCADE builds for them to within E / 4 (0.15 E,
the file's own curve-to-surface gaps; at the file's precision they stray 1.75 E); and where
E / 100 would lose a face (b1_euclid), the reference is read at the file's precision.

    .venv/bin/python scripts/test_crosscheck.py [path/to/bubblemesh]
"""
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

HERE = pathlib.Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
import crosscheck  # noqa: E402

ROOT = HERE.parent
E = 0.05


def write_obj(path, p, t):
    with open(path, "w") as f:
        for x in p:
            f.write(f"v {x[0]:.9f} {x[1]:.9f} {x[2]:.9f}\n")
        for a, b, c in t + 1:
            f.write(f"f {a} {b} {c}\n")


def check(step, mesh):
    code = crosscheck.main([str(step), str(mesh), "-t", str(E), "--check", "--samples", "4000"])
    return code


def main():
    binary = sys.argv[1] if len(sys.argv) > 1 else str(ROOT / "target/release/bubblemesh")
    step = ROOT / "fixtures/torus.step"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        good = tmp / "torus.obj"
        subprocess.run([binary, "mesh", str(step), "-o", str(good), "-t", str(E), "-q"], check=True)
        p, t, body = crosscheck.read_obj(good)
        assert check(step, good) == 0, "the undamaged mesh must pass"

        # Two bodies at the same place (parts of an assembly that touch share positions):
        # welded as one they are non-manifold everywhere; welded per body, both are closed.
        twice_p, twice_t = np.r_[p, p], np.r_[t, t + len(p)]
        assert crosscheck.topology(twice_p, twice_t)["nonmanifold_edges"] > 0
        per_body = crosscheck.topology(twice_p, twice_t, np.r_[body, body + 1])
        assert per_body["nonmanifold_edges"] == per_body["boundary_edges"] == 0, per_body

        # Two triangles that run their shared edge the same way (faces of opposed senses):
        # one opposed edge, counted as non-manifold, and the only one.
        square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0]], float)
        opposed = crosscheck.topology(square, np.array([[0, 1, 2], [0, 3, 2]]))
        assert opposed["opposed_edges"] == opposed["nonmanifold_edges"] == 1, opposed
        agreed = crosscheck.topology(square, np.array([[0, 1, 2], [0, 2, 3]]))
        assert agreed["opposed_edges"] == 0, agreed

        holed = tmp / "holed.obj"
        write_obj(holed, p, np.delete(t, np.arange(0, len(t), 10), axis=0))
        top = crosscheck.topology(*crosscheck.read_obj(holed))
        assert top["boundary_edges"] > 0, top
        assert check(step, holed) == 1, "10% of the triangles removed must fail"

        moved = tmp / "moved.obj"
        q = p.copy()
        # The torus (major radius 25, minor 5 about z): push vertex 0 outward from the tube.
        x = q[0]
        ring = np.array([x[0], x[1], 0.0])
        ring *= 25.0 / np.linalg.norm(ring)
        normal = (x - ring) / np.linalg.norm(x - ring)
        q[0] = x + 10 * E * normal
        write_obj(moved, q, t)
        shape = crosscheck.read_reference(step, E)
        d = crosscheck.ExactFaces(shape, 3 * E).distances(q[:1])
        assert abs(d[0] - 10 * E) < 0.1 * E, d
        assert check(step, moved) == 1, "a vertex moved by 10 E must fail"
    print("crosscheck flags both damaged meshes and passes the good one")
    reference_precision()


def reference_precision():
    step = ROOT.parent / "shared/step-corpus/screw_fusion.step"
    if not step.exists():
        print(f"skipped the reference precision test: {step} is absent")
        return
    e = 0.00564
    loose = crosscheck.brep_facts(crosscheck.read_step(step))["edge_tolerance"]
    exact = crosscheck.brep_facts(crosscheck.read_step(step, crosscheck.reference_precision(e)))
    assert exact["edge_tolerance"] < 0.25 * e < e < loose, (exact["edge_tolerance"], e, loose)
    # The default read again after a precise one: read_step leaves no setting behind.
    again = crosscheck.brep_facts(crosscheck.read_step(step))["edge_tolerance"]
    assert again == loose, (again, loose)
    print(f"screw_fusion's reference edges within {exact['edge_tolerance'] / e:.3f} E of their pcurves"
          f" (at the file's precision: {loose / e:.2f} E)")
    # b1_euclid read at E / 100 loses a face: the reference falls back to the file's precision.
    step = step.with_name("b1_euclid.step")
    e = 1e-3 * crosscheck.diagonal(crosscheck.read_step(step))
    assert len(crosscheck.faces_of(crosscheck.read_step(step, crosscheck.reference_precision(e)))) == 414
    assert len(crosscheck.faces_of(crosscheck.read_reference(step, e))) == 415
    print("b1_euclid's reference keeps its 415 faces (414 at E / 100)")


if __name__ == "__main__":
    main()
