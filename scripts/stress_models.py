#!/usr/bin/env python3
"""Random valid CAD models that aim at the geometry converters get wrong (issue 17), each meshed
by bubblemesh and checked against the exact B-rep by scripts/crosscheck.py: the generator that
finds the next failure class before a user does.

    .venv/bin/python scripts/stress_models.py [--count N] [--seed S] [--jobs J]
        [--bubblemesh BIN] [--jsonl OUT.jsonl] [--keep DIR] [--markdown OUT.md]
    .venv/bin/python scripts/stress_models.py --replay SEED:INDEX [--keep DIR]

Model i of seed S is built from `random.Random(f"{S}:{i}")` alone, so any model of a campaign
is rebuilt from its two numbers (`--replay`), whatever the jobs or count. The families
(`FAMILIES`), each a recipe of plain data so a failure can be printed, replayed and shrunk:

- `boolean`: a sphere, cone to an apex, frustum, cylinder, torus or box, cut, fused or
  intersected with one to three tools placed on its poles, apex, seam or rim at random angles,
  then filleted or chamfered along random edges; the whole turned to a random orientation;
- `revolve`: a profile with an arc that touches or crosses the axis, revolved by a random angle
  (poles on the axis, lemon and apple shapes, sectors with seam-side planes);
- `loft` / `sweep`: ruled and smooth lofts of circles, ellipses and rectangles; circles and
  rectangles swept along arcs and helices;
- `shell`: a boolean model with random faces removed (open shells, free edges);
- `assembly`: two to four such parts, some placed twice, under a named assembly (NAUO).

A model passes when bubblemesh exits 0 (every face `ok`), writes as many faces as the model
has (each part of an assembly counted once; as the file, where the file OpenCASCADE wrote
differs from the model and holds fewer), meshes within `--slow` seconds when that is given
(the campaign's 10 s: a hard face must cost seconds, not minutes; off by default, as CI times
nothing), and the cross-check passes (watertight
where the B-rep is closed, mesh -> exact within 1.05 E, exact -> mesh within 2 E, area and volume
within their bounds) at E = 1e-3 of the model's diagonal. Mesh -> exact may exceed 1.05 E by the
file's own gap where bubblemesh reports one (`max_boundary_gap`: edges off their faces, its
mesh follows the edges) and OpenCASCADE's edge tolerance shows it too (`file_gap`). Models that OpenCASCADE's own checker
finds invalid, or that it cannot build, are drawn again (counted as `redrawn`). A failing
`boolean` model is shrunk: tools, edge treatments and the final turn are dropped while it still
fails, and the smallest recipe is printed and kept (`--keep`) with its STEP file and report, for
a fixture in scripts/make_fixtures.py and a named test.

Writer styles (`--styles`, issue 33): OpenCASCADE's writer alone does not write what other
systems write, so each model can also be written
- `nurbs`: every surface and curve as a B-spline (BRepBuilderAPI_NurbsConvert);
- `split`: closed faces split at their seams (ShapeUpgrade_ShapeDivideClosed), so no face
  winds around a cylinder or sphere alone;
- `halves`: closed edges (a full circle at one vertex) split in two
  (ShapeUpgrade_ShapeDivideClosedEdges), as most writers have them;
- `fitted`: every edge's 3D curve that is not a B-spline fitted as one within `FIT` of the
  model's diagonal (GeomConvert_ApproxCurve), its PCURVEs kept: intersection curves as other
  systems write them, off the exact edge by up to the fit;
- `poles`: degenerate edges at poles and apexes written (OpenCASCADE writes none), each a
  B-spline of coincident control points over the edge's range, with its PCURVE;
- `nopcurves`: without PCURVEs (`write.surfacecurve.mode` 0): loops from 3D curves alone;
- `reversed`: every face bound written the other way (FACE_BOUND .F. over its loop reversed,
  each edge use turned), as several writers do;
- `coarse`: a declared uncertainty of 1e-2 of the model's size (files declare coarse ones);
- `inch`, `metre`: the numbers in inches or metres, the unit declared as such;
and `occ` is the writer as it is. A model's recipe is the same in every style; each style is
a check of its own (a row with `style`). A model is built, validated and sampled once for all
its styles (a `Model`); `--rotate K` checks each in `occ` and K - 1 of the others, in turn by
model index (the campaign of issue 33: 1,000 models times 5 styles).

Exit status 1 if any model failed. CI runs a bounded sample (tests/stress.rs); the long
campaign and its findings are in docs/validation.md ("Stress campaign").
"""
import argparse
import json
import math
import os
import pathlib
import random
import re
import subprocess
import sys
import tempfile
import time

HERE = pathlib.Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))

RELATIVE = 1e-3
# Failures of the CI sample (.ci/run: --seed 20261217 --count 40) that are open, and why. A
# known failure is reported and does not fail the run; one that passes does ("remove it"),
# so the list stays the truth.
KNOWN = {}
FAMILIES = ["boolean", "boolean", "boolean", "revolve", "loft", "sweep", "shell", "assembly"]


# ---- recipes: plain data drawn from the generator -----------------------------------------

def draw_primitive(rng, scale, kinds=("sphere", "apex_cone", "frustum", "cylinder", "torus", "box")):
    kind = rng.choice(kinds)
    s = scale * rng.uniform(0.6, 1.4)
    if kind == "sphere":
        return {"kind": kind, "r": s}
    if kind == "apex_cone":
        return {"kind": kind, "r": s, "h": s * rng.uniform(0.5, 3.0)}
    if kind == "frustum":
        return {"kind": kind, "r": s, "r2": s * rng.uniform(0.1, 0.9), "h": s * rng.uniform(0.5, 2.0)}
    if kind == "cylinder":
        return {"kind": kind, "r": s, "h": s * rng.uniform(0.3, 3.0)}
    if kind == "torus":
        return {"kind": kind, "R": s, "r": s * rng.uniform(0.15, 0.6)}
    return {"kind": kind, "a": s * rng.uniform(0.8, 2), "b": s * rng.uniform(0.8, 2), "c": s * rng.uniform(0.5, 2)}


def feature_points(p):
    """Points of a primitive (centred at the origin, axis +Z, seam in the +X half of the XZ
    plane, as OpenCASCADE builds them) where loops meet poles, apexes, seams and rims."""
    k = p["kind"]
    if k == "sphere":
        r = p["r"]
        return [(0, 0, r), (0, 0, -r), (r, 0, 0), (r * 0.7071, 0, r * 0.7071), (0, r, 0)]
    if k in ("apex_cone", "frustum", "cylinder"):
        r, h = p["r"], p["h"]
        top = (p["r2"] if k == "frustum" else 0.0 if k == "apex_cone" else r)
        return [(0, 0, h / 2), (0, 0, -h / 2), (r, 0, -h / 2), ((r + top) / 2, 0, 0), (top, 0, h / 2),
                (0, r, -h / 2)]
    if k == "torus":
        R, r = p["R"], p["r"]
        return [(R + r, 0, 0), (R - r, 0, 0), (R, 0, r), (R, 0, -r), (0, R + r, 0), (0, 0, 0)]
    a, b, c = p["a"], p["b"], p["c"]
    return [(a / 2, b / 2, c / 2), (a / 2, 0, 0), (0, 0, c / 2), (a / 2, b / 2, 0)]


