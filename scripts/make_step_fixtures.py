#!/usr/bin/env python3
"""STEP fixtures written as text, for entities and defects OpenCASCADE will not build (issue 17):

- fixtures/trims_prism.step: an octagonal prism whose eight sides are extrusions of
  TRIMMED_CURVEs of lines (as ANSA writes blade surfaces), one side per way ISO 10303-42 lets
  a trim be written and per way writers get it wrong: bare numbers (ANSA writes `(0.0)` for
  `(PARAMETER_VALUE(0.0))`), points only, parameter and point agreeing, parameter and point
  disagreeing under each master representation, neither, and a reversed sense.
- fixtures/split_edge_cube.step: a 10 mm cube in which two neighbouring faces each have their
  own EDGE_CURVE along their common edge (same vertices, same line): the solid is closed in
  3D but its faces share no edge there, so their meshes cannot meet by construction. A
  converter must say so (the faces are degraded, the body not watertight), not pass it as ok.

- fixtures/torus_patches.step: quarter patches of a ring, a spindle (outer and inner part)
  and a horn torus (class 4, tori as some writers define them), one open face each.
- fixtures/cone_patches.step: quarter patches of cones on either side of v = 0, on the far
  nappe beyond the apex, on a cone of radius 0, and with a negative semi-angle (class 4).
- fixtures/cone_sectors.step: half cones whose straight edges meet at the apex, the cone's
  loop started at each edge (class 2, loops that turn at an apex).
- fixtures/swept_closed_profiles.step: three cylinders written as extrusions of a closed
  rational B-spline circle (class 1, loops on periodic surfaces): two closed loops without a
  seam edge, one loop through a seam edge, and a clockwise profile from another start point.

- fixtures/window_tube.step: a tube (a cylinder face with no seam edge, its two circles each
  closed at one vertex at angle 0) with a window cut through its wall across angle 0 (issue
  33, class 1: the cut between the circles' vertices ran through the window, as through the
  holes of an Inventor engine block's bores).
- fixtures/meridian_hemisphere.step: a closed hemisphere whose two quarter faces meet along a
  meridian arc over the pole (issue 33, class 2: an edge through a pole, as SolidWorks wrote a
  foot's rounded ends).
- fixtures/far_nappe_frustum.step: a closed frustum on the nappe of a cone beyond its apex
  (issue 33, class 5: Euclid's screw, whose edges projected to the apex, 12 mm off).
- fixtures/apex_cone_metres.step: a closed cone to its apex, with a seam, in a file in metres
  (issue 33's writer styles: the turn at the apex taken for a gap to snap).
- fixtures/pole_degenerate_edges.step: B-spline patches collapsed to a pole, each bounded by
  a closed edge of no length there (issue 33, class 3: I-DEAS 8's key).
- fixtures/pole_line_wedges.step: closed sphere wedges whose sphere faces have an edge of no
  length along each pole, placed by its PCURVE alone (issue 33's `poles` writer style).
- fixtures/pole_lunes_sphere.step: a rational B-spline sphere in four lunes, each with a
  closed edge of no length at each pole and no PCURVEs (issue 33, k1_ideas8's face F17: the
  lune's complement was meshed).
- fixtures/tiny_edge_cube.step: a cube whose corner is two vertices 2e-7 mm apart, joined by
  an edge of that length (b2_cascade4's 6e-7 mm edge: degenerate triangles in the GLB).

Standard library only; `python3 scripts/make_step_fixtures.py [FOLDER]` rewrites them byte for
byte (into fixtures/ by default).
"""

import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parent.parent

# Cube corners and faces (corner indices counter-clockwise seen from outside).
CORNERS = [(x, y, z) for z in (0.0, 10.0) for y in (0.0, 10.0) for x in (0.0, 10.0)]
FACES = [  # (corners, outward normal)
    ((0, 2, 3, 1), (0, 0, -1)),
    ((4, 5, 7, 6), (0, 0, 1)),
    ((0, 1, 5, 4), (0, -1, 0)),
    ((2, 6, 7, 3), (0, 1, 0)),
    ((0, 4, 6, 2), (-1, 0, 0)),
    ((1, 3, 7, 5), (1, 0, 0)),
]


class Step:
    """Numbered entities in the order they are added."""

    def __init__(self):
        self.lines = []

    def add(self, text):
        self.lines.append(text)
        return f"#{len(self.lines)}"

    def point(self, p):
        return self.add(f"CARTESIAN_POINT('',({p[0]:.6f},{p[1]:.6f},{p[2]:.6f}))")

    def direction(self, d):
        return self.add(f"DIRECTION('',({d[0]:.9f},{d[1]:.9f},{d[2]:.9f}))")

    def context(self, uncertainty="1.E-07", prefix=".MILLI."):
        """The millimetre (or, with `prefix` "$", metre), radian context with its uncertainty
        (entities #1 to #5)."""
        ctx = self.add("( GEOMETRIC_REPRESENTATION_CONTEXT(3) GLOBAL_UNCERTAINTY_ASSIGNED_CONTEXT((#4)) "
                       "GLOBAL_UNIT_ASSIGNED_CONTEXT((#2,#3,#5)) REPRESENTATION_CONTEXT('',''))")
        self.add(f"( LENGTH_UNIT() NAMED_UNIT(*) SI_UNIT({prefix},.METRE.) )")
        self.add("( NAMED_UNIT(*) PLANE_ANGLE_UNIT() SI_UNIT($,.RADIAN.) )")
        self.add(f"UNCERTAINTY_MEASURE_WITH_UNIT(LENGTH_MEASURE({uncertainty}),#2,'distance_accuracy_value','')")
        self.add("( NAMED_UNIT(*) SI_UNIT($,.STERADIAN.) SOLID_ANGLE_UNIT() )")
        return ctx

    def product(self, name, kind, items, ctx):
        """A product whose shape is a representation of `kind` holding `items`."""
        origin = self.point((0, 0, 0))
        axis = self.add(f"AXIS2_PLACEMENT_3D('',{origin},{self.direction((0, 0, 1))},{self.direction((1, 0, 0))})")
        rep = self.add(f"{kind}('{name}',({axis},{','.join(items)}),{ctx})")
        app = self.add("APPLICATION_CONTEXT('automotive design')")
        pc = self.add(f"PRODUCT_CONTEXT('',{app},'mechanical')")
        prod = self.add(f"PRODUCT('{name}','{name}','',({pc}))")
        form = self.add(f"PRODUCT_DEFINITION_FORMATION('','',{prod})")
        pdc = self.add(f"PRODUCT_DEFINITION_CONTEXT('part definition',{app},'design')")
        pd = self.add(f"PRODUCT_DEFINITION('design','',{form},{pdc})")
        pds = self.add(f"PRODUCT_DEFINITION_SHAPE('','',{pd})")
        self.add(f"SHAPE_DEFINITION_REPRESENTATION({pds},{rep})")

    def corners(self, at, us, vs):
        """Vertices at(u, v) for every pair of `us` and `vs`, keyed by their indices."""
        return {(i, j): self.add(f"VERTEX_POINT('',{self.point(at(u, v))})")
                for i, u in enumerate(us) for j, v in enumerate(vs)}

    def open_patch(self, label, loop, surface):
        """One face on `surface` bounded by `loop` ((edge, orientation) pairs), as a surface
        model of its own."""
        oriented = ",".join(self.add(f"ORIENTED_EDGE('',*,*,{e},{o})") for e, o in loop)
        bound = self.add(f"FACE_OUTER_BOUND('',{self.add(f'EDGE_LOOP({chr(39)}{chr(39)},({oriented}))')},.T.)")
        face = self.add(f"ADVANCED_FACE('',({bound}),{surface},.T.)")
        shell = self.add(f"OPEN_SHELL('',({face}))")
        return self.add(f"SHELL_BASED_SURFACE_MODEL('{label}',({shell}))")

    def text(self, name):
        head = ("ISO-10303-21;\nHEADER;\nFILE_DESCRIPTION(('bubblemesh fixture'),'2;1');\n"
                f"FILE_NAME('{name}','2026-12-17T00:00:00',(''),(''),"
                "'scripts/make_step_fixtures.py','bubblemesh','');\n"
                "FILE_SCHEMA(('AUTOMOTIVE_DESIGN { 1 0 10303 214 1 1 1 1 }'));\nENDSEC;\nDATA;\n")
        body = "".join(f"#{i + 1}={t};\n" for i, t in enumerate(self.lines))
        return head + body + "ENDSEC;\nEND-ISO-10303-21;\n"


def unit(a, b):
    d = [bb - aa for aa, bb in zip(a, b)]
    n = sum(x * x for x in d) ** 0.5
    return [x / n for x in d], n


