#!/usr/bin/env python3
"""Writes the project's STEP fixtures with build123d (OpenCASCADE), and fixtures/MANIFEST.tsv
with what OpenCASCADE itself reads back from each file (faces by surface type, solids, shells),
so the Rust tests compare bubblemesh's reader with OpenCASCADE's on files we own.

Run after scripts/setup-python.sh:  .venv/bin/python scripts/make_fixtures.py
The output is deterministic (fixed timestamp), so re-running it changes nothing.
"""
import pathlib
import re
import sys

sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))

import build123d as bd
from OCP.BRepAdaptor import BRepAdaptor_Surface
from OCP.GeomAbs import (GeomAbs_BSplineSurface, GeomAbs_Cone, GeomAbs_Cylinder, GeomAbs_Plane,
                         GeomAbs_Sphere, GeomAbs_SurfaceOfExtrusion, GeomAbs_SurfaceOfRevolution,
                         GeomAbs_Torus, GeomAbs_OffsetSurface, GeomAbs_BezierSurface)

OUT = pathlib.Path(__file__).resolve().parent.parent / "fixtures"
STAMP = "2026-01-01T00:00:00"

KINDS = {
    GeomAbs_Plane: "plane", GeomAbs_Cylinder: "cylinder", GeomAbs_Cone: "cone",
    GeomAbs_Sphere: "sphere", GeomAbs_Torus: "torus", GeomAbs_BSplineSurface: "bspline",
    GeomAbs_BezierSurface: "bspline", GeomAbs_SurfaceOfRevolution: "revolution",
    GeomAbs_SurfaceOfExtrusion: "extrusion", GeomAbs_OffsetSurface: "offset",
}


def holed_plate():
    """A plate with two through holes: planar faces with holes, cylinders with seams."""
    plate = bd.Box(60, 40, 8)
    plate -= bd.Pos(-15, 0, 0) * bd.Cylinder(6, 8)
    plate -= bd.Pos(15, 0, 0) * bd.Cylinder(4, 8)
    return plate


def sphere():
    """A full sphere: one face with a seam and two poles."""
    return bd.Sphere(12)


def torus():
    """A full torus: doubly periodic, one face."""
    return bd.Torus(20, 5)


def cone():
    """A cone to a point: a pole at the apex."""
    return bd.Cone(10, 0, 25)


def fillet_box():
    """A box with filleted edges: cylinders, spheres at the corners, tori nowhere; many seams."""
    return bd.fillet(bd.Box(30, 20, 10).edges(), 3)


def lofted():
    """A lofted solid: B-spline side faces."""
    with bd.BuildPart() as p:
        with bd.BuildSketch():
            bd.Circle(10)
        with bd.BuildSketch(bd.Plane.XY.offset(20)):
            bd.Rectangle(12, 8)
        with bd.BuildSketch(bd.Plane.XY.offset(35)):
            bd.Circle(5)
        bd.loft()
    return p.part


def open_shell():
    """One B-spline face alone (an open shell / loose face)."""
    pts = [[(x * 10, y * 10, 3 * ((x - 1.5) ** 2 - (y - 1.5) ** 2) / 2) for y in range(4)] for x in range(4)]
    return bd.Face.make_surface_from_array_of_points(pts)


def assembly():
    """Two placed instances of one part (and a second part): NAUO + placements."""
    pin = bd.Cylinder(3, 20)
    pin.label = "pin"
    base = bd.Box(40, 20, 5)
    base.label = "base"
    a = bd.Pos(-10, 0, 10) * pin
    a.label = "pin_left"
    b = bd.Pos(10, 0, 10) * bd.Rot(0, 0, 30) * pin
    b.label = "pin_right"
    asm = bd.Compound(children=[base, a, b])
    asm.label = "pinned_base"
    return asm


def sliver_step():
    """A box with a 0.004 mm high step on top: four sliver faces 0.004 mm wide and eight edges
    0.004 mm long, far below any tolerance used (issue 9's short edges and slivers)."""
    return bd.Box(20, 20, 10) + bd.Pos(2.5, 0, 5.002) * bd.Box(10, 10, 0.004)