def draw_turn(rng):
    return [rng.choice([0, 90, 180, rng.uniform(0, 360)]) for _ in range(3)]


def draw_boolean(rng, scale=10.0):
    base = draw_primitive(rng, scale)
    ops = []
    for _ in range(rng.randint(1, 3)):
        at = list(rng.choice(feature_points(base)))
        at = [x + rng.choice([0.0, rng.uniform(-0.2, 0.2) * scale]) for x in at]
        tool = draw_primitive(rng, scale * rng.uniform(0.25, 0.7))
        ops.append({"op": rng.choice(["cut", "cut", "fuse", "common"]), "tool": tool, "at": at,
                    "turn": draw_turn(rng)})
    if rng.random() < 0.5:
        ops.append({"op": rng.choice(["fillet", "chamfer"]), "size": scale * rng.uniform(0.03, 0.2),
                    "pick": rng.randrange(1 << 30), "share": rng.uniform(0.2, 1.0)})
    return {"family": "boolean", "base": base, "ops": ops, "turn": draw_turn(rng)}


def draw_revolve(rng, scale=10.0):
    # An arc from (0, z0) on the axis through (x1, z1) to (x2, z2), closed back to the axis
    # by straight lines: x2 = 0 puts both ends on the axis (two poles).
    z0 = -scale * rng.uniform(0.5, 1.0)
    x1, z1 = scale * rng.uniform(0.4, 1.2), scale * rng.uniform(-0.3, 0.3)
    x2 = rng.choice([0.0, scale * rng.uniform(0.1, 0.6)])
    z2 = scale * rng.uniform(0.5, 1.0)
    return {"family": "revolve", "arc": [[0.0, z0], [x1, z1], [x2, z2]],
            "angle": rng.choice([360.0, 360.0, rng.uniform(30, 350)]), "turn": draw_turn(rng)}


def draw_section(rng, scale):
    kind = rng.choice(["circle", "ellipse", "rectangle"])
    a = scale * rng.uniform(0.3, 1.0)
    return {"kind": kind, "a": a, "b": a * rng.uniform(0.4, 1.0), "spin": rng.uniform(0, 180)}


def draw_loft(rng, scale=10.0):
    n = rng.randint(2, 4)
    sections = [dict(draw_section(rng, scale), z=i * scale * rng.uniform(0.5, 1.5)) for i in range(n)]
    for i in range(1, n):
        sections[i]["z"] += sections[i - 1]["z"]
    if rng.random() < 0.7:  # lofts join like sections (mixed ones often make invalid solids)
        kind = sections[0]["kind"]
        for s in sections:
            s["kind"] = kind
    return {"family": "loft", "sections": sections, "ruled": rng.random() < 0.4, "turn": draw_turn(rng)}


def draw_sweep(rng, scale=10.0):
    path = rng.choice(["arc", "helix"])
    section = draw_section(rng, scale * 0.25)
    section["kind"] = rng.choice(["circle", "rectangle"])
    return {"family": "sweep", "path": path, "radius": scale * rng.uniform(0.8, 2.0),
            "angle": rng.uniform(30, 300), "pitch": scale * rng.uniform(0.8, 2.0),
            "turns": rng.uniform(0.5, 2.0), "section": section, "turn": draw_turn(rng)}


def draw_shell(rng, scale=10.0):
    model = draw_boolean(rng, scale)
    return {"family": "shell", "solid": model, "keep": rng.uniform(0.4, 0.9), "pick": rng.randrange(1 << 30)}


def draw_assembly(rng, scale=10.0):
    parts = []
    for i in range(rng.randint(2, 4)):
        part = rng.choice([draw_boolean, draw_revolve, draw_loft])(rng, scale)
        places = [[rng.uniform(-3, 3) * scale for _ in range(3)] for _ in range(rng.choice([1, 1, 2]))]
        parts.append({"name": f"part{i}", "model": part, "places": places, "turn": draw_turn(rng)})
    return {"family": "assembly", "parts": parts}


DRAW = {"boolean": draw_boolean, "revolve": draw_revolve, "loft": draw_loft, "sweep": draw_sweep,
        "shell": draw_shell, "assembly": draw_assembly}


def draw(seed, index, attempt):
    rng = random.Random(f"{seed}:{index}:{attempt}")
    family = rng.choice(FAMILIES)
    return DRAW[family](rng)


# ---- building a recipe with build123d ----------------------------------------------------

def build_primitive(bd, p):
    k = p["kind"]
    if k == "sphere":
        return bd.Sphere(p["r"])
    if k == "apex_cone":
        return bd.Cone(p["r"], 0, p["h"])
    if k == "frustum":
        return bd.Cone(p["r"], p["r2"], p["h"])
    if k == "cylinder":
        return bd.Cylinder(p["r"], p["h"])
    if k == "torus":
        return bd.Torus(p["R"], p["r"])
    return bd.Box(p["a"], p["b"], p["c"])


def turned(bd, shape, turn):
    return bd.Rot(*turn) * shape


def picked(items, pick, share):
    """A deterministic subset of `items` (at least one) chosen by the integer `pick`."""
    rng = random.Random(pick)
    chosen = [x for x in items if rng.random() < share]
    return chosen or [items[rng.randrange(len(items))]]


def build_boolean(bd, r):
    shape = build_primitive(bd, r["base"])
    for op in r["ops"]:
        if op["op"] in ("fillet", "chamfer"):
            edges = picked(list(shape.edges()), op["pick"], op["share"])
            f = bd.fillet if op["op"] == "fillet" else bd.chamfer
            shape = f(edges, op["size"])
            continue
        tool = bd.Pos(*op["at"]) * turned(bd, build_primitive(bd, op["tool"]), op["turn"])
        shape = {"cut": lambda a, b: a - b, "fuse": lambda a, b: a + b, "common": lambda a, b: a & b}[op["op"]](shape, tool)
    return turned(bd, shape, r["turn"])


def build_revolve(bd, r):
    (x0, z0), (x1, z1), (x2, z2) = r["arc"]
    pts = [bd.Vector(x0, 0, z0), bd.Vector(x1, 0, z1), bd.Vector(x2, 0, z2)]
    edges = [bd.Edge.make_three_point_arc(*pts)]
    if x2 > 0:
        edges.append(bd.Edge.make_line(pts[2], bd.Vector(0, 0, z2)))
    edges.append(bd.Edge.make_line(bd.Vector(0, 0, z2) if x2 > 0 else pts[2], pts[0]))
    face = bd.Face(bd.Wire(edges))
    return turned(bd, bd.revolve(face, bd.Axis.Z, r["angle"]), r["turn"])