def solid(name, corners, faces, split=None, shift=None):
    """A closed solid: `faces` are (corner indices counter-clockwise from outside, surface
    builder `surface(s, corners)` -> (entity, same sense)); edges are lines. `split` is an edge (a, b) whose
    second face gets its own copy of the EDGE_CURVE. `shift(a, b)`, if given, moves the line
    of edge a-b off its vertices by that vector."""
    s = Step()
    ctx = s.context()
    pts = [s.point(c) for c in corners]
    verts = [s.add(f"VERTEX_POINT('',{p})") for p in pts]
    edges = {}

    def edge(a, b, copy=False):
        key = (min(a, b), max(a, b), copy)
        if key not in edges:
            lo, hi = key[0], key[1]
            start, end = corners[lo], corners[hi]
            if shift:
                off = shift(lo, hi)
                start, end = (tuple(c + o for c, o in zip(p, off)) for p in (start, end))
            curve = line(s, start, end)[0]
            edges[key] = s.add(f"EDGE_CURVE('',{verts[lo]},{verts[hi]},{curve},.T.)")
        return edges[key], a < b

    out = []
    seen_split = False
    for loop_corners, surface in faces:
        oriented = []
        uses_split = False
        n = len(loop_corners)
        for i in range(n):
            a, b = loop_corners[i], loop_corners[(i + 1) % n]
            on_split = split is not None and {a, b} == set(split)
            e, forward = edge(a, b, on_split and seen_split)
            uses_split |= on_split
            oriented.append(s.add(f"ORIENTED_EDGE('',*,*,{e},{'.T.' if forward else '.F.'})"))
        seen_split |= uses_split
        loop = s.add(f"EDGE_LOOP('',({','.join(oriented)}))")
        bound = s.add(f"FACE_OUTER_BOUND('',{loop},.T.)")
        surf, same_sense = surface(s, [corners[c] for c in loop_corners])
        out.append(s.add(f"ADVANCED_FACE('',({bound}),{surf},{'.T.' if same_sense else '.F.'})"))
    shell = s.add(f"CLOSED_SHELL('',({','.join(out)}))")
    brep = s.add(f"MANIFOLD_SOLID_BREP('{name}',{shell})")
    s.product(name, "ADVANCED_BREP_SHAPE_REPRESENTATION", [brep], ctx)
    return s.text(f"{name}.step")


def plane(normal):
    """A plane through the loop's first corner, its x axis along the first side."""
    def build(s, pts):
        ref, _ = unit(pts[0], pts[1])
        axis = s.add(f"AXIS2_PLACEMENT_3D('',{s.point(pts[0])},{s.direction(normal)},{s.direction(ref)})")
        return s.add(f"PLANE('',{axis})"), True
    return build


def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


def line(s, a, b):
    d, n = unit(a, b)
    return s.add(f"LINE('',{s.point(a)},{s.add(f'VECTOR({chr(39)}{chr(39)},{s.direction(d)},1.0)')})"), n


def trimmed_extrusion(style):
    """A side face: SURFACE_OF_LINEAR_EXTRUSION of a TRIMMED_CURVE of the line along its
    bottom side (corners 0 -> 1 of its loop), trimmed in `style`, swept 10 mm up."""
    def build(s, pts):
        a, b = pts[0], pts[1]
        basis, n = line(s, a, b)
        pa, pb = s.point(a), s.point(b)
        sense = ".T."
        if style == "bare":
            t1, t2, master = "(0.0)", f"({n:.6f})", ".PARAMETER."
        elif style == "points":
            t1, t2, master = f"({pa})", f"({pb})", ".CARTESIAN."
        elif style == "both_agree":
            t1, t2, master = f"(PARAMETER_VALUE(0.0),{pa})", f"(PARAMETER_VALUE({n:.6f}),{pb})", ".PARAMETER."
        elif style == "both_disagree_cartesian":
            # The parameters cover a third of the side; the points, the master, all of it.
            t1, t2, master = f"(PARAMETER_VALUE(1.0),{pa})", f"(PARAMETER_VALUE(2.0),{pb})", ".CARTESIAN."
        elif style == "both_disagree_parameter":
            off = s.point(tuple(x + 3.0 for x in a))
            t1, t2, master = f"(PARAMETER_VALUE(0.0),{off})", f"(PARAMETER_VALUE({n:.6f}),{pb})", ".PARAMETER."
        elif style == "neither":
            t1, t2, master = "()", "()", ".UNSPECIFIED."
        elif style == "unspecified_bare":
            t1, t2, master = "(0.0)", f"({n:.6f})", ".UNSPECIFIED."
        else:  # reversed: from b back to a, sense .F.
            t1, t2, master, sense = f"(PARAMETER_VALUE({n:.6f}))", "(PARAMETER_VALUE(0.0))", ".PARAMETER.", ".F."
        trimmed = s.add(f"TRIMMED_CURVE('',{basis},{t1},{t2},{sense},{master})")
        up = s.add(f"VECTOR('',{s.direction((0, 0, 1))},10.0)")
        # A reversed trim runs the swept curve backwards: the surface's normal points in.
        surface = s.add(f"SURFACE_OF_LINEAR_EXTRUSION('',{trimmed},{up})")
        return surface, sense == ".T."
    return build


# One trim style per side of the octagonal prism.
TRIM_STYLES = ["bare", "points", "both_agree", "both_disagree_cartesian",
               "both_disagree_parameter", "neither", "unspecified_bare", "reversed"]


def trims_prism():
    import math
    n = len(TRIM_STYLES)
    base = [(round(10 * math.cos(2 * math.pi * i / n), 6), round(10 * math.sin(2 * math.pi * i / n), 6))
            for i in range(n)]
    corners = [(x, y, 0.0) for x, y in base] + [(x, y, 10.0) for x, y in base]
    faces = [(list(reversed(range(n))), plane((0, 0, -1))), (list(range(n, 2 * n)), plane((0, 0, 1)))]
    for i, style in enumerate(TRIM_STYLES):
        j = (i + 1) % n
        faces.append(([i, j, j + n, i + n], trimmed_extrusion(style)))
    return solid("trims_prism", corners, faces)


def split_edge_cube():
    faces = [(c, plane(nrm)) for c, nrm in FACES]
    # Edge 0-2 is shared by the bottom face (first) and the face x = 0 (fifth).
    return solid("split_edge_cube", CORNERS, faces, split=(0, 2))


def shifted_lines_cube():
    """The 10 mm cube with the line of every edge moved 0.5 mm off its vertices, at right
    angles to it, as PCB Libraries' FPX Expert writes its lines (header_pcblib: 0.56 to 3 mm
    off; OpenCASCADE's reader shifts them back). Meshed on the lines, the edges' nodes stood
    off their faces and the faces crossed themselves, 11 of header_pcblib's 14 degraded."""
    def shift(a, b):
        d, _ = unit(CORNERS[a], CORNERS[b])
        # A unit vector at right angles to the edge, the same for every edge of one direction.
        perp = (d[1], d[2], d[0])
        return tuple(0.5 * x for x in perp)
    faces = [(c, plane(nrm)) for c, nrm in FACES]
    return solid("shifted_lines_cube", CORNERS, faces, shift=shift)


def circle_spline(s, centre, radius, z, clockwise=False, start=0):
    """A full circle as a closed rational quadratic B-spline (how many writers export a
    circle), counter-clockwise seen from +z unless `clockwise`, starting at control point
    `start` of the eight (rotating where the curve closes)."""
    import math
    w = math.sqrt(0.5)
    ring = [(1, 0), (1, 1), (0, 1), (-1, 1), (-1, 0), (-1, -1), (0, -1), (1, -1)]
    weights = [1, w, 1, w, 1, w, 1, w]
    if clockwise:
        ring = [ring[0]] + ring[:0:-1]
        weights = [weights[0]] + weights[:0:-1]
    k = 2 * start
    ring, weights = ring[k:] + ring[:k], weights[k:] + weights[:k]
    pts = [s.point((centre[0] + radius * x, centre[1] + radius * y, z)) for x, y in ring]
    pts.append(pts[0])
    weights = weights + [1]
    ws = ",".join(f"{x:.12f}" for x in weights)
    return s.add(
        "( BOUNDED_CURVE() B_SPLINE_CURVE(2,(" + ",".join(pts) + "),.CIRCULAR_ARC.,.T.,.F.) "
        "B_SPLINE_CURVE_WITH_KNOTS((3,2,2,2,3),(0.,1.,2.,3.,4.),.UNSPECIFIED.) CURVE() "
        f"GEOMETRIC_REPRESENTATION_ITEM() RATIONAL_B_SPLINE_CURVE(({ws})) REPRESENTATION_ITEM('') )")