# Failures found by scripts/stress_models.py, kept as the recipes its shrinker printed (built
# by stress_models.build, so the numbers are the very ones that failed).
STRESS_SPHERE_POLE_INSIDE = {  # stress 1:49
    "family": "boolean",
    "base": {"kind": "frustum", "r": 9.504968228290547, "r2": 1.963453954386589, "h": 12.4500471530595},
    "ops": [{"op": "fuse", "tool": {"kind": "sphere", "r": 3.3268107887172413},
             "at": [0.0, 9.504968228290547, -6.22502357652975], "turn": [0, 90, 101.3300423302053]}],
    "turn": [0, 0, 0]}
STRESS_COINCIDING_CHORDS = {  # stress 1:184
    "family": "boolean",
    "base": {"kind": "torus", "R": 6.305054867996126, "r": 2.5892871265176813},
    "ops": [{"op": "fuse", "tool": {"kind": "frustum", "r": 4.19677644775642, "r2": 3.1591575792837947,
                                    "h": 7.315239476870534},
             "at": [-1.371595706104216, 0.0, -0.6756708964306113], "turn": [33.69616615156319, 180, 0]},
            {"op": "cut", "tool": {"kind": "box", "a": 8.322217696759283, "b": 6.711004081535068,
                                   "c": 7.881654408712405},
             "at": [-0.5659818316213547, -1.9988667900956991, 1.3490127687619742],
             "turn": [180, 48.93621933427447, 123.3816554043447]}],
    "turn": [0, 0, 0]}

STRESS_POLE_CHORDS = {  # stress 2:396
    "family": "boolean",
    "base": {"kind": "box", "a": 14.019236727169606, "b": 14.083756843889716, "c": 10.257308823270474},
    "ops": [{"op": "fuse", "tool": {"kind": "sphere", "r": 3.1466187441366853},
             "at": [7.30127504004164, 7.041878421944858, 5.128654411635237], "turn": [180, 180, 90]},
            {"op": "common", "tool": {"kind": "sphere", "r": 4.257172251609235},
             "at": [7.009618363584803, 6.986554361452375, -0.17655436868914354],
             "turn": [180, 90, 51.765754675432504]}],
    "turn": [0, 0, 0]}

STRESS_REVOLVED_ARC_POLES = {  # stress 2:602
    "family": "revolve",
    "arc": [[0.0, -9.47407091746268], [5.475024187162303, 0.8295668808539275], [0.0, 9.821029137018042]],
    "angle": 265.96352123499764, "turn": [180, 180, 180]}

STRESS_WHOLE_REVOLUTION = {  # stress 2:321
    "family": "revolve",
    "arc": [[0.0, -6.695222785793464], [6.472588036951215, -0.4569102902496147], [0.0, 7.375542615648351]],
    "angle": 360.0, "turn": [180, 0, 16.06224114593789]}

STRESS_HYPERBOLA_EDGES = {  # stress 2:603, shrunk
    "family": "boolean",
    "base": {"kind": "cylinder", "r": 9.294347330536691, "h": 9.633055772665415},
    "ops": [{"op": "cut", "tool": {"kind": "frustum", "r": 2.7738983676997018, "r2": 2.14318580696327,
                                   "h": 5.272108613445162},
             "at": [9.470442496135844, 0.0, 4.8165278863327075], "turn": [180, 90, 180]},
            {"op": "common", "tool": {"kind": "frustum", "r": 5.9686159629489515, "r2": 1.3083841982727176,
                                      "h": 10.659793428941478},
             "at": [10.044345476350038, -0.6946998845989607, 4.8165278863327075],
             "turn": [32.16517024646022, 180, 90]}],
    "turn": [0, 0, 0]}