def build_section(bd, s, plane):
    with bd.BuildSketch(plane) as sk:
        if s["kind"] == "circle":
            bd.Circle(s["a"])
        elif s["kind"] == "ellipse":
            bd.Ellipse(s["a"], s["b"], rotation=s["spin"])
        else:
            bd.Rectangle(s["a"] * 2, s["b"] * 2, rotation=s["spin"])
    return sk.sketch


def build_loft(bd, r):
    sections = [build_section(bd, s, bd.Plane.XY.offset(s["z"])) for s in r["sections"]]
    return turned(bd, bd.loft(sections, ruled=r["ruled"]), r["turn"])


def build_sweep(bd, r):
    if r["path"] == "arc":
        path = bd.Wire([bd.Edge.make_circle(r["radius"], start_angle=0, end_angle=r["angle"])])
    else:
        path = bd.Wire([bd.Edge.make_helix(r["pitch"], r["pitch"] * r["turns"], r["radius"])])
    start = path @ 0
    tangent = path % 0
    plane = bd.Plane(origin=start, z_dir=tangent)
    section = build_section(bd, r["section"], plane)
    return turned(bd, bd.sweep(section, path, is_frenet=r["path"] == "helix"), r["turn"])


def build_shell(bd, r):
    solid = build_boolean(bd, r["solid"])
    faces = list(solid.faces())
    kept = picked(faces, r["pick"], r["keep"])
    if len(kept) == len(faces):
        kept = kept[1:] or kept
    return bd.Shell(kept)


def build_assembly(bd, r):
    children = []
    for part in r["parts"]:
        shape = build(bd, part["model"])
        for j, at in enumerate(part["places"]):
            placed = bd.Pos(*at) * turned(bd, shape, part["turn"])
            placed.label = f"{part['name']}_{j}"
            children.append(placed)
    asm = bd.Compound(children=children)
    asm.label = "stress_assembly"
    return asm


def build(bd, recipe):
    return {"boolean": build_boolean, "revolve": build_revolve, "loft": build_loft,
            "sweep": build_sweep, "shell": build_shell, "assembly": build_assembly}[recipe["family"]](bd, recipe)


def distinct_faces(shape, recipe):
    """The built model's faces, each placed part's counted once (as a STEP file holds them):
    an assembly's first placement of each part (`build_assembly` labels it `<part>_0`)."""
    if recipe["family"] == "assembly":
        return sum(len(c.faces()) for c in shape.children if c.label.endswith("_0"))
    return len(shape.faces())


def valid(shape):
    """OpenCASCADE's own verdict on the shape, and whether it has any face at all."""
    from OCP.BRepCheck import BRepCheck_Analyzer
    if shape is None or shape.wrapped is None or not shape.faces():
        return False
    if len(shape.faces()) > 300:
        return False
    return BRepCheck_Analyzer(shape.wrapped).IsValid()


# ---- writer styles (issue 33) ----------------------------------------------------------

STYLES = ["occ", "nurbs", "split", "halves", "fitted", "poles", "nopcurves", "reversed", "coarse",
          "inch", "metre"]
SHAPE_STYLES = {"nurbs", "split", "halves", "fitted", "poles"}
# Styles whose shape OpenCASCADE's checker refuses by design: `poles` gives its degenerate
# edges a 3D curve of no length, which BRepCheck calls a bad edge (the file is what is meant).
UNCHECKED_STYLES = {"poles"}
# The file's numbers stay as written and the unit is declared as these: the model read is
# that much larger, and so is the reference it is checked against.
UNIT_FACTOR = {"inch": 25.4, "metre": 1000.0}
# `fitted`: how far an edge's fitted B-spline may be from its exact curve, of the model's
# diagonal (1e-3 of the diagonal is E: the file's edges then lie up to E off their faces,
# which bubblemesh must report as the file's gap).
FIT = 1e-4