def swept_closed_profiles():
    """Three cylinders written as extrusions of a closed B-spline circle, one per way writers
    bound such a face (class 1, loops on periodic surfaces): two closed loops with no seam
    edge; one loop through a seam edge used twice; and no seam with the profile running
    clockwise (the face then against its surface's normal) from another start point."""
    s = Step()
    ctx = s.context()
    radius, height = 10.0, 15.0
    solids = []
    for k, (seam, clockwise, start) in enumerate([(False, False, 0), (True, False, 0), (False, True, 1)]):
        c = (30.0 * k, 0.0)
        bottom = circle_spline(s, c, radius, 0.0, clockwise, start)
        top = circle_spline(s, c, radius, height, clockwise, start)
        # Where the profile starts (and closes): its first control point.
        import math
        ang = (-1 if clockwise else 1) * math.pi / 2 * start
        p0 = (c[0] + radius * math.cos(ang), c[1] + radius * math.sin(ang))
        v0 = s.add(f"VERTEX_POINT('',{s.point((p0[0], p0[1], 0.0))})")
        v1 = s.add(f"VERTEX_POINT('',{s.point((p0[0], p0[1], height))})")
        e_bottom = s.add(f"EDGE_CURVE('',{v0},{v0},{bottom},.T.)")
        e_top = s.add(f"EDGE_CURVE('',{v1},{v1},{top},.T.)")
        up = s.add(f"VECTOR('',{s.direction((0, 0, 1))},1.0)")
        side = s.add(f"SURFACE_OF_LINEAR_EXTRUSION('',{bottom},{up})")
        # The side's normal is C' x z: outward for a counter-clockwise profile.
        side_sense = ".F." if clockwise else ".T."
        # Seen from outside, the bottom circle runs counter-clockwise about the side's outward
        # normal when it runs with the profile (for a counter-clockwise profile) ...
        fwd = ".F." if clockwise else ".T."
        rev = ".T." if clockwise else ".F."
        oe = lambda e, o: s.add(f"ORIENTED_EDGE('',*,*,{e},{o})")
        if seam:
            line = s.add(f"LINE('',{s.point((p0[0], p0[1], 0.0))},{s.add(f'VECTOR({chr(39)}{chr(39)},{s.direction((0, 0, 1))},1.0)')})")
            e_seam = s.add(f"EDGE_CURVE('',{v0},{v1},{line},.T.)")
            loop = s.add(f"EDGE_LOOP('',({oe(e_bottom, fwd)},{oe(e_seam, '.T.')},{oe(e_top, rev)},{oe(e_seam, '.F.')}))")
            bounds = [s.add(f"FACE_OUTER_BOUND('',{loop},.T.)")]
        else:
            lb = s.add(f"EDGE_LOOP('',({oe(e_bottom, fwd)}))")
            lt = s.add(f"EDGE_LOOP('',({oe(e_top, rev)}))")
            bounds = [s.add(f"FACE_BOUND('',{lb},.T.)"), s.add(f"FACE_BOUND('',{lt},.T.)")]
        side_face = s.add(f"ADVANCED_FACE('',({','.join(bounds)}),{side},{side_sense})")
        caps = []
        for z, normal, e, o in [(0.0, (0, 0, -1), e_bottom, rev), (height, (0, 0, 1), e_top, fwd)]:
            axis = s.add(f"AXIS2_PLACEMENT_3D('',{s.point((c[0], c[1], z))},{s.direction(normal)},{s.direction((1, 0, 0))})")
            plane = s.add(f"PLANE('',{axis})")
            loop = s.add(f"EDGE_LOOP('',({oe(e, o)}))")
            bound = s.add(f"FACE_OUTER_BOUND('',{loop},.T.)")
            caps.append(s.add(f"ADVANCED_FACE('',({bound}),{plane},.T.)"))
        shell = s.add(f"CLOSED_SHELL('',({side_face},{caps[0]},{caps[1]}))")
        solids.append(s.add(f"MANIFOLD_SOLID_BREP('profile {k}',{shell})"))
    name = "swept_closed_profiles"
    s.product(name, "ADVANCED_BREP_SHAPE_REPRESENTATION", solids, ctx)
    return s.text(f"{name}.step")


def cone_sectors():
    """Half cones whose two straight edges meet at the apex, u half a period apart (class 2,
    poles and apexes on loops), in both halves and with the cone face's loop started at each of
    its three edges: at the apex the loop turns, and which way round it turns is a tie that
    must not make it wind around the axis. Three more (sectors 6-8) have the lower half's cone
    face written the other way (its loop reversed, the face's sense .F.), started at each edge,
    one of them at the apex, as presse_asm_proe2004 writes its cones (whose pcurves there also
    start the apex a period off, which these sectors, having no pcurves, do not)."""
    import math
    s = Step()
    ctx = s.context()
    radius, depth = 10.0, 15.0
    oe = lambda e, o: s.add(f"ORIENTED_EDGE('',*,*,{e},{o})")
    solids = []
    combos = [(h, r, False) for h in (-1, 1) for r in range(3)] + [(-1, r, True) for r in range(3)]
    for k, (half, start, reverse) in enumerate(combos):
        x0 = 30.0 * k
        apex, b0, bpi = (x0, 0.0, -depth), (x0 + radius, 0.0, 0.0), (x0 - radius, 0.0, 0.0)
        va, v0, vpi = (s.add(f"VERTEX_POINT('',{s.point(p)})") for p in (apex, b0, bpi))

        def line_edge(va_, vb_, a, b):
            return s.add(f"EDGE_CURVE('',{va_},{vb_},{line(s, a, b)[0]},.T.)")
        frame = s.add(f"AXIS2_PLACEMENT_3D('',{s.point((x0, 0.0, 0.0))},{s.direction((0, 0, 1))},{s.direction((1, 0, 0))})")
        circle = s.add(f"CIRCLE('',{frame},{radius})")
        diameter = line_edge(vpi, v0, bpi, b0)
        if half < 0:  # u in [pi, 2 pi]: y < 0
            e1, e2 = line_edge(vpi, va, bpi, apex), line_edge(va, v0, apex, b0)
            arc = s.add(f"EDGE_CURVE('',{vpi},{v0},{circle},.T.)")
            cone_loop = [(e1, ".T."), (e2, ".T."), (arc, ".F.")]
            tri_loop = [(e1, ".F."), (diameter, ".T."), (e2, ".F.")]
            base_loop = [(arc, ".T."), (diameter, ".F.")]
            tri_normal = (0, 1, 0)
        else:  # u in [0, pi]: y > 0
            e1, e2 = line_edge(v0, va, b0, apex), line_edge(va, vpi, apex, bpi)
            arc = s.add(f"EDGE_CURVE('',{v0},{vpi},{circle},.T.)")
            cone_loop = [(e1, ".T."), (e2, ".T."), (arc, ".F.")]
            tri_loop = [(e1, ".F."), (diameter, ".F."), (e2, ".F.")]
            base_loop = [(arc, ".T."), (diameter, ".T.")]
            tri_normal = (0, -1, 0)
        sense = ".T."
        if reverse:
            flip = {".T.": ".F.", ".F.": ".T."}
            cone_loop = [(e, flip[o]) for e, o in reversed(cone_loop)]
            sense = ".F."
        cone_loop = cone_loop[start:] + cone_loop[:start]
        axis = s.add(f"AXIS2_PLACEMENT_3D('',{s.point((x0, 0.0, 0.0))},{s.direction((0, 0, 1))},{s.direction((1, 0, 0))})")
        cone = s.add(f"CONICAL_SURFACE('',{axis},{radius},{math.atan(radius / depth):.15f})")
        faces = []
        for loop, surface, face_sense in [
            (cone_loop, cone, sense),
            (tri_loop, s.add(f"PLANE('',{s.add(f'AXIS2_PLACEMENT_3D({chr(39)}{chr(39)},{s.point(apex)},{s.direction(tri_normal)},{s.direction((1, 0, 0))})')})"), ".T."),
            (base_loop, s.add(f"PLANE('',{s.add(f'AXIS2_PLACEMENT_3D({chr(39)}{chr(39)},{s.point((x0, 0.0, 0.0))},{s.direction((0, 0, 1))},{s.direction((1, 0, 0))})')})"), ".T."),
        ]:
            el = s.add(f"EDGE_LOOP('',({','.join(oe(e, o) for e, o in loop)}))")
            bound = s.add(f"FACE_OUTER_BOUND('',{el},.T.)")
            faces.append(s.add(f"ADVANCED_FACE('',({bound}),{surface},{face_sense})"))
        shell = s.add(f"CLOSED_SHELL('',({','.join(faces)}))")
        solids.append(s.add(f"MANIFOLD_SOLID_BREP('sector {k}',{shell})"))
    name = "cone_sectors"
    s.product(name, "ADVANCED_BREP_SHAPE_REPRESENTATION", solids, ctx)
    return s.text(f"{name}.step")


