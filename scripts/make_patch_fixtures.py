#!/usr/bin/env python3
"""Writes the native trimmed-patch fixtures (fixtures/*.json) that reproduce the paper's cases
(Shimada, Yamada & Itoh 2000, Section 7). Standard library only; deterministic.

- bicubic.json      : one untrimmed bicubic B-spline patch (paper Mesh 1 / Mesh 2 setting)
- mesh3_trimmed.json: a bicubic patch trimmed by five trimming curves (an outer loop of four
                      curves and one circular hole) with one inside curve and one inside vertex,
                      and a user-defined constant metric (paper Mesh 3, Fig. 13)
- mesh5_domain.json : a planar 2D domain with three point sources as inside vertices and a
                      stream-line tensor field graded by the distance to them, sized for about
                      the paper's 1,454 nodes (paper Mesh 5, Fig. 18)
- two_patches.json  : two bicubic patches sharing one boundary curve (watertight multi-patch)
- touching_loops.json: a 40 mm square plate with two triangular holes, one touching the outer
                      loop at its vertex (20, 0) in the middle of the bottom edge, the other
                      touching the first hole at its vertex (20, 15) in the middle of that
                      hole's top edge (turbine_euclid's face #384 has such a pinch)
- degenerate.json   : issue 9's degenerate cases, one patch each beside a plain reference
                      plate, 30 mm apart: an edge shorter than the tolerance, a 0.01 mm sliver,
                      a zero-area loop, a hole 0.002 mm from the outer loop (near-tangent), a
                      loop that touches itself at a vertex, a C0 crease (triple interior knot, curved on both sides)
                      and a bicubic patch with a collapsed side (a pole)
"""
import json
import math
import pathlib

OUT = pathlib.Path(__file__).resolve().parent.parent / "fixtures"


def bicubic_points(x0=0.0, width=100.0, depth=100.0, height=25.0):
    """A 4 x 4 control net of a saddle-and-bump shaped bicubic patch, in mm."""
    pts = []
    for i in range(4):
        row = []
        for j in range(4):
            x = x0 + width * i / 3
            y = depth * j / 3
            z = height * math.sin(math.pi * i / 3) * math.cos(math.pi * j / 3) + 0.2 * height * (i - 1.5) * (j - 1.5)
            row.append([round(x, 6), round(y, 6), round(z, 6)])
        pts.append(row)
    return pts


BEZIER_KNOTS = [0, 0, 0, 0, 1, 1, 1, 1]


def bicubic_surface(**kw):
    return {"type": "bspline", "degree": [3, 3], "knots_u": BEZIER_KNOTS, "knots_v": BEZIER_KNOTS,
            "points": bicubic_points(**kw)}


def uv_bspline(points):
    """A cubic clamped uniform B-spline through control points in (u, v)."""
    n = len(points)
    inner = [i / (n - 3) for i in range(1, n - 3)]
    return {"type": "bspline", "degree": 3, "knots": [0, 0, 0, 0] + inner + [1, 1, 1, 1], "points": points}


def write(name, data):
    (OUT / name).write_text(json.dumps(data, indent=1) + "\n")
    print("wrote", OUT / name)


