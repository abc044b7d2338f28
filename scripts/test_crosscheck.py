#!/usr/bin/env python3
"""Tests of the checker itself (run by .ci/run): on a bubblemesh mesh of a fixture it passes;
with 10% of its triangles removed it reports the mesh not watertight and surface missing; with
one vertex moved by 10 E along the surface normal it reports the deviation. Each damaged mesh
makes `crosscheck.py --check` exit with 1.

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
        p, t = crosscheck.read_obj(good)
        assert check(step, good) == 0, "the undamaged mesh must pass"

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
        shape = crosscheck.read_step(step)
        d = crosscheck.ExactFaces(shape, 3 * E).distances(q[:1])
        assert abs(d[0] - 10 * E) < 0.1 * E, d
        assert check(step, moved) == 1, "a vertex moved by 10 E must fail"
    print("crosscheck flags both damaged meshes and passes the good one")


if __name__ == "__main__":
    main()