def torus_patches():
    """Quarter patches of tori as some writers define them (class 4): a ring torus (R > r), the
    outer and the inner part of a spindle torus (r > R, as thread run-outs are written), and a
    horn torus (r = R), each one face bounded by two parallels and two meridians, in an open
    shell of its own."""
    import math
    s = Step()
    ctx = s.context()
    items = []
    # (major R, minor r, v range): the inner spindle part has R + r cos v < 0.
    cases = [(10.0, 4.0, (0.3, 1.3)), (5.0, 8.0, (0.3, 1.5)), (5.0, 8.0, (2.6, 3.0)), (6.0, 6.0, (0.5, 2.5))]
    for k, (big, small, (v1, v2)) in enumerate(cases):
        ox = 40.0 * k
        u1 = math.pi / 2
        at = lambda u, v: (ox + (big + small * math.cos(v)) * math.cos(u),
                           (big + small * math.cos(v)) * math.sin(u), small * math.sin(v))
        corners = s.corners(at, (0.0, u1), (v1, v2))

        def parallel(j, v):
            ring = big + small * math.cos(v)
            # A parallel of the inner spindle part runs round the axis the other way.
            frame = s.add(f"AXIS2_PLACEMENT_3D('',{s.point((ox, 0.0, small * math.sin(v)))},"
                          f"{s.direction((0, 0, 1 if ring > 0 else -1))},{s.direction((1 if ring > 0 else -1, 0, 0))})")
            c = s.add(f"CIRCLE('',{frame},{abs(ring):.12f})")
            return s.add(f"EDGE_CURVE('',{corners[(0, j)]},{corners[(1, j)]},{c},{'.T.' if ring > 0 else '.F.'})")

        def meridian(i, u):
            centre = (ox + big * math.cos(u), big * math.sin(u), 0.0)
            frame = s.add(f"AXIS2_PLACEMENT_3D('',{s.point(centre)},"
                          f"{s.direction((math.sin(u), -math.cos(u), 0))},"
                          f"{s.direction((math.cos(u), math.sin(u), 0))})")
            c = s.add(f"CIRCLE('',{frame},{small})")
            return s.add(f"EDGE_CURVE('',{corners[(i, 0)]},{corners[(i, 1)]},{c},.T.)")
        p1, p2 = parallel(0, v1), parallel(1, v2)
        m0, m1 = meridian(0, 0.0), meridian(1, u1)
        axis = s.add(f"AXIS2_PLACEMENT_3D('',{s.point((ox, 0.0, 0.0))},{s.direction((0, 0, 1))},{s.direction((1, 0, 0))})")
        torus = s.add(f"TOROIDAL_SURFACE('',{axis},{big},{small})")
        loop = [(p1, ".T."), (m1, ".T."), (p2, ".F."), (m0, ".F.")]
        items.append(s.open_patch(f"torus {k}", loop, torus))
    name = "torus_patches"
    s.product(name, "MANIFOLD_SURFACE_SHAPE_REPRESENTATION", items, ctx)
    return s.text(f"{name}.step")


def cone_patches():
    """Quarter patches of cones over every v range ISO 10303-42's cone takes (class 4): on the
    nappe of the given radius above and below v = 0, on the far nappe beyond the apex
    (R + v tan a < 0), on a cone of radius 0 (apex at its placement) below the apex, and with
    a negative semi-angle; one open face each, bounded by two parallels and two straight
    generatrices."""
    import math
    s = Step()
    ctx = s.context()
    items = []
    angle = math.atan(10.0 / 15.0)
    # (radius at v = 0, v range): the apex of the first three is at v = -15.
    # A negative semi-angle is outside the standard but written by some systems: the radius
    # then shrinks along the axis.
    cases = [(10.0, (2.0, 8.0), angle), (10.0, (-10.0, -2.0), angle), (10.0, (-25.0, -18.0), angle),
             (0.0, (-10.0, -4.0), angle), (10.0, (2.0, 8.0), -angle)]
    for k, (radius, (v1, v2), semi) in enumerate(cases):
        ox = 60.0 * k
        t = math.tan(semi)
        u1 = math.pi / 2
        at = lambda u, v: (ox + (radius + v * t) * math.cos(u), (radius + v * t) * math.sin(u), v)
        corners = s.corners(at, (0.0, u1), (v1, v2))

        def parallel(j, v):
            ring = radius + v * t
            # Beyond the apex the point at u lies on the opposite side: the circle's x axis
            # points the other way, so its parameter is still u.
            frame = s.add(f"AXIS2_PLACEMENT_3D('',{s.point((ox, 0.0, v))},{s.direction((0, 0, 1))},"
                          f"{s.direction((1 if ring > 0 else -1, 0, 0))})")
            c = s.add(f"CIRCLE('',{frame},{abs(ring):.12f})")
            return s.add(f"EDGE_CURVE('',{corners[(0, j)]},{corners[(1, j)]},{c},.T.)")

        def generatrix(i, u):
            a, b = at(u, v1), at(u, v2)
            return s.add(f"EDGE_CURVE('',{corners[(i, 0)]},{corners[(i, 1)]},{line(s, a, b)[0]},.T.)")
        p1, p2 = parallel(0, v1), parallel(1, v2)
        g0, g1 = generatrix(0, 0.0), generatrix(1, u1)
        axis = s.add(f"AXIS2_PLACEMENT_3D('',{s.point((ox, 0.0, 0.0))},{s.direction((0, 0, 1))},{s.direction((1, 0, 0))})")
        cone = s.add(f"CONICAL_SURFACE('',{axis},{radius},{semi:.15f})")
        loop = [(p1, ".T."), (g1, ".T."), (p2, ".F."), (g0, ".F.")]
        items.append(s.open_patch(f"cone {k}", loop, cone))
    name = "cone_patches"
    s.product(name, "MANIFOLD_SURFACE_SHAPE_REPRESENTATION", items, ctx)
    return s.text(f"{name}.step")


def whole_spheres(uncertainty):
    """Whole spheres, each a closed shell of one face bounded by a vertex loop alone, as
    OpenCASCADE writes them: the vertex at the frame's +z pole (v = +pi/2), at its -z pole,
    and at the +z pole of a tilted frame. `uncertainty` is the file's declared accuracy: 1e-7,
    or the 2 mm of stress model 2:868 (a 3.3 mm sphere in a file of 2 mm uncertainty)."""
    import math
    s = Step()
    ctx = s.context(uncertainty)
    radius = 3.3
    tilt = (math.sin(0.3), 0.0, math.cos(0.3))
    cases = [((0, 0, 1), (1, 0, 0), 1), ((0, 0, 1), (1, 0, 0), -1), (tilt, (tilt[2], 0.0, -tilt[0]), 1)]
    items = []
    for k, (z, x, pole) in enumerate(cases):
        centre = (10.0 * k, 0.0, 0.0)
        frame = s.add(f"AXIS2_PLACEMENT_3D('',{s.point(centre)},{s.direction(z)},{s.direction(x)})")
        sphere = s.add(f"SPHERICAL_SURFACE('',{frame},{radius})")
        vertex = s.add(f"VERTEX_POINT('',{s.point(tuple(c + pole * radius * d for c, d in zip(centre, z)))})")
        bound = s.add(f"FACE_BOUND('',{s.add(f'VERTEX_LOOP({chr(39)}{chr(39)},{vertex})')},.T.)")
        face = s.add(f"ADVANCED_FACE('',({bound}),{sphere},.T.)")
        items.append(s.add(f"MANIFOLD_SOLID_BREP('sphere {k}',{s.add(f'CLOSED_SHELL({chr(39)}{chr(39)},({face}))')})"))
    name = "whole_spheres" if uncertainty == "1.E-07" else "whole_spheres_coarse"
    s.product(name, "ADVANCED_BREP_SHAPE_REPRESENTATION", items, ctx)
    return s.text(f"{name}.step")