def main():
    OUT.mkdir(exist_ok=True)
    write("bicubic.json", {
        "name": "bicubic",
        "units": "mm",
        "patches": [{"name": "bicubic", "surface": bicubic_surface()}],
    })

    write("mesh3_trimmed.json", {
        "name": "mesh3",
        "units": "mm",
        "patches": [{
            "name": "trimmed bicubic",
            "surface": bicubic_surface(),
            "trims": [
                [
                    {"uv": uv_bspline([[0.1, 0.1], [0.4, 0.02], [0.7, 0.15], [0.9, 0.1]])},
                    {"uv": {"type": "line", "points": [[0.9, 0.1], [0.92, 0.85]]}},
                    {"uv": uv_bspline([[0.92, 0.85], [0.6, 0.98], [0.35, 0.8], [0.08, 0.9]])},
                    {"uv": {"type": "line", "points": [[0.08, 0.9], [0.1, 0.1]]}},
                ],
                [{"uv": {"type": "circle", "center": [0.7, 0.6], "radius": 0.1}}],
            ],
            "inside_curves": [{"uv": uv_bspline([[0.2, 0.3], [0.3, 0.5], [0.4, 0.35], [0.5, 0.55]])}],
            "inside_vertices": [[0.3, 0.75]],
            # A constant anisotropic field dense enough for about the paper's 415 nodes.
            "metric": {"type": "constant", "tensor_uv": [[3200.0, 800.0], [800.0, 1600.0]]},
        }],
    })

    write("mesh5_domain.json", {
        "name": "mesh5",
        "units": "mm",
        "patches": [{
            "name": "2D domain",
            "surface": {"type": "plane", "origin": [0, 0, 0], "normal": [0, 0, 1], "x_axis": [1, 0, 0]},
            "trims": [
                [
                    {"uv": {"type": "line", "points": [[0, 0], [100, 0]]}},
                    {"uv": {"type": "line", "points": [[100, 0], [100, 60]]}},
                    {"uv": uv_bspline([[100, 60], [70, 75], [30, 45], [0, 60]])},
                    {"uv": {"type": "line", "points": [[0, 60], [0, 0]]}},
                ],
            ],
            "inside_vertices": [[25, 20], [50, 35], [75, 25]],
            "metric": {
                "type": "expression",
                # Sized for about the paper's 1,454 nodes.
                "d1": "2.48 + 0.062 * min(min(dist(x, y, 25, 20), dist(x, y, 50, 35)), dist(x, y, 75, 25))",
                "d2": "0.93 + 0.031 * min(min(dist(x, y, 25, 20), dist(x, y, 50, 35)), dist(x, y, 75, 25))",
                "direction": ["1", "0.02 * (x - 50)"],
            },
        }],
    })

    # Two patches side by side, x in [0, 100] and [100, 200], sharing the curve x = 100.
    left = bicubic_surface()
    right = bicubic_surface(x0=100.0)
    # Make the right patch's first row the left patch's last row, so the seam is shared exactly.
    right["points"][0] = left["points"][3]
    shared = {"type": "bspline", "degree": 3, "knots": BEZIER_KNOTS, "points": left["points"][3]}
    write("two_patches.json", {
        "name": "two patches",
        "units": "mm",
        "curves": {"seam": shared},
        "patches": [
            {"name": "left", "surface": left, "trims": [[
                {"uv": {"type": "line", "points": [[0, 0], [1, 0]]}},
                {"curve": "seam"},
                {"uv": {"type": "line", "points": [[1, 1], [0, 1]]}},
                {"uv": {"type": "line", "points": [[0, 1], [0, 0]]}},
            ]]},
            {"name": "right", "surface": right, "trims": [[
                {"uv": {"type": "line", "points": [[0, 0], [1, 0]]}},
                {"uv": {"type": "line", "points": [[1, 0], [1, 1]]}},
                {"uv": {"type": "line", "points": [[1, 1], [0, 1]]}},
                {"curve": "seam"},
            ]]},
        ],
    })

    def polygon(points):
        return [{"uv": {"type": "line", "points": [points[i], points[(i + 1) % len(points)]]}}
                for i in range(len(points))]

    write("touching_loops.json", {
        "name": "touching loops",
        "units": "mm",
        "patches": [{
            "name": "pinched plate",
            "surface": {"type": "plane", "origin": [0, 0, 0], "normal": [0, 0, 1], "x_axis": [1, 0, 0]},
            "trims": [
                polygon([[0, 0], [40, 0], [40, 40], [0, 40]]),
                polygon([[20, 0], [10, 15], [30, 15]]),
                polygon([[20, 15], [12, 30], [28, 30]]),
            ],
        }],
    })

    def plane_at(x):
        return {"type": "plane", "origin": [x, 0, 0], "normal": [0, 0, 1], "x_axis": [1, 0, 0]}

    # C0 crease: cubic in u with a triple knot at 0.5; the middle control row is the ridge.
    crease_u = [0, 0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1, 1]
    # Each side is curved (a bump across v), so the ridge line needs nodes of its own.
    crease_pts = [[[round(180 + 20 * i / 6, 6), 20 * j / 3,
                    round(8 - abs(i - 3) * 8 / 3 + 4 * math.sin(math.pi * j / 3) * (1 + 0.2 * i), 6)]
                   for j in range(4)] for i in range(7)]
    # A pole: every control point of the v = 0 row is one point.
    pole_pts = bicubic_points(x0=210.0, width=20.0, depth=20.0, height=5.0)
    for row in pole_pts:
        row[0] = [220.0, 0.0, 0.0]
    write("degenerate.json", {
        "name": "degenerate cases",
        "units": "mm",
        "patches": [
            {"name": "reference plate", "surface": plane_at(0),
             "trims": [polygon([[0, 0], [20, 0], [20, 20], [0, 20]])]},
            {"name": "edge shorter than the tolerance", "surface": plane_at(30),
             "trims": [polygon([[0, 0], [20, 0], [20, 19.99], [19.99, 20], [0, 20]])]},
            {"name": "sliver", "surface": plane_at(60),
             "trims": [polygon([[0, 0], [20, 0], [20, 0.01], [0, 0.01]])]},
            {"name": "zero area", "surface": plane_at(90),
             "trims": [polygon([[0, 0], [10, 0], [20, 0]])]},
            {"name": "near-tangent hole", "surface": plane_at(120),
             "trims": [polygon([[0, 0], [20, 0], [20, 20], [0, 20]]),
                       [{"uv": {"type": "circle", "center": [10, 5.002], "radius": 5, "start": 0,
                                "end": 2 * math.pi}}]]},
            {"name": "loop touching itself", "surface": plane_at(150),
             "trims": [polygon([[0, 0], [10, 0], [10, 10], [20, 10], [20, 20], [10, 20], [10, 10],
                                [0, 10]])]},
            {"name": "C0 crease", "surface": {"type": "bspline", "degree": [3, 3], "knots_u": crease_u,
                                              "knots_v": BEZIER_KNOTS, "points": crease_pts}},
            {"name": "pole", "surface": {"type": "bspline", "degree": [3, 3], "knots_u": BEZIER_KNOTS,
                                         "knots_v": BEZIER_KNOTS, "points": pole_pts}},
        ],
    })


if __name__ == "__main__":
    main()