def scaled(topods, factor):
    """A copy of an OpenCASCADE shape scaled about the origin."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Transform
    from OCP.gp import gp_Pnt, gp_Trsf
    t = gp_Trsf()
    t.SetScale(gp_Pnt(0, 0, 0), factor)
    return BRepBuilderAPI_Transform(topods, t, True).Shape()


def edges_of(topods):
    from OCP.TopAbs import TopAbs_EDGE
    from OCP.TopExp import TopExp_Explorer
    from OCP.TopoDS import TopoDS
    out, exp = [], TopExp_Explorer(topods, TopAbs_EDGE)
    while exp.More():
        out.append(TopoDS.Edge(exp.Current()))
        exp.Next()
    return out


def fitted_edges(topods, tolerance):
    """A copy whose edges' 3D curves that are not B-splines are B-splines fitted within
    `tolerance` (GeomConvert_ApproxCurve), their PCURVEs kept: the intersection and
    projection curves other systems write, off the exact edge by up to the fit."""
    from OCP.BRep import BRep_Builder, BRep_Tool
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Copy
    from OCP.Geom import Geom_BSplineCurve, Geom_TrimmedCurve
    from OCP.GeomAbs import GeomAbs_C2
    from OCP.GeomConvert import GeomConvert_ApproxCurve
    from OCP.TopLoc import TopLoc_Location
    copy = BRepBuilderAPI_Copy(topods, True).Shape()
    builder = BRep_Builder()
    for edge in edges_of(copy):
        if BRep_Tool.Degenerated_s(edge):
            continue
        loc = TopLoc_Location()
        first, last = BRep_Tool.Range_s(edge)
        curve = BRep_Tool.Curve_s(edge, loc, first, last)
        if curve is None or isinstance(curve, Geom_BSplineCurve):
            continue
        approx = GeomConvert_ApproxCurve(Geom_TrimmedCurve(curve, first, last), tolerance, GeomAbs_C2, 64, 8)
        if not approx.HasResult():
            continue
        fit = approx.Curve()
        builder.UpdateEdge(edge, fit, loc, max(BRep_Tool.Tolerance_s(edge), approx.MaxError()))
        builder.Range(edge, fit.FirstParameter(), fit.LastParameter(), True)
    return copy


# Per degenerate edge made real by `real_degenerate_edges`: its vertex and parameter range,
# which the text of a zero-radius CIRCLE does not carry and its B-spline must (its PCURVE runs
# over that range: a pole's edge spans the face's u range there).
DEGENERATE_RANGES = []


def real_degenerate_edges(topods):
    """A copy whose degenerate edges (a pole's, an apex's: OpenCASCADE writes none) are real
    edges of no length, a zero-radius circle at their vertex that `export_styled` writes as a
    B-spline of coincident poles over the edge's range: the edges I-DEAS, CATIA and others
    write there."""
    from OCP.BRep import BRep_Builder, BRep_Tool
    from OCP.BRepBuilderAPI import BRepBuilderAPI_Copy
    from OCP.Geom import Geom_Circle
    from OCP.TopExp import TopExp
    from OCP.gp import gp_Ax2, gp_Dir
    copy = BRepBuilderAPI_Copy(topods, True).Shape()
    builder = BRep_Builder()
    for edge in edges_of(copy):
        if not BRep_Tool.Degenerated_s(edge):
            continue
        first, last = BRep_Tool.Range_s(edge)
        at = BRep_Tool.Pnt_s(TopExp.FirstVertex_s(edge))
        DEGENERATE_RANGES.append(((at.X(), at.Y(), at.Z()), first, last))
        builder.UpdateEdge(edge, Geom_Circle(gp_Ax2(at, gp_Dir(0, 0, 1)), 0.0), 1e-7)
        builder.Range(edge, first, last)
        builder.Degenerated(edge, False)
    return copy


def styled_shape(bd, shape, style, diagonal):
    """The shape as the style has it before writing (the shape styles; the rest unchanged).
    An assembly keeps its structure: each distinct part is styled once, and placed where its
    placements were (a part placed twice is still one part in the file)."""
    if style not in SHAPE_STYLES:
        return shape
    if isinstance(shape, bd.Compound) and shape.children:
        from OCP.TopLoc import TopLoc_Location
        parts, children = [], []
        for child in shape.children:
            bare = child.wrapped.Located(TopLoc_Location())
            found = next((new for old, new in parts if old.IsPartner(bare)), None)
            if found is None:
                found = styled_topods(bare, style, diagonal)
                parts.append((bare, found))
            placed = bd.Shape.cast(found.Located(child.wrapped.Location()))
            placed.label = child.label
            children.append(placed)
        asm = bd.Compound(children=children)
        asm.label = shape.label
        return asm
    return bd.Shape.cast(styled_topods(shape.wrapped, style, diagonal))


def styled_topods(topods, style, diagonal):
    """One part (an OpenCASCADE shape) in a shape style."""
    from OCP.BRepCheck import BRepCheck_Analyzer
    if style == "nurbs":
        from OCP.BRepBuilderAPI import BRepBuilderAPI_NurbsConvert
        return BRepBuilderAPI_NurbsConvert(topods, True).Shape()
    if style == "split":
        from OCP.ShapeUpgrade import ShapeUpgrade_ShapeDivideClosed
        div = ShapeUpgrade_ShapeDivideClosed(topods)
        div.Perform()
        return div.Result()
    if style == "halves":
        # Closed edges (a full circle, one vertex) split in two, as most writers have them.
        from OCP.ShapeUpgrade import ShapeUpgrade_ShapeDivideClosedEdges
        from OCP.ShapeFix import ShapeFix_Shape
        div = ShapeUpgrade_ShapeDivideClosedEdges(topods)
        div.Perform()
        if BRepCheck_Analyzer(div.Result()).IsValid():
            return div.Result()
        # One model in 25 needs its wires' order fixed after the split (ShapeFix).
        fix = ShapeFix_Shape(div.Result())
        fix.Perform()
        return fix.Shape()
    if style == "fitted":
        return fitted_edges(topods, FIT * diagonal)
    return real_degenerate_edges(topods)


def coincident_pole_splines(text):
    """Each zero-radius CIRCLE (`real_degenerate_edges`) written as a degree-1 B-spline whose
    two poles are its centre, its knots the edge's range (found by its centre)."""
    centre = {m.group(1): m.group(2) for m in
              re.finditer(r"^#(\d+) = AXIS2_PLACEMENT_3D\('[^']*',#(\d+),", text, re.M)}
    points = {m.group(1): [float(x) for x in m.group(2).split(",")] for m in
              re.finditer(r"^#(\d+) = CARTESIAN_POINT\('[^']*',\(([^)]*)\)\);$", text, re.M)}

    def spline(m):
        at = centre[m.group(3)]
        xyz = points[at]
        _, first, last = min(DEGENERATE_RANGES, key=lambda r: math.dist(r[0], xyz))
        return (f"#{m.group(1)} = B_SPLINE_CURVE_WITH_KNOTS('{m.group(2)}',1,(#{at},#{at}),"
                f".UNSPECIFIED.,.F.,.F.,(2,2),({first!r},{last!r}),.UNSPECIFIED.);")
    return re.sub(r"^#(\d+) = CIRCLE\('([^']*)',#(\d+),0\.(?:E\+?0+)?\);$", spline, text, flags=re.M)


def export_styled(bd, shape, step, style, diagonal):
    """Writes `shape` to `step` in `style`; False if the writer fails."""
    factor = UNIT_FACTOR.get(style)
    if not bd.export_step(shape, str(step), timestamp="2026-01-01T00:00:00"):
        return False
    text = step.read_text()
    if style == "nopcurves":
        text = without_pcurves(text)
    elif style == "poles":
        text = coincident_pole_splines(text)
        DEGENERATE_RANGES.clear()
    elif style == "reversed":
        text = reversed_bounds(text)
    elif style == "coarse":
        text = re.sub(r"UNCERTAINTY_MEASURE_WITH_UNIT\(LENGTH_MEASURE\([^)]*\)",
                      f"UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE({1e-2 * diagonal:.6E})", text)
    elif factor:
        mm = "( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) )"
        if mm not in text:
            return False
        # Every context's length unit (OpenCASCADE writes one per representation).
        if style == "metre":
            text = text.replace(mm, "( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT($,.METRE.) )")
        else:
            text = text.replace(mm, "( CONVERSION_BASED_UNIT('INCH',#90001) LENGTH_UNIT() NAMED_UNIT(#90003) )")
            text = text.replace("\nENDSEC;\nEND-ISO", "\n#90001 = LENGTH_MEASURE_WITH_UNIT(LENGTH_MEASURE(25.4),#90002);\n"
                                "#90002 = " + mm + ";\n#90003 = DIMENSIONAL_EXPONENTS(1.,0.,0.,0.,0.,0.,0.);"
                                "\nENDSEC;\nEND-ISO", 1)
    step.write_text(text)
    return True


def without_pcurves(text):
    """The file as a writer without PCURVEs has it (what OpenCASCADE's `write.surfacecurve.mode`
    0 was for; its XCAF writer no longer reads that static): each SURFACE_CURVE and SEAM_CURVE
    associated with its surfaces instead of its PCURVEs, its master the 3D curve. The PCURVEs
    themselves are left unreferenced."""
    basis = {m.group(1): m.group(2) for m in
             re.finditer(r"^#(\d+) = PCURVE\('[^']*',#(\d+),#\d+\);$", text, re.M)}

    def fix(m):
        body = re.sub(r"#(\d+)", lambda r: f"#{basis.get(r.group(1), r.group(1))}", m.group(2))
        body = re.sub(r"\.PCURVE_S[12]\.", ".CURVE_3D.", body)
        return f"#{m.group(1)} = {body};"
    return re.sub(r"^#(\d+) = ((?:SURFACE_CURVE|SEAM_CURVE)\(.*?\));$", fix, text, flags=re.M | re.S)