STRESS_REVOLVED_ARC_SHEETS = {  # stress 3:701, its second part
    "family": "revolve",
    "arc": [[0.0, -6.914917286869393], [7.712167660404083, 2.1777649993132546],
            [3.9317742173677583, 7.578286219089014]],
    "angle": 222.27625233121108, "turn": [90, 90, 0]}

STRESS_PINCHED_LOFT = {  # stress 3:962, its third part
    "family": "loft",
    "sections": [{"kind": "circle", "a": 8.964996737107525, "b": 6.492586998804223, "spin": 91.23822521064001, "z": 0.0},
                 {"kind": "circle", "a": 8.914247577154164, "b": 8.093091657719508, "spin": 106.24845871757017,
                  "z": 6.136517343300396},
                 {"kind": "circle", "a": 3.045003572056096, "b": 1.8274698306375048, "spin": 123.07396662327712,
                  "z": 34.86243818819561},
                 {"kind": "circle", "a": 3.1144885142942242, "b": 3.089422677453479, "spin": 98.579708399509,
                  "z": 76.44691632703831}],
    "ruled": False, "turn": [230.56481781120638, 90, 90]}

STRESS_SEAM_VERTEX_TWINS = {  # stress 3:902
    "family": "boolean",
    "base": {"kind": "cylinder", "r": 13.120682602194654, "h": 24.479393535163343},
    "ops": [{"op": "fuse", "tool": {"kind": "sphere", "r": 2.9206961513089067},
             "at": [13.120682602194654, 0.8251039015197964, 12.239696767581671], "turn": [180, 180, 90]},
            {"op": "cut", "tool": {"kind": "frustum", "r": 4.690344253913696, "r2": 1.9755458867478457,
                                   "h": 7.506430513333747},
             "at": [-1.592916867505331, 13.120682602194654, -10.527772999477744], "turn": [180, 241.7753231549468, 0]}],
    "turn": [0, 225.84170673458138, 90]}

STRESS_FILLET_VERTEX_GAPS = {  # stress 3:234
    "family": "boolean",
    "base": {"kind": "box", "a": 16.763837960153054, "b": 20.800458906454704, "c": 10.40287650200719},
    "ops": [{"op": "fuse", "tool": {"kind": "sphere", "r": 7.467295397682709},
             "at": [6.63054668865056, -1.5987800375727583, 0.0], "turn": [90, 180, 285.28722417105445]},
            {"op": "fillet", "size": 1.5649473500595847, "pick": 588543847, "share": 0.21500751774890425}],
    "turn": [180, 180, 180]}

STRESS_POLE_SEAM_FIN = {  # stress 4:218, its second part
    "family": "boolean",
    "base": {"kind": "apex_cone", "r": 13.248759913877194, "h": 10.4037996087449},
    "ops": [{"op": "fuse", "tool": {"kind": "sphere", "r": 8.18241075644858},
             "at": [13.248759913877194, 0.0, -5.326418525166475], "turn": [151.72248380133638, 0, 90]},
            {"op": "cut", "tool": {"kind": "sphere", "r": 4.070371870883129},
             "at": [1.353087599104088, 0.0, 5.725339535294143], "turn": [180, 180, 0]},
            {"op": "fuse", "tool": {"kind": "sphere", "r": 2.4443184018997504},
             "at": [0.0, 13.585635915827053, -5.20189980437245], "turn": [0, 90, 90]}],
    "turn": [221.6398740040969, 180, 247.38431755494685]}

STRESS_SEAM_CROSSING_SHELL = {  # stress 20261224:459
    "family": "shell",
    "solid": {"family": "boolean", "base": {"kind": "cylinder", "r": 12.70459072256931, "h": 13.795188495675324},
              "ops": [{"op": "cut", "tool": {"kind": "apex_cone", "r": 7.2867243136237185, "h": 19.942318297202995},
                       "at": [12.70459072256931, 0.022702702368866956, 5.376578589290059], "turn": [180, 0, 0]},
                      {"op": "cut", "tool": {"kind": "torus", "R": 3.3087680439749736, "r": 0.6087256044813925},
                       "at": [-0.8725692085785713, 0.0, 7.240601056260944],
                       "turn": [213.55689141494946, 90, 142.80400534867658]},
                      {"op": "fuse", "tool": {"kind": "apex_cone", "r": 3.5884668233092927, "h": 5.502063988900461},
                       "at": [12.189137466373172, 0.0, 0.0], "turn": [0, 48.14409314039777, 90]}],
              "turn": [0, 0, 0]},
    "keep": 0.4791875396579694, "pick": 954140593}


