#!/usr/bin/env python3
"""Writes the project's IGES fixtures into fixtures/:

- models of build123d written by OpenCASCADE's IGES writer in both its modes
  (`write.iges.brep.mode` 0: loose trimmed surfaces, 144 with 142, which bubblemesh must sew;
  1: the B-rep of 186 / 514 / 510 / 508 / 504 / 502): iges_bracket_faces.igs,
  iges_bracket_brep.igs (a plate with a hole and filleted edges), iges_knob_faces.igs (a
  cylinder with a sphere on top);
- hand-written files for entities OpenCASCADE's writer does not write: iges_splines.igs (a
  parametric spline surface, 114, trimmed by a parametric spline curve, 112, in its
  parameter space), iges_swept.igs (a surface of revolution, 120, a tabulated cylinder,
  122, of arcs and lines, and a ruled surface, 118, between a line and a B-spline), iges_subfigures.igs (a bounded surface, 143 with 141, bounded by
  copious data, 106, in a subfigure definition, 308, placed twice by 408, with a name, 406
  form 15, and a colour, 314), iges_fitted_tips.igs (a bare 128 whose ends are lines along
  which S_u vanishes, as fitted patches end);
- damaged files for the error paths: bad_iges_short_line.igs, bad_iges_section.igs,
  bad_iges_pointer.igs, bad_iges_truncated.igs.

Run after scripts/setup-python.sh:  .venv/bin/python scripts/make_iges_fixtures.py
The output is deterministic: OpenCASCADE's writer is given a fixed date, so re-running it
changes nothing.
"""
import pathlib
import re

import build123d as bd
from OCP.IGESControl import IGESControl_Controller, IGESControl_Writer
from OCP.Interface import Interface_Static

OUT = pathlib.Path(__file__).resolve().parent.parent / "fixtures"


# ---- OpenCASCADE's writer ------------------------------------------------------------------

def bracket():
    plate = bd.Box(40, 24, 6) - bd.Pos(8, 0, 0) * bd.Cylinder(5, 6)
    return bd.fillet(plate.edges().filter_by(bd.Axis.Z), 3)


def knob():
    return bd.Cylinder(8, 10) + bd.Pos(0, 0, 5) * bd.Sphere(6)


def write_occ(shape, path, brep_mode):
    IGESControl_Controller.Init_s()
    Interface_Static.SetIVal_s("write.iges.brep.mode", brep_mode)
    Interface_Static.SetCVal_s("write.iges.unit", "MM")
    w = IGESControl_Writer("MM", brep_mode)
    w.AddShape(shape.wrapped)
    w.ComputeModel()
    tmp = path.with_suffix(".tmp")
    if not w.Write(str(tmp)):
        raise SystemExit(f"{path}: OpenCASCADE could not write it")
    # The Global section's dates (fields 18 and 25) fixed, so the file is reproducible.
    text = tmp.read_text()
    tmp.unlink()
    lines = text.splitlines()
    g = "".join(l[:72] for l in lines if len(l) >= 73 and l[72] == "G")
    g = re.sub(r"15H\d{8}\.\d{6}", "15H20260101.000000", g)
    g = re.sub(r"13H\d{6}\.\d{6}", "13H260101.000000", g)
    glines = [g[i:i + 72] for i in range(0, len(g), 72)]
    rest = [l for l in lines if not (len(l) >= 73 and l[72] == "G")]
    starts = [l for l in rest if l[72:73] == "S"]
    others = [l for l in rest if l[72:73] not in ("S", "T")]
    out = starts + [f"{t:<72}G{i + 1:>7}" for i, t in enumerate(glines)] + others
    counts = {k: sum(1 for l in out if l[72:73] == k) for k in "SGDP"}
    out.append(f"S{counts['S']:>7}G{counts['G']:>7}D{counts['D']:>7}P{counts['P']:>7}".ljust(72)
               + "T      1")
    path.write_text("\n".join(out) + "\n")


# ---- a writer for hand-made files ------------------------------------------------------------