def slit_plate():
    """A 20 mm square plate face (an open shell) with a slit of no width cut into it from the
    middle of its lower side: two edges on one circle (radius 8 about (2, 0, 0)), from the
    side to a tip and back, as tangential booleans leave them (stress 1:15, k1_soliddesigner's
    planes). Each edge packed alone put its nodes on the same places of the same curve, and
    the face failed as "nodes coincide"; or elsewhere, and their chords crossed."""
    import math
    s = Step()
    ctx = s.context()
    corners = [(0.0, 0.0, 0.0), (20.0, 0.0, 0.0), (20.0, 20.0, 0.0), (0.0, 20.0, 0.0)]
    centre, radius = (2.0, 0.0, 0.0), 8.0
    root = (centre[0] + radius, 0.0, 0.0)
    angle = 1.2
    tip = (centre[0] + radius * math.cos(angle), radius * math.sin(angle), 0.0)
    v = [s.add(f"VERTEX_POINT('',{s.point(c)})") for c in corners]
    v_root = s.add(f"VERTEX_POINT('',{s.point(root)})")
    v_tip = s.add(f"VERTEX_POINT('',{s.point(tip)})")

    def straight(a, b, va, vb):
        return s.add(f"EDGE_CURVE('',{va},{vb},{line(s, a, b)[0]},.T.)")
    frame = s.add(f"AXIS2_PLACEMENT_3D('',{s.point(centre)},{s.direction((0, 0, 1))},{s.direction((1, 0, 0))})")
    circle = s.add(f"CIRCLE('',{frame},{radius})")
    slit_in = s.add(f"EDGE_CURVE('',{v_root},{v_tip},{circle},.T.)")
    slit_back = s.add(f"EDGE_CURVE('',{v_root},{v_tip},{circle},.T.)")
    loop = [(straight(corners[0], root, v[0], v_root), ".T."), (slit_in, ".T."), (slit_back, ".F."),
            (straight(root, corners[1], v_root, v[1]), ".T."),
            (straight(corners[1], corners[2], v[1], v[2]), ".T."),
            (straight(corners[2], corners[3], v[2], v[3]), ".T."),
            (straight(corners[3], corners[0], v[3], v[0]), ".T.")]
    plane = s.add(f"PLANE('',{s.add(f'AXIS2_PLACEMENT_3D({chr(39)}{chr(39)},{s.point((0, 0, 0))},{s.direction((0, 0, 1))},{s.direction((1, 0, 0))})')})")
    name = "slit_plate"
    s.product(name, "MANIFOLD_SURFACE_SHAPE_REPRESENTATION", [s.open_patch("slit plate", loop, plane)], ctx)
    return s.text(f"{name}.step")


def closed_spline_edges():
    """Three discs of radius 5, each bounded by a closed rational B-spline circle (a clamped
    curve whose ends meet, parameters 0 to 4: how writers export intersection loops and
    circles) split in two at its closure point and the opposite one. An edge that ends at the
    closure must take the end of the range its sense says: the first disc's edges run with
    the curve (0 -> 2, 2 -> 4), the second's against it (4 -> 2, 2 -> 0), the third's are
    TRIMMED_CURVEs trimmed by point only. Read by projecting the vertices, an end at the
    closure lands on 0 or 4 at random, and half the disc is the other half again (stress
    1:15: a slit of no width crossing itself, the face degraded)."""
    s = Step()
    ctx = s.context()
    items = []
    for k, style in enumerate(("with", "against", "trimmed")):
        centre = (15.0 * k, 0.0, 0.0)
        circle = circle_spline(s, centre, 5.0, 0.0)
        p0, p1 = (centre[0] + 5.0, 0.0, 0.0), (centre[0] - 5.0, 0.0, 0.0)
        v0, v1 = (s.add(f"VERTEX_POINT('',{s.point(p)})") for p in (p0, p1))
        if style == "with":
            first = s.add(f"EDGE_CURVE('',{v0},{v1},{circle},.T.)")
            second = s.add(f"EDGE_CURVE('',{v1},{v0},{circle},.T.)")
            loop = [(first, ".T."), (second, ".T.")]
        elif style == "against":
            # Each edge runs against the curve; the loop runs them backwards (counter-clockwise).
            lower = s.add(f"EDGE_CURVE('',{v1},{v0},{circle},.F.)")
            upper = s.add(f"EDGE_CURVE('',{v0},{v1},{circle},.F.)")
            loop = [(lower, ".F."), (upper, ".F.")]
        else:
            def trimmed(a, b):
                return s.add(f"TRIMMED_CURVE('',{circle},({s.point(a)}),({s.point(b)}),.T.,.CARTESIAN.)")
            first = s.add(f"EDGE_CURVE('',{v0},{v1},{trimmed(p0, p1)},.T.)")
            second = s.add(f"EDGE_CURVE('',{v1},{v0},{trimmed(p1, p0)},.T.)")
            loop = [(first, ".T."), (second, ".T.")]
        frame = f"AXIS2_PLACEMENT_3D('',{s.point(centre)},{s.direction((0, 0, 1))},{s.direction((1, 0, 0))})"
        plane = s.add(f"PLANE('',{s.add(frame)})")
        items.append(s.open_patch(f"disc {style}", loop, plane))
    name = "closed_spline_edges"
    s.product(name, "MANIFOLD_SURFACE_SHAPE_REPRESENTATION", items, ctx)
    return s.text(f"{name}.step")


def beyond_bspline_edges():
    """A thin face on a B-spline arch (x in [0, 10] straight, y in [0, 10] a parabola 4 mm
    high) whose two long edges run from their common vertex just outside the patch, at
    x = -0.03 mm (an edge of a tolerant B-rep, within the 0.05 mm tolerance but beyond the
    surface's parameter range, as crankshaft_acis's are by 0.17 mm), one all along, the other
    for its last 1.8 mm. Projected onto the patch, both land on its boundary line x = 0 there,
    one over the other, and the face crossed itself ("boundary segments cross", degraded)."""
    s = Step()
    ctx = s.context()
    arch = [(0.0, 0.0), (5.0, 8.0), (10.0, 0.0)]

    def blossom(a, b):
        """The quadratic arch's blossom: (y, z) of control point b(a, b)."""
        w = [(1 - a) * (1 - b), (1 - a) * b + a * (1 - b), a * b]
        return tuple(sum(wk * q[d] for wk, q in zip(w, arch)) for d in range(2))

    net = [[s.point((10.0 * i, arch[j][0], arch[j][1])) for j in range(3)] for i in range(2)]
    rows = ",".join("(" + ",".join(r) + ")" for r in net)
    patch = s.add(f"B_SPLINE_SURFACE_WITH_KNOTS('',1,2,({rows}),.UNSPECIFIED.,.F.,.F.,.F.,"
                  "(2,2),(3,3),(0.,1.),(0.,1.),.UNSPECIFIED.)")

    def on_arch(t0, t1, xs):
        """The arch from t0 to t1 as a quadratic curve, x given at its three control points."""
        ctrl = [blossom(t0, t0), blossom(t0, t1), blossom(t1, t1)]
        pts = ",".join(s.point((x, y, z)) for x, (y, z) in zip(xs, ctrl))
        return s.add(f"B_SPLINE_CURVE_WITH_KNOTS('',2,({pts}),.UNSPECIFIED.,.F.,.F.,(3,3),(0.,1.),.UNSPECIFIED.)")

    def at(x, t):
        y, z = blossom(t, t)
        return s.add(f"VERTEX_POINT('',{s.point((x, y, z))})")
    a, b, c = at(-0.03, 0.9), at(-0.01, 0.1), at(0.5, 0.1)
    # Near their vertex the second runs 0.07 degrees off the first, on the side of the face.
    down = s.add(f"EDGE_CURVE('',{a},{b},{on_arch(0.9, 0.1, (-0.03, -0.02, -0.01))},.T.)")
    y, z = blossom(0.1, 0.1)
    across = s.add(f"EDGE_CURVE('',{b},{c},{line(s, (-0.01, y, z), (0.5, y, z))[0]},.T.)")
    back = s.add(f"EDGE_CURVE('',{c},{a},{on_arch(0.1, 0.9, (0.5, -0.015, -0.03))},.T.)")
    loop = [(down, ".T."), (across, ".T."), (back, ".T.")]
    name = "beyond_bspline_edges"
    s.product(name, "MANIFOLD_SURFACE_SHAPE_REPRESENTATION", [s.open_patch("thin face", loop, patch)], ctx)
    return s.text(f"{name}.step")