def seam_crossing_shell():
    """Five faces of a cylinder cut by a cone through its wall and by a torus (stress
    20261224:459): the cylinder's loops, intersection curves that end on its seam, do not close
    in (u, v) and their segments cross at the seam; it was meshed leniently (degraded, a
    chord error of 12.7 mm). Split at its seam into two halves (`model::split`), each half's
    loops are consistent and it is meshed as usual."""
    import stress_models
    return stress_models.build(bd, STRESS_SEAM_CROSSING_SHELL)


def pole_seam_fin():
    """A cone fused with two spheres and cut by a third (stress 4:218, meshed at 0.124 mm): on
    the small sphere the seam's last two nodes lie 0.1 mm from the pole, and each side of the
    seam made the triangle of those two and the pole, one facing each way: a fin whose edges
    were used four times (non-manifold, degraded)."""
    import stress_models
    return stress_models.build(bd, STRESS_POLE_SEAM_FIN)


def revolved_arc_sheets():
    """An arc from the axis to a point off it revolved by 222 degrees (stress 3:701): the face
    passes 0.04 mm from its own generatrix circle's other arc, and the chord error, measured to
    the nearest point of the surface, read 0.95 E where the face was 1.06 E away."""
    import stress_models
    return stress_models.build(bd, STRESS_REVOLVED_ARC_SHEETS)


def pinched_loft():
    """A loft through four circles whose B-spline narrows to about 0.1 mm between the last two
    (stress 3:962, meshed at 0.139 mm): nodes along the pinch were joined to both sides of the
    seam, and triangles shared an edge four times."""
    import stress_models
    return stress_models.build(bd, STRESS_PINCHED_LOFT)


def seam_vertex_twins():
    """A cylinder fused with a sphere centred on its wall, cut by a frustum (stress 3:902):
    OpenCASCADE wrote the seam ending at one vertex and the intersection curves meeting it at
    another, both at one point; the cylinder and sphere meshes did not meet there."""
    import stress_models
    return stress_models.build(bd, STRESS_SEAM_VERTEX_TWINS)


def fillet_vertex_gaps():
    """A box fused with a sphere, filleted (stress 3:234): at eight corners the four edges end
    0.55 mm from their vertex, 0.2 mm off the plane they lie in (OpenCASCADE's vertex
    tolerance there is 1.1 mm). Measured as it was, the vertex made its faces degraded after
    12 rounds of refinement, with 19,000 triangles."""
    import stress_models
    return stress_models.build(bd, STRESS_FILLET_VERTEX_GAPS)


def sphere_pole_inside():
    """A frustum fused with a sphere centred on its base rim (stress 1:49): the sphere's face is
    the sphere less a lens, written as one hole loop and a vertex loop at the pole the face
    holds. Read as one loop whose sense the writer got wrong, the face was the lens."""
    import stress_models
    return stress_models.build(bd, STRESS_SPHERE_POLE_INSIDE)


def coinciding_chords():
    """A torus fused with a frustum and cut by a box (stress 1:184): a cone face touches the line
    where two planes meet, and its own triangulation joined the same two nodes by a chord (a
    mesh edge of four triangles, non-manifold, though every face was right on its own)."""
    import stress_models
    return stress_models.build(bd, STRESS_COINCIDING_CHORDS)