class Writer:
    """Entities in directory order; `add` returns the entity's pointer (its DE number)."""

    def __init__(self):
        self.specs = []

    def add(self, kind, params, form=0, status="00000000", transform=0, color=0):
        self.specs.append(dict(kind=kind, form=form, params=params, status=status,
                               transform=transform, color=color))
        return 2 * len(self.specs) - 1

    def sub(self, kind, params, form=0, status="00010000", **kw):
        return self.add(kind, params, form, status=status, **kw)

    def text(self):
        def rec(t, letter, n):
            return f"{t:<72}{letter}{n:>7}"
        out = [rec("bubblemesh fixture (scripts/make_iges_fixtures.py)", "S", 1)]
        def h(t):
            return f"{len(t)}H{t}"
        g = (f"1H,,1H;,{h('bubblemesh')},{h('fixture.igs')},{h('bubblemesh')},{h('1.0')},32,38,6,"
             f"308,15,{h('bubblemesh')},1.,2,2HMM,1,1.,15H20260101.000000,1.E-6,1000.,"
             f"{h('bubblemesh')},{h('bubblemesh')},11,0,15H20260101.000000;")
        gl = chunks(g, 72)
        out += [rec(t, "G", i + 1) for i, t in enumerate(gl)]
        d, p, line = [], [], 1
        for i, s in enumerate(self.specs):
            de = 2 * i + 1
            lines = chunks(f"{s['kind']},{s['params']};", 64)
            d.append(rec(f"{s['kind']:>8}{line:>8}{0:>8}{0:>8}{0:>8}{0:>8}{s['transform']:>8}"
                         f"{0:>8}{s['status']:>8}", "D", de))
            d.append(rec(f"{s['kind']:>8}{0:>8}{s['color']:>8}{len(lines):>8}{s['form']:>8}"
                         f"{'':>8}{'':>8}{'':>8}{0:>8}", "D", de + 1))
            for t in lines:
                p.append(rec(f"{t:<64}{de:>8}", "P", line))
                line += 1
        out += d + p
        out.append(rec(f"S{1:>7}G{len(gl):>7}D{len(d):>7}P{len(p):>7}", "T", 1))
        return "\n".join(out) + "\n"


def chunks(text, n):
    out = []
    while len(text) > n:
        cut = text.rfind(",", 0, n)
        cut = n if cut < 0 else cut + 1
        out.append(text[:cut])
        text = text[cut:]
    out.append(text)
    return out


def num(*xs):
    return ",".join(repr(float(x)) for x in xs)


def splines():
    """A bicubic spline surface of 2 x 1 patches over [0, 2] x [0, 1] (z = u^2 v / 4 on the
    first, its continuation on the second), trimmed by a spline curve in its parameter space:
    a closed loop of two cubic segments inside the domain."""
    w = Writer()

    def coef(pairs):
        v = [0.0] * 16
        for k, x in pairs:
            v[k] = x
        return v
    # Index 4 b + a multiplies s^a t^b; s = u - u_i.
    x1, x2 = coef([(1, 1.0)]), coef([(0, 1.0), (1, 1.0)])
    y = coef([(4, 1.0)])
    z1 = coef([(6, 0.25)])
    z2 = coef([(4, 0.25), (5, 0.5), (6, 0.25)])
    params = [3, 1, 2, 1, 0, 1, 2, 0, 1]
    for x, z in ((x1, z1), (x2, z2)):
        params += x + y + z + [0.0] * 48
    params += [0.0] * 96
    surf = w.sub(114, ",".join(str(v) for v in params))
    # The trimming curve in (u, v): from (0.2, 0.2) along the bottom to (1.8, 0.2), then back
    # over the top through (1.0, 0.9): two cubic segments, t in [0, 1] and [1, 2].
    seg1 = [0.2, 1.6, 0.0, 0.0, 0.2, 0.0, 0.0, 0.0, 0, 0, 0, 0]
    # x = 1.8 - 1.6 s, y = 0.2 + 2.8 s - 2.8 s^2 (back at 0.2 at s = 1, 0.9 at s = 1/2).
    seg2 = [1.8, -1.6, 0.0, 0.0, 0.2, 2.8, -2.8, 0.0, 0, 0, 0, 0]
    curve = w.sub(112, ",".join(str(v) for v in [3, 1, 2, 2, 0.0, 1.0, 2.0] + seg1 + seg2 + [0] * 12),
                  status="00010500")
    on = w.sub(142, f"1,{surf},{curve},0,1")
    w.add(144, f"{surf},1,0,{on}")
    return w.text()