def lifted_edges_cylinder():
    """A quarter of a cylinder of radius 10 mm, 10 mm high, whose four edges (two lines, two
    arcs) lie 0.05 mm outside it, at radius 10.05 (an edge off its face, in the file, as
    t106blade_ansa's lie 0.73 mm off theirs). The mesh follows the edges, which a neighbour
    would share; refinement chased the gap at every boundary node for 12 rounds and the face
    came out degraded at 0.05 mm. The gap is the file's: reported as `boundary_gap`."""
    import math
    s = Step()
    ctx = s.context()
    r_face, r_edge, h = 10.0, 10.05, 10.0
    frame = lambda z: s.add(f"AXIS2_PLACEMENT_3D('',{s.point((0, 0, z))},{s.direction((0, 0, 1))},{s.direction((1, 0, 0))})")
    cylinder = s.add(f"CYLINDRICAL_SURFACE('',{frame(0.0)},{r_face})")
    corners = [(r_edge, 0.0, 0.0), (0.0, r_edge, 0.0), (0.0, r_edge, h), (r_edge, 0.0, h)]
    v = [s.add(f"VERTEX_POINT('',{s.point(c)})") for c in corners]
    bottom = s.add(f"EDGE_CURVE('',{v[0]},{v[1]},{s.add(f'CIRCLE({chr(39)}{chr(39)},{frame(0.0)},{r_edge})')},.T.)")
    top = s.add(f"EDGE_CURVE('',{v[3]},{v[2]},{s.add(f'CIRCLE({chr(39)}{chr(39)},{frame(h)},{r_edge})')},.T.)")
    left = s.add(f"EDGE_CURVE('',{v[1]},{v[2]},{line(s, corners[1], corners[2])[0]},.T.)")
    right = s.add(f"EDGE_CURVE('',{v[0]},{v[3]},{line(s, corners[0], corners[3])[0]},.T.)")
    loop = [(bottom, ".T."), (left, ".T."), (top, ".F."), (right, ".F.")]
    name = "lifted_edges_cylinder"
    s.product(name, "MANIFOLD_SURFACE_SHAPE_REPRESENTATION", [s.open_patch("quarter cylinder", loop, cylinder)], ctx)
    return s.text(f"{name}.step")


def circle(s, centre, axis, ref, radius):
    frame = s.add(f"AXIS2_PLACEMENT_3D('',{s.point(centre)},{s.direction(axis)},{s.direction(ref)})")
    return s.add(f"CIRCLE('',{frame},{radius})")


def vertex(s, p):
    return s.add(f"VERTEX_POINT('',{s.point(p)})")


def face(s, loops, surface, sense=".T."):
    """An ADVANCED_FACE of edge loops, each a list of (edge, orientation); the first is the
    outer bound."""
    bounds = []
    for k, loop in enumerate(loops):
        oriented = ",".join(s.add(f"ORIENTED_EDGE('',*,*,{e},{o})") for e, o in loop)
        kind = "FACE_OUTER_BOUND" if k == 0 else "FACE_BOUND"
        bounds.append(s.add(f"{kind}('',{s.add(f'EDGE_LOOP({chr(39)}{chr(39)},({oriented}))')},.T.)"))
    return s.add(f"ADVANCED_FACE('',({','.join(bounds)}),{surface},{sense})")


def window_tube():
    """A tube of radius 10 mm, 10 mm long, about +z: one cylinder face without a seam edge,
    bounded by its end circles (each a closed edge at one vertex, at angle 0) and by a window
    through its wall from angle -0.5 to 0.5 rad and 3 to 7 mm up, across angle 0. The cut
    from circle to circle cannot run through their vertices at angle 0: it would cross the
    window; their vertices, which nothing else uses, are moved to where it can."""
    import math
    s = Step()
    ctx = s.context()
    r, h, half, lo, hi = 10.0, 10.0, 0.5, 3.0, 7.0
    z, x = (0, 0, 1), (1, 0, 0)
    at = lambda a, zz: (r * math.cos(a), r * math.sin(a), zz)
    cylinder = s.add(f"CYLINDRICAL_SURFACE('',{s.add(f'AXIS2_PLACEMENT_3D({chr(39)}{chr(39)},{s.point((0, 0, 0))},{s.direction(z)},{s.direction(x)})')},{r})")
    ends = []
    for zz in (0.0, h):
        v = vertex(s, at(0.0, zz))
        ends.append(s.add(f"EDGE_CURVE('',{v},{v},{circle(s, (0, 0, zz), z, x, r)},.T.)"))
    corner = {(a, zz): vertex(s, at(a, zz)) for a in (-half, half) for zz in (lo, hi)}
    arc = {zz: s.add(f"EDGE_CURVE('',{corner[(-half, zz)]},{corner[(half, zz)]},{circle(s, (0, 0, zz), z, x, r)},.T.)")
           for zz in (lo, hi)}
    side = {a: s.add(f"EDGE_CURVE('',{corner[(a, lo)]},{corner[(a, hi)]},{line(s, at(a, lo), at(a, hi))[0]},.T.)")
            for a in (-half, half)}
    # The face lies left of its loops in (u, v): the bottom circle runs with u, the top one
    # against it, the window clockwise.
    window = [(side[-half], ".T."), (arc[hi], ".T."), (side[half], ".F."), (arc[lo], ".F.")]
    tube = face(s, [[(ends[0], ".T.")], [(ends[1], ".F.")], window], cylinder)
    shell = s.add(f"OPEN_SHELL('',({tube}))")
    model = s.add(f"SHELL_BASED_SURFACE_MODEL('window tube',({shell}))")
    s.product("window_tube", "MANIFOLD_SURFACE_SHAPE_REPRESENTATION", [model], ctx)
    return s.text("window_tube.step")


def meridian_hemisphere():
    """Closed hemispheres of radius 10 mm, each its disk and two quarter spheres that meet along
    a meridian arc from (10, 0, 0) over the pole (0, 0, 10) to (-10, 0, 0): the arc passes the
    pole in the middle of the edge, where the sphere's u turns half round. The sphere's frame
    starts u at +x, +y, -x and -y, so that the meridian lies at u = 0 and pi, at pi/2 and
    3 pi/2, and so on (which way the half turn goes was a coin toss at some of them)."""
    s = Step()
    ctx = s.context()
    r = 10.0
    z = (0, 0, 1)
    items = []
    for k, ref in enumerate([(1, 0, 0), (0, 1, 0), (-1, 0, 0), (0, -1, 0)]):
        c = (25.0 * k, 0.0, 0.0)
        at = lambda p: tuple(a + b for a, b in zip(c, p))
        place = lambda axis, x: s.add(f"AXIS2_PLACEMENT_3D('',{s.point(c)},{s.direction(axis)},{s.direction(x)})")
        sphere = s.add(f"SPHERICAL_SURFACE('',{place(z, ref)},{r})")
        disk = s.add(f"PLANE('',{place((0, 0, -1), (1, 0, 0))})")
        a, b = vertex(s, at((r, 0, 0))), vertex(s, at((-r, 0, 0)))
        equator = circle(s, c, z, (1, 0, 0), r)
        e1 = s.add(f"EDGE_CURVE('',{a},{b},{equator},.T.)")  # through +y
        e2 = s.add(f"EDGE_CURVE('',{b},{a},{equator},.T.)")  # through -y
        # In the plane y = 0: from +x up over the pole to -x.
        meridian = s.add(f"EDGE_CURVE('',{a},{b},{circle(s, c, (0, -1, 0), (1, 0, 0), r)},.T.)")
        faces = [face(s, [[(e1, ".T."), (meridian, ".F.")]], sphere),
                 face(s, [[(e2, ".T."), (meridian, ".T.")]], sphere),
                 face(s, [[(e2, ".F."), (e1, ".F.")]], disk)]
        shell = s.add(f"CLOSED_SHELL('',({','.join(faces)}))")
        items.append(s.add(f"MANIFOLD_SOLID_BREP('hemisphere {k}',{shell})"))
    s.product("meridian_hemisphere", "ADVANCED_BREP_SHAPE_REPRESENTATION", items, ctx)
    return s.text("meridian_hemisphere.step")


def far_nappe_frustum():
    """A closed frustum from radius 7 mm at z = -12 to radius 3 mm at z = -8, on the cone of
    radius 5 at z = 0 and semi-angle 45 degrees about +z: the nappe beyond the apex (z = -5),
    with a seam line and two plane caps."""
    s = Step()
    ctx = s.context()
    z, x = (0, 0, 1), (1, 0, 0)
    place = lambda zz, axis: s.add(f"AXIS2_PLACEMENT_3D('',{s.point((0, 0, zz))},{s.direction(axis)},{s.direction(x)})")
    import math
    cone = s.add(f"CONICAL_SURFACE('',{place(0.0, z)},5.,{math.pi / 4:.12f})")
    v1, v2 = vertex(s, (7, 0, -12)), vertex(s, (3, 0, -8))
    bottom = s.add(f"EDGE_CURVE('',{v1},{v1},{circle(s, (0, 0, -12), z, x, 7.0)},.T.)")
    top = s.add(f"EDGE_CURVE('',{v2},{v2},{circle(s, (0, 0, -8), z, x, 3.0)},.T.)")
    seam = s.add(f"EDGE_CURVE('',{v1},{v2},{line(s, (7, 0, -12), (3, 0, -8))[0]},.T.)")
    faces = [face(s, [[(bottom, ".T."), (seam, ".T."), (top, ".F."), (seam, ".F.")]], cone),
             face(s, [[(bottom, ".F.")]], s.add(f"PLANE('',{place(-12.0, (0, 0, -1))})")),
             face(s, [[(top, ".T.")]], s.add(f"PLANE('',{place(-8.0, z)})"))]
    brep = s.add(f"MANIFOLD_SOLID_BREP('frustum',{s.add(f'CLOSED_SHELL({chr(39)}{chr(39)},({chr(44).join(faces)}))')})")
    s.product("far_nappe_frustum", "ADVANCED_BREP_SHAPE_REPRESENTATION", [brep], ctx)
    return s.text("far_nappe_frustum.step")