def pole_chords():
    """A box with a sphere fused at a corner, intersected with a second sphere whose pole lies
    0.05 mm inside a box face (stress 2:396): the edge where that face cuts the sphere passes
    the pole, and its straight (u, v) chords swung around it, taking the face's region with
    them: interior nodes landed outside the face, 0.22 mm off at a 0.014 mm tolerance, with
    every face `ok`."""
    import stress_models
    return stress_models.build(bd, STRESS_POLE_CHORDS)


def revolved_arc_poles():
    """An arc from the axis to the axis revolved by 266 degrees (stress 2:602): two poles.
    Refinement measured triangles a few micrometres wide at a pole through (u, v) samples
    interpolated between corners a period apart, asked for nodes there round after round,
    piled 300 within 0.02 mm of the pole and folded two triangles onto one another (a
    non-manifold edge in a closed solid)."""
    import stress_models
    return stress_models.build(bd, STRESS_REVOLVED_ARC_POLES)


def whole_revolution():
    """An arc from the axis to the axis revolved by 360 degrees (stress 2:321): OpenCASCADE
    writes it as the revolution of the arc's whole circle, one face bounded by a vertex loop
    alone, so the face is the whole surface, which passes through the axis again inside its
    range, where the circle's other arc crosses it. Meshed as an ordinary line of the domain,
    the nodes met at the axis point from every u and two triangles folded there (a
    non-manifold edge in a closed solid)."""
    import stress_models
    return stress_models.build(bd, STRESS_WHOLE_REVOLUTION)


def hyperbola_edges():
    """A cylinder cut by one frustum and intersected with another (stress 2:603): planes
    parallel to the cones' axes cut them in hyperbolas. One hyperbola edge ended at its own
    vertex (t = 0) instead of its end vertex (t = 0.605): the cone face's loop had a gap of
    1.5 in (u, v), the face came out degraded at 10 E and part of it was missing."""
    import stress_models
    return stress_models.build(bd, STRESS_HYPERBOLA_EDGES)


FIXTURES = [
    ("holed_plate", holed_plate, bd.Unit.MM),
    ("sphere", sphere, bd.Unit.MM),
    ("torus", torus, bd.Unit.MM),
    ("cone", cone, bd.Unit.MM),
    ("fillet_box", fillet_box, bd.Unit.MM),
    ("lofted", lofted, bd.Unit.MM),
    ("open_shell", open_shell, bd.Unit.MM),
    ("assembly", assembly, bd.Unit.MM),
    ("sliver_step", sliver_step, bd.Unit.MM),
    ("sphere_pole_inside", sphere_pole_inside, bd.Unit.MM),
    ("coinciding_chords", coinciding_chords, bd.Unit.MM),
    ("pole_chords", pole_chords, bd.Unit.MM),
    ("revolved_arc_poles", revolved_arc_poles, bd.Unit.MM),
    ("hyperbola_edges", hyperbola_edges, bd.Unit.MM),
    ("whole_revolution", whole_revolution, bd.Unit.MM),
    ("revolved_arc_sheets", revolved_arc_sheets, bd.Unit.MM),
    ("pinched_loft", pinched_loft, bd.Unit.MM),
    ("seam_vertex_twins", seam_vertex_twins, bd.Unit.MM),
    ("fillet_vertex_gaps", fillet_vertex_gaps, bd.Unit.MM),
    ("pole_seam_fin", pole_seam_fin, bd.Unit.MM),
    ("seam_crossing_shell", seam_crossing_shell, bd.Unit.MM),
]


def inch_variant(src, dst):
    """The same file with its length unit declared as the inch (CONVERSION_BASED_UNIT), the
    numbers unchanged: a genuine inch file, 25.4 times larger. (build123d's unit=IN export
    rescales the numbers and still declares millimetres.)"""
    text = src.read_text()
    m = re.search(r"^#(\d+) = \( LENGTH_UNIT\(\) NAMED_UNIT\(\*\) SI_UNIT\(\.MILLI\.,\.METRE\.\) \);$", text, re.M)
    if not m:
        sys.exit("no millimetre unit found to replace")
    uid = m.group(1)
    inch = (f"#{uid} = ( CONVERSION_BASED_UNIT('INCH',#90001) LENGTH_UNIT() NAMED_UNIT(#90003) );\n"
            "#90001 = LENGTH_MEASURE_WITH_UNIT(LENGTH_MEASURE(25.4),#90002);\n"
            "#90002 = ( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT(.MILLI.,.METRE.) );\n"
            "#90003 = DIMENSIONAL_EXPONENTS(1.,0.,0.,0.,0.,0.,0.);")
    text = text[:m.start()] + inch + text[m.end():]
    dst.write_text(text)