def reversed_bounds(text):
    """Every FACE_BOUND / FACE_OUTER_BOUND turned round: its orientation flag flipped, its
    EDGE_LOOP's list reversed and each ORIENTED_EDGE in it turned: the same loop, written the
    other way. Loops whose oriented edges another loop shares are left as they are."""
    ents = {int(m.group(1)): m for m in re.finditer(r"^#(\d+) = (.*?);$", text, re.M | re.S)}
    body = {k: m.group(2) for k, m in ents.items()}
    uses = {}
    for k, b in body.items():
        if b.startswith("EDGE_LOOP"):
            for r in re.findall(r"#(\d+)", b):
                uses[int(r)] = uses.get(int(r), 0) + 1
    new = dict(body)
    for k, b in body.items():
        m = re.match(r"(FACE_OUTER_BOUND|FACE_BOUND)\('([^']*)',#(\d+),\.([TF])\.\)$", b, re.S)
        if not m:
            continue
        loop = int(m.group(3))
        lm = re.match(r"EDGE_LOOP\('([^']*)',\((.*)\)\)$", body.get(loop, ""), re.S)
        if not lm:
            continue
        refs = [int(r) for r in re.findall(r"#(\d+)", lm.group(2))]
        if any(uses.get(r, 0) != 1 or not body.get(r, "").startswith("ORIENTED_EDGE") for r in refs):
            continue
        for r in refs:
            new[r] = re.sub(r"\.([TF])\.\)$", lambda x: ".F.)" if x.group(1) == "T" else ".T.)", body[r].rstrip())
        new[loop] = f"EDGE_LOOP('{lm.group(1)}',({','.join(f'#{r}' for r in reversed(refs))}))"
        flag = "F" if m.group(4) == "T" else "T"
        new[k] = f"{m.group(1)}('{m.group(2)}',#{loop},.{flag}.)"
    out, last = [], 0
    for k in sorted(ents, key=lambda k: ents[k].start()):
        m = ents[k]
        out.append(text[last:m.start(2)])
        out.append(new[k])
        last = m.end(2)
    out.append(text[last:])
    return "".join(out)


# ---- meshing and checking one model -----------------------------------------------------

class Model:
    """A recipe built and validated once, and its reference sampled once (lazily), for every
    writer style it is checked in: the campaign's cost is per model, not per writing."""

    def __init__(self, bd, crosscheck, recipe, samples):
        self.recipe, self.crosscheck, self.samples = recipe, crosscheck, samples
        self.shape = build(bd, recipe)
        self.valid = valid(self.shape)
        self.e = RELATIVE * crosscheck.diagonal(self.shape.wrapped) if self.valid else None
        self._reference = None

    def reference(self):
        """The model as built, sampled at E; its mesh-sample generator reset, so each style's
        mesh is sampled as it would be alone (a `--replay` of one style sees the same)."""
        import numpy as np
        if self._reference is None:
            self._reference = self.crosscheck.Reference(self.shape.wrapped, self.e, self.samples, 1)
        self._reference.rng = np.random.default_rng(1)
        return self._reference


def prepared(bd, crosscheck, recipe, samples):
    """The recipe as a `Model`, or (None, reason) when it makes no valid model."""
    try:
        model = Model(bd, crosscheck, recipe, samples)
    except Exception as e:  # noqa: BLE001 (any construction failure: draw again)
        return None, f"build: {type(e).__name__}"
    return (model, None) if model.valid else (None, "invalid")


def check(bd, crosscheck, model, binary, workdir, name, threads, slow=0.0, style="occ"):
    """Exports `model` in the writer `style`, meshes and cross-checks it. Returns (outcome,
    failures); ("skip", reason) if OpenCASCADE cannot apply the style; (None, reason) if the
    plain writer fails (the recipe is drawn again)."""
    recipe, shape, samples = model.recipe, model.shape, model.samples
    # The model as built is the reference (OpenCASCADE's reading of its own file can differ:
    # stress 1:61, a sphere face read back with half again its area). A file in other units
    # holds the same numbers, so the model read is `factor` times larger: its mesh is scaled
    # back and judged against the one reference, at the one E.
    factor = UNIT_FACTOR.get(style, 1.0)
    e = model.e
    step = workdir / f"{name}.step"
    # A style OpenCASCADE cannot apply to this model skips the writing (the recipe is the
    # same in every style: it is not drawn again).
    try:
        written = styled_shape(bd, shape, style, e / RELATIVE)
        if written is not shape and style not in UNCHECKED_STYLES and not valid(written):
            return "skip", f"invalid in style {style}"
        exported = export_styled(bd, written, step, style, e / RELATIVE)
    except Exception as x:  # noqa: BLE001 (OpenCASCADE's converters failing)
        return "skip", f"style {style}: {type(x).__name__}"
    if not exported:
        return None if style == "occ" else "skip", "export"
    if written is not shape:
        # The faces the file holds are the styled shape's (a split closed face is two).
        shape = written
    out, report = workdir / f"{name}.glb", workdir / f"{name}.json"
    start = time.perf_counter()
    run = subprocess.run([binary, "mesh", str(step), "-o", str(out), "-t", repr(e * factor), "-q",
                          "--allow-degraded", "--report", str(report), "--threads", str(threads),
                          "--timeout", "120"],
                         capture_output=True, text=True)
    seconds = time.perf_counter() - start
    outcome = {"tolerance": e * factor, "seconds": round(seconds, 3), "exit": run.returncode}
    failures = []
    if run.returncode != 0 or not report.exists():
        failures.append(f"exit {run.returncode}: {run.stderr.strip()[:300]}")
        return outcome, failures
    rep = json.loads(report.read_text())[0]
    outcome.update(faces=rep["faces"], triangles=rep["triangles"], status=rep["status"],
                   chord_ratio=rep["chord_ratio"])
    if rep["status"] != "ok":
        reasons = sorted({f.get("reason", f["status"]) for f in rep.get("face_reports", [])
                          if f["status"] != "ok"})
        failures.append(f"{rep['status']}: {rep['faces_degraded']} degraded, {rep['faces_failed']} failed"
                        + (f" ({'; '.join(r[:160] for r in reasons[:3])})" if reasons else ""))
    faces = distinct_faces(shape, recipe)
    if slow and seconds > slow:
        failures.append(f"slow: {seconds:.1f} s")
    if not out.exists():
        return outcome, failures + ["no output written"]
    ref = model.reference()
    p, *rest = crosscheck.read_mesh(out)
    mesh = (p / factor, *rest)
    gap = {"max_boundary_gap": rep.get("max_boundary_gap", 0.0) / factor}
    figures = crosscheck.evaluate(ref, *mesh)
    if figures["failures"]:
        # OpenCASCADE's writer can lose what its shape holds (stress 1:78: a revolved
        # arc written as the whole circle's revolution, bounded by a vertex loop alone):
        # a mesh of what the file says is right. Judged then against OpenCASCADE's
        # reading of the file, and counted apart (`roundtrip`).
        reread = crosscheck.read_reference(step, e * factor)
        if factor != 1.0:
            reread = scaled(reread, 1.0 / factor)
        again = crosscheck.Reference(reread, e, samples, 1)
        # The file can differ from the model by less than `file_differs` sees and still by
        # more than E (stress 20261224:775, an assembly: 2.36 E from the model as built, 0.93 E
        # from the file as OpenCASCADE reads it): a mesh that matches the file is right.
        as_read = crosscheck.evaluate(again, *mesh)
        if file_differs(ref.facts, again.facts) or not as_read["failures"]:
            outcome["roundtrip"] = {"built_area": ref.facts["area"], "file_area": again.facts["area"]}
            # The file is then what is meshed: its faces, as OpenCASCADE reads them
            # (stress 4:733: the writer wrote 10 of the model's 11), unless that reading
            # splits a face the file holds whole.
            if recipe["family"] != "assembly":
                faces = min(faces, again.facts["faces"])
            figures = as_read
            if figures["failures"] and recipe["family"] == "assembly":
                figures = judge_bodies(crosscheck, model.shape.wrapped, reread, mesh, e, samples, outcome)
    outcome["mesh_to_exact_ratio"] = round(figures["mesh_to_exact"]["max"] / e, 4)
    # A face split at its seam (`model::split`: its loops could not be used as they are) is
    # reported as its pieces: the file's faces are those that are no other's piece.
    read_faces = rep["faces"] - sum(1 for f in rep.get("face_reports", []) if "piece_of" in f)
    if read_faces != faces:
        failures.append(f"faces: {read_faces} against the model's {faces}")
    failures += excuse_file_gap(figures, gap, ref.facts, e, outcome)
    return outcome, failures