def apex_cone_metres():
    """A closed cone in a file whose unit is the metre: radius 0.5 m at z = 0, its apex at
    z = -1 m, a seam line from the base circle to the apex, and the plane disk on top. On a
    cone u is an angle and v a length: one (u, v) tolerance from both extents was a hundredth
    of a radian per metre of height, and the turn at the apex, a whole period between the two
    uses of the seam, was taken for a gap to snap shut (stress 20261224:66, metre style)."""
    import math
    s = Step()
    ctx = s.context(prefix="$")
    z, x = (0, 0, 1), (1, 0, 0)
    place = lambda zz: s.add(f"AXIS2_PLACEMENT_3D('',{s.point((0, 0, zz))},{s.direction(z)},{s.direction(x)})")
    cone = s.add(f"CONICAL_SURFACE('',{place(0.0)},0.5,{math.atan(0.5):.12f})")
    base, apex = vertex(s, (0.5, 0, 0)), vertex(s, (0, 0, -1))
    circle_edge = s.add(f"EDGE_CURVE('',{base},{base},{circle(s, (0, 0, 0), z, x, 0.5)},.T.)")
    seam = s.add(f"EDGE_CURVE('',{apex},{base},{line(s, (0, 0, -1), (0.5, 0, 0))[0]},.T.)")
    faces = [face(s, [[(seam, ".T."), (circle_edge, ".F."), (seam, ".F.")]], cone),
             face(s, [[(circle_edge, ".T.")]], s.add(f"PLANE('',{place(0.0)})"))]
    brep = s.add(f"MANIFOLD_SOLID_BREP('cone',{s.add(f'CLOSED_SHELL({chr(39)}{chr(39)},({chr(44).join(faces)}))')})")
    s.product("apex_cone_metres", "ADVANCED_BREP_SHAPE_REPRESENTATION", [brep], ctx)
    return s.text("apex_cone_metres.step")


def pole_degenerate_edges():
    """Two planar B-spline patches of degree 1 whose v = 1 rows collapse to one point (a
    pole), as I-DEAS writes a key's faces: each bounded by two lines, a closed B-spline edge
    of no length at the pole (all its control points the pole, one vertex) and the line they
    share. The loop builder runs along the pole before and after that edge, and the edge's own
    (u, v) is anywhere on the pole line (k1_ideas8: a node-to-itself segment and a spike)."""
    s = Step()
    ctx = s.context()
    pole = (5.0, 10.0, 0.0)
    items = []
    for k, (x0, x1) in enumerate([(0.0, 10.0), (20.0, 30.0)]):
        tip = (pole[0] + 20.0 * k, pole[1], 0.0)
        pts = [[(x0, 0.0, 0.0), tip], [(x1, 0.0, 0.0), tip]]
        rows = ",".join("(" + ",".join(s.point(p) for p in row) + ")" for row in pts)
        surface = s.add(f"B_SPLINE_SURFACE_WITH_KNOTS('',1,1,({rows}),.UNSPECIFIED.,.F.,.F.,.F.,"
                        "(2,2),(2,2),(0.,1.),(0.,1.),.UNSPECIFIED.)")
        a, b, t = vertex(s, (x0, 0.0, 0.0)), vertex(s, (x1, 0.0, 0.0)), vertex(s, tip)
        bottom = s.add(f"EDGE_CURVE('',{a},{b},{line(s, (x0, 0.0, 0.0), (x1, 0.0, 0.0))[0]},.T.)")
        right = s.add(f"EDGE_CURVE('',{b},{t},{line(s, (x1, 0.0, 0.0), tip)[0]},.T.)")
        left = s.add(f"EDGE_CURVE('',{t},{a},{line(s, tip, (x0, 0.0, 0.0))[0]},.T.)")
        dot = ",".join(s.point(tip) for _ in range(4))
        spline = s.add(f"B_SPLINE_CURVE_WITH_KNOTS('',3,({dot}),.UNSPECIFIED.,.F.,.F.,(4,4),(0.,1.),.UNSPECIFIED.)")
        collapsed = s.add(f"EDGE_CURVE('',{t},{t},{spline},.T.)")
        loop = [(bottom, ".T."), (right, ".T."), (collapsed, ".T."), (left, ".T.")]
        items.append(s.open_patch(f"patch {k}", loop, surface))
    s.product("pole_degenerate_edges", "MANIFOLD_SURFACE_SHAPE_REPRESENTATION", items, ctx)
    return s.text("pole_degenerate_edges.step")


def pole_line_wedges():
    """Closed sphere wedges of radius 10 mm between the meridians at u = a and u = a + w (100,
    187 and 300 degrees from u = 0, and 100 degrees from u = 250 across the sphere's seam),
    each its sphere face and two half disks. The sphere face is bounded by the two meridians
    and by an edge of no length at each pole, as I-DEAS, CATIA and others write them: a
    degree-1 B-spline whose two control points are the pole, its PCURVE the line along the
    pole from one meridian's u to the other's. Projection cannot say where such an edge runs
    (at a pole u is arbitrary): only its PCURVE can (stress 20261224:23 in the `poles`
    style: a loop that ran back along the pole, meshed leniently, 1.8 E off)."""
    import math
    s = Step()
    ctx = s.context()
    uv = s.add("( GEOMETRIC_REPRESENTATION_CONTEXT(2) PARAMETRIC_REPRESENTATION_CONTEXT() "
               "REPRESENTATION_CONTEXT('2D SPACE','') )")
    r = 10.0
    z = (0.0, 0.0, 1.0)
    items = []
    for k, (start, width) in enumerate([(0, 100), (0, 187), (0, 300), (250, 100)]):
        a0, w = math.radians(start), math.radians(width)
        c = (30.0 * k, 0.0, 0.0)
        at = lambda p: tuple(x + y for x, y in zip(c, p))
        place = lambda axis, x: s.add(f"AXIS2_PLACEMENT_3D('',{s.point(c)},{s.direction(axis)},{s.direction(x)})")
        sphere = s.add(f"SPHERICAL_SURFACE('',{place(z, (1, 0, 0))},{r})")
        south, north = vertex(s, at((0, 0, -r))), vertex(s, at((0, 0, r)))
        meridian = {}
        for u in (a0, a0 + w):
            d = (math.cos(u), math.sin(u), 0.0)
            normal = (d[1], -d[0], 0.0)  # d x z: the circle runs from the south pole up
            meridian[u] = s.add(f"EDGE_CURVE('',{south},{north},{circle(s, c, normal, d, r)},.T.)")
        axis = s.add(f"EDGE_CURVE('',{south},{north},{line(s, at((0, 0, -r)), at((0, 0, r)))[0]},.T.)")

        def pole_edge(v, p, u_from, du):
            tip = s.point(at(p))
            spline = s.add(f"B_SPLINE_CURVE_WITH_KNOTS('',1,({tip},{tip}),.UNSPECIFIED.,.F.,.F.,(2,2),"
                           f"(0.,{w:.12f}),.UNSPECIFIED.)")
            origin = s.add(f"CARTESIAN_POINT('',({u_from:.12f},{v:.12f}))")
            along = s.add(f"VECTOR('',{s.add(f'DIRECTION({chr(39)}{chr(39)},({du:.1f},0.))')},1.)")
            line2d = s.add(f"LINE('',{origin},{along})")
            rep = s.add(f"DEFINITIONAL_REPRESENTATION('',({line2d}),{uv})")
            pcurve = s.add(f"PCURVE('',{sphere},{rep})")
            curve = s.add(f"SURFACE_CURVE('',{spline},({pcurve}),.PCURVE_S1.)")
            vert = south if v < 0 else north
            return s.add(f"EDGE_CURVE('',{vert},{vert},{curve},.T.)")
        bottom = pole_edge(-math.pi / 2, (0, 0, -r), a0, 1.0)
        top = pole_edge(math.pi / 2, (0, 0, r), a0 + w, -1.0)
        # In (u, v) the face lies left of bottom (+u), the far meridian (up), top (-u) and the
        # near meridian (down).
        lune = face(s, [[(bottom, ".T."), (meridian[a0 + w], ".T."), (top, ".T."), (meridian[a0], ".F.")]],
                    sphere)
        out0 = (math.sin(a0), -math.cos(a0), 0.0)
        out1 = (-math.sin(a0 + w), math.cos(a0 + w), 0.0)
        near = face(s, [[(meridian[a0], ".T."), (axis, ".F.")]], s.add(f"PLANE('',{place(out0, (0, 0, 1))})"))
        far = face(s, [[(axis, ".T."), (meridian[a0 + w], ".F.")]], s.add(f"PLANE('',{place(out1, (0, 0, 1))})"))
        shell = s.add(f"CLOSED_SHELL('',({lune},{near},{far}))")
        items.append(s.add(f"MANIFOLD_SOLID_BREP('wedge {start}+{width}',{shell})"))
    s.product("pole_line_wedges", "ADVANCED_BREP_SHAPE_REPRESENTATION", items, ctx)
    return s.text("pole_line_wedges.step")