def swept():
    """A surface of revolution (120): a line parallel to the axis turned all the way round (a
    cylinder of radius 5, height 10); a tabulated cylinder (122): a half circle of radius 4
    drawn along z by 6 mm, beside it; and a ruled surface (118) between a line and a
    B-spline."""
    w = Writer()
    axis = w.sub(110, num(0, 0, 0, 0, 0, 1))
    gen = w.sub(110, num(5, 0, 0, 5, 0, 10))
    w.add(120, f"{axis},{gen},0.,6.283185307179586")
    arc = w.sub(100, num(0, 20, 0, 24, 0, 16, 0))
    w.add(122, f"{arc}," + num(24, 0, 6))
    # A ruled surface (118, form 1) between a line and a quadratic B-spline run the other way.
    line = w.sub(110, num(30, 0, 0, 30, 10, 0))
    spline = w.sub(126, "2,2,0,0,1,0," + num(0, 0, 0, 1, 1, 1, 1, 1, 1) + ","
                   + num(34, 10, 3, 36, 5, 5, 34, 0, 3, 0, 1, 0, 0, 0))
    w.add(118, f"{line},{spline},1,0", form=1)
    return w.text()


def fitted_tips():
    """A bare rational B-spline surface (128), cubic by quadratic, shaped as fitted patches end
    (surf114_unknown's): a curved strip whose first two and last two rows of control points
    coincide, so S_u vanishes along both ends, which are lines of 0.6 mm, not points."""
    w = Writer()
    xs, widths, zs = [0, 0, 3, 7, 10, 10], [0.6, 0.6, 4, 4, 0.6, 0.6], [0, 0, 1.5, 1.5, 0, 0]
    knots = [0, 0, 0, 0, 1 / 3, 2 / 3, 1, 1, 1, 1] + [0, 0, 0, 1, 1, 1]
    pts = []
    for j in range(3):
        for x, width, z in zip(xs, widths, zs):
            pts += [x, width * (j - 1) / 2, z + (0.1 * width if j == 1 else 0.0)]
    w.add(128, "5,2,3,2,0,0,1,0,0," + num(*knots, *[1.0] * 18, *pts, 0, 1, 0, 1))
    return w.text()


def subfigures():
    """A bounded surface (143) on a plane (108), bounded (141) by a closed polyline (106 form
    12: an L-shaped outline), inside a subfigure definition (308) placed twice (408), named
    (406 form 15) and coloured (314)."""
    w = Writer()
    plane = w.sub(108, "0.,0.,1.,0.,0,0.,0.,0.,0.")
    outline = [(0, 0), (6, 0), (6, 2), (2, 2), (2, 5), (0, 5), (0, 0)]
    pts = ",".join(num(x, y, 0) for x, y in outline)
    poly = w.sub(106, f"2,{len(outline)},{pts}", form=12)
    bound = w.sub(141, f"0,0,{plane},1,{poly},1,0")
    name = w.sub(406, "1,6HL-part", form=15)
    colour = w.sub(314, "80.,40.,10.,6Hbronze")
    face = w.add(143, f"0,{plane},1,{bound},0,1,{name}", status="00010000", color=-colour)
    definition = w.add(308, f"0,6HL-part,1,{face}", status="00000200")
    w.add(408, f"{definition},0.,0.,0.,1.")
    w.add(408, f"{definition},10.,0.,0.,1.")
    return w.text()


def damaged(good):
    """The damaged variants of a good file's text."""
    lines = good.splitlines()
    d_first = next(i for i, l in enumerate(lines) if l[72] == "D")
    p_first = next(i for i, l in enumerate(lines) if l[72] == "P")
    short = lines[:]
    short[p_first] = short[p_first][:60]
    section = lines[:]
    section[d_first + 2] = section[d_first + 2][:72] + "X" + section[d_first + 2][73:]
    pointer = lines[:]
    first = pointer[d_first]
    pointer[d_first] = first[:8] + f"{9999:>8}" + first[16:]
    truncated = lines[:p_first + 1]
    return {
        "bad_iges_short_line.igs": "\n".join(short) + "\n",
        "bad_iges_section.igs": "\n".join(section) + "\n",
        "bad_iges_pointer.igs": "\n".join(pointer) + "\n",
        "bad_iges_truncated.igs": "\n".join(truncated) + "\n",
    }


def main():
    write_occ(bracket(), OUT / "iges_bracket_faces.igs", 0)
    write_occ(bracket(), OUT / "iges_bracket_brep.igs", 1)
    write_occ(knob(), OUT / "iges_knob_faces.igs", 0)
    made = {"iges_splines.igs": splines(), "iges_swept.igs": swept(),
            "iges_subfigures.igs": subfigures(), "iges_fitted_tips.igs": fitted_tips()}
    made.update(damaged(made["iges_swept.igs"]))
    for name, text in made.items():
        (OUT / name).write_text(text)
    for name in ["iges_bracket_faces.igs", "iges_bracket_brep.igs", "iges_knob_faces.igs", *made]:
        print(OUT / name)


if __name__ == "__main__":
    main()