def solids_of(shape):
    from OCP.TopAbs import TopAbs_SOLID
    from OCP.TopExp import TopExp_Explorer
    out, exp = [], TopExp_Explorer(shape, TopAbs_SOLID)
    while exp.More():
        out.append(exp.Current())
        exp.Next()
    return out


def judge_bodies(crosscheck, built, read, mesh, e, samples, outcome):
    """An assembly's figures body by body, each mesh body judged against its solid in the
    model as built and, if it fails there, in OpenCASCADE's reading of the file. Writer and
    reader can each be the one that is wrong, in one file: stress 3:207 has a part revolved
    as its whole circle by the writer (the file says so, bubblemesh meshes it, the model
    lacks it) and a 345-degree revolution that the reader takes as its 15-degree complement
    (the loop's sense says 345, as built and meshed). A body passes if it matches either;
    counted apart (`per_body`). The figures returned are the worst body's."""
    from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
    from OCP.BRepExtrema import BRepExtrema_DistShapeShape
    from OCP.gp import gp_Pnt
    import numpy as np
    p, t, body = mesh
    groups = [solids_of(built), solids_of(read)]
    worst, judged = None, []
    for b in np.unique(body):
        keep = body == b
        index = np.cumsum(keep) - 1
        tris = t[np.all(keep[t], axis=1)]
        sub = (p[keep], index[tris])
        probe = sub[0][:: max(1, len(sub[0]) // 16)]
        figures = None
        for which, solids in zip(("built", "file"), groups):
            if not solids:
                continue

            def misfit(solid):
                return sum(BRepExtrema_DistShapeShape(
                    BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, x))).Vertex(), solid).Value()
                    for x in probe)
            solid = min(solids, key=misfit)
            ref = crosscheck.Reference(solid, e, max(2000, samples // len(solids)), 1)
            figures = crosscheck.evaluate(ref, *sub)
            if not figures["failures"]:
                judged.append(which)
                break
        else:
            judged.append("neither")
        # The first failing body, else the farthest.
        rank = (bool(figures["failures"]), figures["mesh_to_exact"]["max"])
        if worst is None or (not worst["failures"]
                             and rank > (False, worst["mesh_to_exact"]["max"])):
            worst = figures
    outcome["per_body"] = judged
    return worst


def excuse_file_gap(figures, rep, facts, e, outcome):
    """The checks' failures, less the distances that the file's own gap explains: bubblemesh
    reports edges up to `max_boundary_gap` off their faces (OpenCASCADE's approximate chamfer
    and fillet faces, stress 2:484: 0.11 mm at 0.037 mm) or vertices that far from where their
    edges end (a fillet's corners, 3:234: 0.55 mm), its mesh follows the edges and vertices
    there, and OpenCASCADE's own edge or vertex tolerance must show that gap too. Excused:
    mesh -> exact up to 1.05 E plus the gap, exact -> mesh up to 2 E plus the gap (the faces
    end short of the vertex they are meshed to). Counted apart (`file_gap`)."""
    gap = rep.get("max_boundary_gap", 0.0)
    shown = max(facts["edge_tolerance"], facts.get("vertex_tolerance", 0.0))
    backed = gap > 0.0 and shown >= 0.9 * gap
    checks = {"mesh -> exact": (figures["mesh_to_exact"]["max"], 1.05 * e + gap),
              "exact -> mesh": (figures["exact_to_mesh"]["max"], 2.0 * e + gap)}
    excused = [k for k, (d, limit) in checks.items() if backed and d <= limit]
    if not any(f.startswith(k) for f in figures["failures"] for k in excused):
        return figures["failures"]
    outcome["file_gap"] = {"boundary_gap": gap, "edge_tolerance": facts["edge_tolerance"],
                           "vertex_tolerance": facts.get("vertex_tolerance", 0.0)}
    return [f for f in figures["failures"] if not any(f.startswith(k) for k in excused)]


def file_differs(built, read):
    """The file OpenCASCADE wrote says something else than the model it wrote: the face
    counts differ, or some face's area differs by more than 1e-3 of it (stress 2:981: two
    small B-spline faces 2% larger in the file, the whole model's area within 2e-4)."""
    if len(built["face_areas"]) != len(read["face_areas"]):
        return True
    return any(abs(a - b) > 1e-3 * max(a, b) for a, b in
               zip(sorted(built["face_areas"]), sorted(read["face_areas"])))


def shrink(bd, crosscheck, recipe, failures, binary, workdir, samples, threads, slow=0.0, style="occ"):
    """The smallest `boolean` recipe (fewer ops, no turn) that still fails in the same first
    way: one op or the turn dropped at a time, while the failure stays."""
    if recipe["family"] != "boolean":
        return recipe
    key = failures[0].split(":")[0]
    best = recipe
    changed = True
    while changed:
        changed = False
        candidates = [dict(best, ops=best["ops"][:i] + best["ops"][i + 1:]) for i in range(len(best["ops"]))]
        if any(best["turn"]):
            candidates.append(dict(best, turn=[0, 0, 0]))
        for c in candidates:
            model, _ = prepared(bd, crosscheck, c, samples)
            if model is None:
                continue
            outcome, f = check(bd, crosscheck, model, binary, workdir, "shrink", threads, slow, style)
            if outcome not in (None, "skip") and f and f[0].split(":")[0] == key:
                best, changed = c, True
                break
    return best


def worker(task):
    """One model (drawn again while it is invalid) checked in every style of the task: a row
    per style, in the task's order."""
    seed, index, binary, keep, samples, threads, do_shrink, slow, styles = task
    import build123d as bd
    import crosscheck
    with tempfile.TemporaryDirectory() as tmp:
        workdir = pathlib.Path(tmp)
        redrawn = []
        for attempt in range(20):
            recipe = draw(seed, index, attempt)
            model, reason = prepared(bd, crosscheck, recipe, samples)
            if model is None:
                redrawn.append(reason)
                continue
            rows = [one_style(bd, crosscheck, model, style, task, attempt, redrawn, workdir) for style in styles]
            if all(r is not None for r in rows):
                return rows
            redrawn.append("export")
        return [{"seed": seed, "index": index, "style": style, "family": None, "redrawn": len(redrawn),
                 "pass": None} for style in styles]


def one_style(bd, crosscheck, model, style, task, attempt, redrawn, workdir):
    """The row of one model in one writer style (None: the plain writer failed, draw again);
    a failure shrunk and kept as the task asks."""
    seed, index, binary, keep, samples, threads, do_shrink, slow, _ = task
    recipe = model.recipe
    outcome, failures = check(bd, crosscheck, model, binary, workdir, "model", threads, slow, style)
    if outcome is None:
        return None
    if outcome == "skip":
        return {"seed": seed, "index": index, "style": style, "family": None, "redrawn": len(redrawn),
                "pass": None, "style_skipped": failures}
    row = {"seed": seed, "index": index, "style": style, "attempt": attempt, "family": recipe["family"],
           "redrawn": len(redrawn), **outcome, "failures": failures, "pass": not failures}
    if failures:
        row["recipe"] = recipe
        if keep:
            dest = pathlib.Path(keep)
            dest.mkdir(parents=True, exist_ok=True)
            stem = f"stress_{seed}_{index}" + ("" if style == "occ" else f"_{style}")
            for suffix in (".step", ".json", ".glb"):
                src = workdir / f"model{suffix}"
                if src.exists():
                    (dest / f"{stem}{suffix if suffix != '.json' else '.report.json'}").write_bytes(src.read_bytes())
        if do_shrink:
            small = shrink(bd, crosscheck, recipe, failures, binary, workdir, samples, threads, slow, style)
            if small is not recipe:
                row["shrunk"] = small
        if keep:
            (pathlib.Path(keep) / f"{stem}.recipe.json").write_text(json.dumps(row, indent=1) + "\n")
    return row


def forked(tasks, jobs, limit):
    """`worker` over `tasks` in forked children, at most `jobs` at a time, yielding each task's
    rows in task order. A child still running after `limit` seconds, and a quarter of that
    for each style after the first (building and sampling the reference are once per model;
    OpenCASCADE
    itself can take minutes: BRepMesh in the reference's sampling, a boolean) is killed and its
    model counted apart (`harness_timeout`), not as bubblemesh's failure: bubblemesh's own time
    is bounded by the `--timeout` it is given. Forking after build123d is imported costs no
    import."""
    import multiprocessing
    import build123d  # noqa: F401  (imported once, before the forks)
    import crosscheck  # noqa: F401
    ctx = multiprocessing.get_context("fork")
    pending = list(enumerate(tasks))
    running = {}
    done = {}
    following = 0

    def lost(task, **why):
        return [{"seed": task[0], "index": task[1], "style": style, "family": None, "redrawn": 0,
                 "pass": None, **why} for style in task[-1]]
    while pending or running:
        while pending and len(running) < jobs:
            k, task = pending.pop(0)
            recv, send = ctx.Pipe(duplex=False)
            child = ctx.Process(target=lambda t=task, c=send: c.send(worker(t)))
            child.start()
            send.close()
            running[k] = (child, recv, time.monotonic(), task)
        for k, (child, recv, started, task) in list(running.items()):
            if recv.poll(0.05):
                try:
                    done[k] = recv.recv()
                except EOFError:
                    done[k] = lost(task, harness_error=f"child exited {child.exitcode}")
                child.join()
                del running[k]
            elif not child.is_alive():
                child.join()
                done[k] = lost(task, harness_error=f"child exited {child.exitcode}")
                del running[k]
            elif time.monotonic() - started > limit * (0.75 + 0.25 * len(task[-1])):
                child.kill()
                child.join()
                done[k] = lost(task, harness_timeout=limit * (0.75 + 0.25 * len(task[-1])))
                del running[k]
        while following in done:
            yield from done.pop(following)
            following += 1


def markdown(rows, seconds):
    families = sorted({r["family"] for r in rows if r["family"]})
    lines = ["| family | models | passed | failed | redrawn (invalid) | file differs from model | median s | max s | triangles |",
             "|---|---:|---:|---:|---:|---:|---:|---:|---:|"]
    for fam in families + ["all"]:
        rs = [r for r in rows if r["family"] and (fam == "all" or r["family"] == fam)]
        secs = sorted(r["seconds"] for r in rs)
        lines.append(f"| {fam} | {len(rs)} | {sum(r['pass'] for r in rs)} | {sum(not r['pass'] for r in rs)} | "
                     f"{sum(r['redrawn'] for r in rs)} | {sum('roundtrip' in r for r in rs)} | {secs[len(secs) // 2]:.2f} | {secs[-1]:.2f} | "
                     f"{sum(r.get('triangles', 0) for r in rs)} |")
    styles = sorted({r.get("style", "occ") for r in rows if r["family"]})
    if len(styles) > 1:
        lines += ["", "| writer style | writings | passed | failed | failure rate |", "|---|---:|---:|---:|---:|"]
        for st in styles + ["all"]:
            rs = [r for r in rows if r["family"] and (st == "all" or r.get("style", "occ") == st)]
            bad = sum(not r["pass"] for r in rs)
            lines.append(f"| {st} | {len(rs)} | {len(rs) - bad} | {bad} | {100 * bad / max(len(rs), 1):.2f}% |")
    lost = [r for r in rows if r["pass"] is None and "style_skipped" not in r]
    skipped = [r for r in rows if "style_skipped" in r]
    wall = "" if seconds is None else f"Wall time {seconds:.0f} s. "
    lines += ["", wall + "Models lost to the harness (OpenCASCADE building or "
              f"sampling the reference past the time limit, or crashing; not bubblemesh): {len(lost)}"
              + (f" ({', '.join(str(r['seed']) + ':' + str(r['index']) for r in lost)})" if lost else "") + "."
              + (f" Writings skipped because OpenCASCADE could not apply the style: {len(skipped)}"
                 f" ({', '.join(str(r['seed']) + ':' + str(r['index']) + ':' + r['style'] for r in skipped)})."
                 if skipped else "")]
    fails = [r for r in rows if r["family"] and not r["pass"]]
    if fails:
        lines += ["", "| model | style | family | first failure |", "|---|---|---|---|"]
        lines += [f"| {r['seed']}:{r['index']} | {r.get('style', 'occ')} | {r['family']} | {r['failures'][0][:120]} |"
                  for r in fails]
    return "\n".join(lines) + "\n"


def rotated(styles, index, k):
    """Model `index`'s styles under `--rotate k`: `occ` (when asked for) and the next k - 1
    of the others, in turn."""
    if k <= 0 or k >= len(styles):
        return styles
    first = [s for s in styles if s == "occ"]
    rest = [s for s in styles if s != "occ"]
    want = k - len(first)
    return first + [rest[(index * want + j) % len(rest)] for j in range(want)]


def check_recipe(recipe, args):
    """One recipe built, kept as `recipe.step` (with its mesh and report) and checked."""
    import build123d as bd
    import crosscheck
    recipe = recipe.get("shrunk", recipe.get("recipe", recipe))
    dest = pathlib.Path(args.keep or ".")
    dest.mkdir(parents=True, exist_ok=True)
    model, reason = prepared(bd, crosscheck, recipe, args.samples)
    if model is None:
        print(f"the recipe makes no valid model ({reason})")
        return 1
    outcome, failures = check(bd, crosscheck, model, args.bubblemesh, dest, "recipe", 2)
    print(json.dumps({"outcome": outcome, "failures": failures}, indent=1))
    return 1 if failures or outcome is None else 0


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--count", type=int, default=20)
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--start", type=int, default=0, help="first model index")
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--bubblemesh", default=str(ROOT / "target" / "release" / "bubblemesh"))
    ap.add_argument("--samples", type=int, default=4000, help="exact-surface samples per model")
    ap.add_argument("--jsonl", help="append one JSON line per model here")
    ap.add_argument("--keep", help="keep each failing model's STEP, report, mesh and recipe here")
    ap.add_argument("--markdown", help="write the campaign's table here")
    ap.add_argument("--no-shrink", action="store_true")
    ap.add_argument("--harness-limit", type=float, default=300.0,
                    help="seconds one model may take in all (building, meshing, checking; a quarter "
                    "more per style after the first) before its child is killed and the model "
                    "counted as a harness timeout (default 300)")
    ap.add_argument("--slow", type=float, default=0.0,
                    help="fail a model whose meshing takes longer than this many seconds (0: no limit)")
    ap.add_argument("--styles", default="occ",
                    help=f"writer styles, comma-separated, each model checked in each: {','.join(STYLES)} "
                    "or all (default occ)")
    ap.add_argument("--rotate", type=int, default=0, metavar="K",
                    help="check each model in K of the --styles only: `occ` and K-1 of the others, "
                    "taken in turn by model index, so every style gets its share (0: all of them)")
    ap.add_argument("--replay", help="SEED:INDEX[:STYLE]: rebuild and check one model")
    ap.add_argument("--summarize", nargs="+", metavar="JSONL",
                    help="write --markdown (or print) the table of the rows in these --jsonl files "
                    "(a campaign run in parts), meshing nothing")
    ap.add_argument("--recipe", help="a recipe (JSON, as a failure prints it): write its STEP "
                    "file to --keep (default .) and check it")
    args = ap.parse_args(argv)
    if args.summarize:
        rows = [json.loads(line) for f in args.summarize for line in open(f) if line.strip()]
        body = markdown(rows, None)
        if args.markdown:
            import benchdoc
            benchdoc.write(args.markdown, "Stress campaign",
                           "scripts/stress_models.py --summarize " + " ".join(args.summarize), body)
        print(body, end="")
        return 0
    if args.recipe:
        return check_recipe(json.loads(pathlib.Path(args.recipe).read_text()), args)
    threads = 1 if args.jobs > 1 else 2
    styles = STYLES if args.styles == "all" else args.styles.split(",")
    unknown = [x for x in styles if x not in STYLES]
    if unknown:
        ap.error(f"unknown styles {unknown}: choose from {STYLES}")
    if args.replay:
        seed, index, *style = args.replay.split(":")
        tasks = [(int(seed), int(index), args.bubblemesh, args.keep, args.samples, threads,
                  not args.no_shrink, args.slow, style or ["occ"])]
    else:
        tasks = [(args.seed, i, args.bubblemesh, args.keep, args.samples, threads, not args.no_shrink,
                  args.slow, rotated(styles, i, args.rotate)) for i in range(args.start, args.start + args.count)]
    start = time.perf_counter()
    rows = []
    sink = open(args.jsonl, "a") if args.jsonl else None
    results = forked(tasks, args.jobs, args.harness_limit)
    for row in results:
        rows.append(row)
        if sink:
            sink.write(json.dumps(row) + "\n")
            sink.flush()
        mark = ("time" if "harness_timeout" in row else "skip") if row["pass"] is None else "ok  " if row["pass"] else "FAIL"
        detail = "" if row["pass"] is not False else "  " + "; ".join(row["failures"])
        print(f"{mark} {row['seed']}:{row['index']}:{row['style']} {row['family'] or '-'} "
              f"{row.get('seconds', 0):.2f} s {row.get('triangles', 0)} triangles{detail}", flush=True)
        if row["pass"] is False and "shrunk" in row:
            print("     shrunk to " + json.dumps(row["shrunk"]), flush=True)
    seconds = time.perf_counter() - start
    done = [r for r in rows if r["family"]]
    failed = []
    for r in done:
        key = f"{r['seed']}:{r['index']}" + ("" if r["style"] == "occ" else f":{r['style']}")
        if key in KNOWN and not r["pass"]:
            print(f"known {key}: {KNOWN[key]}")
        elif key in KNOWN:
            print(f"FAIL {key} is in KNOWN but passes now: remove it from KNOWN")
            failed.append(r)
        elif not r["pass"]:
            failed.append(r)
    harness = [r for r in rows if r["pass"] is None]
    print(f"{len(done)} model writings ({len(styles)} styles), {len(failed)} failed, "
          f"{sum(r['redrawn'] for r in rows)} redrawn, "
          f"{len(harness)} lost to the harness (OpenCASCADE over its time limit or crashed), {seconds:.0f} s")
    if args.markdown:
        import benchdoc
        benchdoc.write(args.markdown, "Stress campaign",
                       f"scripts/stress_models.py --count {args.count} --seed {args.seed} --start {args.start}"
                       f" --styles {args.styles}",
                       markdown(rows, seconds))
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