def tiny_edge_cube():
    """The 10 mm cube with its corner (10, 10, 10) written as two vertices 2e-7 mm apart,
    joined by a line edge of that length on the two side faces that meet there, as CATIA
    wrote b2_cascade4's edge of 6e-7 mm (under a declared uncertainty of 1e-2 mm). Its two
    vertices, as two nodes, made the triangles on that edge slivers, degenerate once a GLB
    holds them in 32-bit floats (non-manifold edges there)."""
    corners = CORNERS + [(10.0, 10.0, 10.0 - 2e-7)]
    faces = [(c, plane(nrm)) for c, nrm in FACES if 7 not in c or nrm[2] == 1]
    faces.append(([2, 6, 7, 8, 3], plane((0, 1, 0))))
    faces.append(([1, 3, 8, 7, 5], plane((1, 0, 0))))
    text = solid("tiny_edge_cube", corners, faces)
    # Points are written to 1e-6 mm: the ninth corner (#14, after the context's five
    # entities) is written in full.
    old = "#14=CARTESIAN_POINT('',(10.000000,10.000000,10.000000));"
    assert old in text
    return text.replace(old, "#14=CARTESIAN_POINT('',(10.,10.,9.9999998));")


def pole_lunes_sphere():
    """A closed sphere of radius 10 mm written as I-DEAS 8 writes one: a rational B-spline
    surface (u a full turn in four quarters, v from the south pole to the north), cut into four
    lunes along the meridians at its knots; each lune bounded by its two meridians (rational
    B-spline arcs) and by a closed B-spline edge of no length at each pole, no PCURVEs, its
    loop written clockwise under FACE_OUTER_BOUND .F.. Projected, the edges of no length land
    at any u along their pole line, and the loop seemed to turn four times at the poles; the
    lune was closed the other way round and its complement meshed (k1_ideas8's face F17, 27 E
    off, `ok` by its own measure)."""
    import math
    s = Step()
    ctx = s.context()
    r, w = 10.0, math.sqrt(0.5)
    c = (0.0, 0.0, 0.0)
    # The u circle in the x-z plane, from +x towards -z; the v profile from y = -r to y = r.
    ring = [(1, 0), (1, -1), (0, -1), (-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0)]
    ring_w = [1, w, 1, w, 1, w, 1, w, 1]
    prof = [(0, -1), (1, -1), (1, 0), (1, 1), (0, 1)]
    prof_w = [1, w, 1, w, 1]
    at = lambda x, y, z: (c[0] + r * x, c[1] + r * y, c[2] + r * z)
    rows = ",".join("(" + ",".join(s.point(at(rx * px, py, rz * px)) for px, py in prof) + ")"
                    for rx, rz in ring)
    weights = ",".join("(" + ",".join(f"{a * b:.15f}" for b in prof_w) + ")" for a in ring_w)
    sphere = s.add("( BOUNDED_SURFACE() B_SPLINE_SURFACE(2,2,(" + rows + "),.SPHERICAL_SURF.,.F.,.F.,.F.) "
                   "B_SPLINE_SURFACE_WITH_KNOTS((3,2,2,2,3),(3,2,3),(0.,1.,2.,3.,4.),(0.,1.,2.),"
                   ".UNSPECIFIED.) GEOMETRIC_REPRESENTATION_ITEM() RATIONAL_B_SPLINE_SURFACE(("
                   + weights + ")) REPRESENTATION_ITEM('') SURFACE() )")
    south, north = vertex(s, at(0, -1, 0)), vertex(s, at(0, 1, 0))
    meridians = []
    for k in range(4):
        rx, rz = ring[2 * k]
        pts = ",".join(s.point(at(rx * px, py, rz * px)) for px, py in prof)
        arc = s.add(f"( BOUNDED_CURVE() B_SPLINE_CURVE(2,({pts}),.CIRCULAR_ARC.,.F.,.F.) "
                    "B_SPLINE_CURVE_WITH_KNOTS((3,2,3),(0.,1.,2.),.UNSPECIFIED.) CURVE() "
                    "GEOMETRIC_REPRESENTATION_ITEM() RATIONAL_B_SPLINE_CURVE(("
                    + ",".join(f"{x:.15f}" for x in prof_w) + ")) REPRESENTATION_ITEM('') )")
        meridians.append(s.add(f"EDGE_CURVE('',{south},{north},{arc},.T.)"))

    def dot(vert, p):
        spline = s.add(f"B_SPLINE_CURVE_WITH_KNOTS('',1,({s.point(p)},{s.point(p)}),.POLYLINE_FORM.,"
                       ".F.,.F.,(2,2),(0.,1.),.UNSPECIFIED.)")
        return s.add(f"EDGE_CURVE('',{vert},{vert},{spline},.T.)")
    faces = []
    for k in range(4):
        # Counter-clockwise in (u, v) the lune [k, k+1] runs along the south pole, up the
        # meridian k+1, along the north pole and down the meridian k; written the other way
        # round, with its bound reversed, as I-DEAS did.
        loop = [(dot(south, at(0, -1, 0)), ".T."), (meridians[k], ".T."),
                (dot(north, at(0, 1, 0)), ".T."), (meridians[(k + 1) % 4], ".F.")]
        oriented = ",".join(s.add(f"ORIENTED_EDGE('',*,*,{e},{o})") for e, o in loop)
        bound = s.add(f"FACE_OUTER_BOUND('',{s.add(f'EDGE_LOOP({chr(39)}{chr(39)},({oriented}))')},.F.)")
        faces.append(s.add(f"ADVANCED_FACE('',({bound}),{sphere},.T.)"))
    brep = s.add(f"MANIFOLD_SOLID_BREP('sphere',{s.add(f'CLOSED_SHELL({chr(39)}{chr(39)},({chr(44).join(faces)}))')})")
    s.product("pole_lunes_sphere", "ADVANCED_BREP_SHAPE_REPRESENTATION", [brep], ctx)
    return s.text("pole_lunes_sphere.step")


def main():
    out = {"trims_prism.step": trims_prism(), "split_edge_cube.step": split_edge_cube(),
           "swept_closed_profiles.step": swept_closed_profiles(), "cone_sectors.step": cone_sectors(),
           "torus_patches.step": torus_patches(), "cone_patches.step": cone_patches(),
           "whole_spheres.step": whole_spheres("1.E-07"),
           "whole_spheres_coarse.step": whole_spheres("2."),
           "slit_plate.step": slit_plate(),
           "closed_spline_edges.step": closed_spline_edges(),
           "beyond_bspline_edges.step": beyond_bspline_edges(),
           "shifted_lines_cube.step": shifted_lines_cube(),
           "lifted_edges_cylinder.step": lifted_edges_cylinder(),
           "window_tube.step": window_tube(),
           "meridian_hemisphere.step": meridian_hemisphere(),
           "far_nappe_frustum.step": far_nappe_frustum(),
           "apex_cone_metres.step": apex_cone_metres(),
           "pole_degenerate_edges.step": pole_degenerate_edges(),
           "pole_line_wedges.step": pole_line_wedges(),
           "pole_lunes_sphere.step": pole_lunes_sphere(),
           "tiny_edge_cube.step": tiny_edge_cube()}
    folder = pathlib.Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "fixtures"
    for name, text in out.items():
        (folder / name).write_text(text)
        print(f"fixtures/{name}: {text.count(chr(10))} lines")


if __name__ == "__main__":
    main()