def describe(path):
    """What OpenCASCADE reads back from a STEP file."""
    shape = bd.import_step(str(path))
    faces = shape.faces()
    kinds = {}
    for f in faces:
        k = KINDS.get(BRepAdaptor_Surface(f.wrapped).GetType(), "other")
        kinds[k] = kinds.get(k, 0) + 1
    bb = shape.bounding_box()
    text = pathlib.Path(path).read_text()
    return {
        "faces": len(faces),
        # The file's own face entities: OpenCASCADE's reader can split one on reading
        # (seam_vertex_twins: a sphere face with its seam, poles and a hole, read as two).
        "step_faces": len(re.findall(r"= (?:ADVANCED_FACE|FACE_SURFACE)\(", text)),
        "faces_by_type": kinds,
        "solids": len(shape.solids()),
        "shells": len(shape.shells()),
        "area_mm2": round(sum(f.area for f in faces), 6),
        "bbox_mm": [round(x, 6) for x in (bb.min.X, bb.min.Y, bb.min.Z, bb.max.X, bb.max.Y, bb.max.Z)],
    }


# OpenCASCADE writes revolved_arc_sheets' point on the axis as 0 in some runs and as -1.4e-17
# in others (float noise in building it; seen in one run of four), so its fixture would not
# regenerate byte for byte: there, point coordinates under 1e-15 mm are written as 0.
CANONICAL_ZEROS = {"revolved_arc_sheets"}


def canonical_zeros(path):
    """Rewrites the CARTESIAN_POINT coordinates of a STEP file that are below 1e-15 as 0."""
    tiny = re.compile(r"-?\d\.\d*E-(?:1[5-9]|[2-9]\d|\d{3})")

    def fix(m):
        return tiny.sub("0.", m.group(0))
    text = path.read_text()
    path.write_text(re.sub(r"CARTESIAN_POINT\('[^']*',\([^)]*\)", fix, text))


def main():
    OUT.mkdir(exist_ok=True)
    manifest = {}
    for name, make, unit in FIXTURES:
        path = OUT / f"{name}.step"
        shape = make()
        if not bd.export_step(shape, str(path), unit=unit, timestamp=STAMP):
            sys.exit(f"export of {name} failed")
        if name in CANONICAL_ZEROS:
            canonical_zeros(path)
        manifest[name] = describe(path)
        print(name, manifest[name])
        if name == "holed_plate":
            inch = OUT / "holed_plate_inch.step"
            inch_variant(path, inch)
            manifest["holed_plate_inch"] = describe(inch)
            print("holed_plate_inch", manifest["holed_plate_inch"])
    # A TSV like the corpus manifest (a .json here would be taken for a patch file).
    kinds = ["plane", "cylinder", "cone", "sphere", "torus", "bspline", "revolution", "extrusion", "offset"]
    cols = (["name", "faces", "step_faces", "solids", "shells"] + [f"f_{k}" for k in kinds]
            + ["area_mm2", "bbox_mm"])
    lines = ["\t".join(cols)]
    for name in sorted(manifest):
        d = manifest[name]
        row = ([name, d["faces"], d["step_faces"], d["solids"], d["shells"]]
               + [d["faces_by_type"].get(k, 0) for k in kinds])
        row += [d["area_mm2"], ",".join(str(x) for x in d["bbox_mm"])]
        lines.append("\t".join(str(x) for x in row))
    (OUT / "MANIFEST.tsv").write_text("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
