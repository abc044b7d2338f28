#!/usr/bin/env python3
"""Cross-checks a triangle mesh of a STEP model against the exact B-rep, with OpenCASCADE (OCP,
as build123d installs it), and optionally against OpenCASCADE's own BRepMesh at the same
tolerance.

    .venv/bin/python scripts/crosscheck.py MODEL.step MESH.{glb,gltf,obj} --tolerance E
        [--occ] [--json] [--check] [--samples N] [--seed S]

MESH is bubblemesh's output (or any OBJ, or glTF/GLB in metres with +Y up, which is converted
back to millimetres with +Z up). The B-rep is read at a precision of E / 100 (`read_reference`:
the pcurves OpenCASCADE builds where a file has none follow their edges to that precision, not
to the file's declared accuracy), and its largest edge tolerance is reported. Reported, for the
mesh (and with --occ for BRepMesh_IncrementalMesh at linear deflection E, angular 0.5 rad,
parallel, timed):

- mesh -> exact: distance from dense samples of every triangle (its vertices, edge midpoints,
  centroid and two random barycentric points) to the nearest B-rep face, each by projection
  onto the face's surface (OpenCASCADE's extrema search on a tree of surface samples) and a
  test that the foot lies inside the face, else BRepExtrema's exact point-face distance; the
  projection can miss the nearest foot on a B-spline (which only overestimates), so the
  largest values are then made exact, worst first, until the maximum is certain: max (exact)
  and RMS;
- exact -> mesh: distance from area-uniform samples of every exact face (at least 8 per face,
  so a missing small face shows) to the nearest triangle: max and RMS;
- surface area against OpenCASCADE's exact area, and for solids the enclosed volume against
  the exact volume, with the error the chord tolerance explains: |dV| <= E * A, and
  |dA| <= 2 E * integral of the largest principal curvature over the faces (an inscribed
  mesh of a surface of radius R loses at most 2 E / R of its area) + 2 E * (length of all
  edges: the strip between a boundary chord and its curve is at most E wide, on both faces
  of the edge) + 1e-6 A;
- watertightness: vertices at identical coordinates are one vertex (exact equality, no
  tolerance) within each body (a glTF node, an OBJ object; a BRepMesh face's solid), as two
  parts of an assembly that touch share positions, not edges; boundary edges (used once),
  non-manifold edges (more than twice, or twice the same way: misoriented), degenerate
  triangles (repeated vertex or zero area). Boundary edges are allowed only where the B-rep
  itself has free edges.

--check exits with 1 unless the mesh passes: watertight as above, mesh -> exact max <= 1.05 E
(the 5% allow for the samples between the points a mesher checks), exact -> mesh max <= 2 E,
area and volume errors within their bounds. --json prints one JSON object.
"""
import argparse
import json
import math
import pathlib
import struct
import sys
import time

import numpy as np
from scipy.spatial import cKDTree

from OCP.BRep import BRep_Tool
from OCP.BRepBndLib import BRepBndLib
from OCP.BRepBuilderAPI import BRepBuilderAPI_MakeVertex
from OCP.BRepExtrema import BRepExtrema_DistShapeShape
from OCP.BRepGProp import BRepGProp
from OCP.BRepMesh import BRepMesh_IncrementalMesh
from OCP.BRepTools import BRepTools
from OCP.Bnd import Bnd_Box
from OCP.GProp import GProp_GProps
from OCP.Extrema import Extrema_ExtAlgo_Tree
from OCP.GeomAPI import GeomAPI_ProjectPointOnSurf
from OCP.GeomLProp import GeomLProp_SLProps
from OCP.IFSelect import IFSelect_RetDone
from OCP.IntTools import IntTools_FClass2d
from OCP.Interface import Interface_Static
from OCP.STEPControl import STEPControl_Controller, STEPControl_Reader
from OCP.TopAbs import TopAbs_EDGE, TopAbs_FACE, TopAbs_OUT, TopAbs_REVERSED, TopAbs_SHELL, TopAbs_SOLID, TopAbs_VERTEX
from OCP.TopExp import TopExp_Explorer
from OCP.TopLoc import TopLoc_Location
from OCP.TopoDS import TopoDS
from OCP.gp import gp_Pnt, gp_Pnt2d, gp_Vec


# ---- input -------------------------------------------------------------------------------

def largest_curvature(surface, u, v, tolerance):
    """The largest principal curvature's magnitude of `surface` at (u, v), capped at 1 / E
    (None where it is not defined)."""
    lp = GeomLProp_SLProps(surface, u, v, 2, 1e-9)
    if not lp.IsCurvatureDefined():
        return None
    return min(max(abs(lp.MaxCurvature()), abs(lp.MinCurvature())), 1.0 / tolerance)


def read_shape(path, precision=None, kind="STEP"):
    """The shape OpenCASCADE's STEP or IGES reader (`kind`) transfers from `path`, read at
    `precision` mm when given, else at the file's own declared accuracy (OpenCASCADE's
    default). RuntimeError where it cannot read the file."""
    from OCP.IGESControl import IGESControl_Controller, IGESControl_Reader

    controller, reader_type = {
        "STEP": (STEPControl_Controller, STEPControl_Reader),
        "IGES": (IGESControl_Controller, IGESControl_Reader),
    }[kind]
    controller.Init_s()
    Interface_Static.SetIVal_s("read.precision.mode", 0 if precision is None else 1)
    if precision is not None:
        Interface_Static.SetRVal_s("read.precision.val", float(precision))
    reader = reader_type()
    if reader.ReadFile(str(path)) != IFSelect_RetDone:
        raise RuntimeError(f"{path}: OpenCASCADE cannot read this {kind} file")
    reader.TransferRoots()
    return reader.OneShape()


def read_step(path, precision=None):
    """The file's shape, read at `precision` when given (mm; should OpenCASCADE take it in an
    inch file's unit, E / 100 means 0.25 E, still below E), else at the file's own declared
    accuracy (OpenCASCADE's default). The reference for a tolerance E is read at E / 100
    (`read_reference`): where a file has no pcurves, OpenCASCADE computes them to the read
    precision, and a file's declared accuracy can exceed E (screw_fusion declares 0.01 mm, and
    the pcurves built from it stray 1.75 E across the surface from their edges, so the reference
    faces ended short of the edges their neighbours meet)."""
    try:
        return read_shape(path, precision, "STEP")
    except RuntimeError as err:
        raise SystemExit(str(err)) from None


def reference_precision(tolerance):
    """The read precision of the reference shape for tolerance E (see `read_step`)."""
    return tolerance / 100.0


def read_reference(path, tolerance, loose=None):
    """The exact shape to judge a mesh at tolerance E against: read at `reference_precision`,
    unless that loses faces the file's own precision keeps (b1_euclid: 414 faces instead of
    415), then at the file's precision, with a warning. `loose`: the file already read at its
    own precision, if the caller has it (else it is read here)."""
    precise = read_step(path, reference_precision(tolerance))
    if loose is None:
        loose = read_step(path)
    if len(faces_of(precise)) < len(faces_of(loose)):
        print(f"{path}: read at E / 100 OpenCASCADE keeps {len(faces_of(precise))} of "
              f"{len(faces_of(loose))} faces; the reference is read at the file's precision",
              file=sys.stderr)
        return loose
    return precise


def read_obj(path):
    """Positions (mm), triangles and each vertex's body (its `o` object) of an OBJ file
    (`f a b c`, `f a//n ...`, 1-based)."""
    positions, triangles, body = [], [], []
    objects = -1
    for line in pathlib.Path(path).read_text().splitlines():
        parts = line.split()
        if not parts:
            continue
        if parts[0] == "o":
            objects += 1
        if parts[0] == "v":
            positions.append([float(x) for x in parts[1:4]])
            body.append(max(objects, 0))
        elif parts[0] == "f":
            ids = [int(p.split("/")[0]) for p in parts[1:]]
            ids = [i - 1 if i > 0 else len(positions) + i for i in ids]
            for k in range(1, len(ids) - 1):  # fan any polygon
                triangles.append([ids[0], ids[k], ids[k + 1]])
    return (np.array(positions, float).reshape(-1, 3), np.array(triangles, np.int64).reshape(-1, 3),
            np.array(body, np.int64))


def _gltf_document(path):
    data = pathlib.Path(path).read_bytes()
    if data[:4] == b"glTF":
        (json_len,) = struct.unpack_from("<I", data, 12)
        doc = json.loads(data[20:20 + json_len])
        at = 20 + json_len
        bin_chunk = b""
        if at < len(data):
            (bin_len,) = struct.unpack_from("<I", data, at)
            bin_chunk = data[at + 8:at + 8 + bin_len]
        buffers = [bin_chunk]
    else:
        import base64
        doc = json.loads(data)
        buffers = []
        for b in doc.get("buffers", []):
            uri = b["uri"]
            if uri.startswith("data:"):
                buffers.append(base64.b64decode(uri.split(",", 1)[1]))
            else:
                buffers.append((pathlib.Path(path).parent / uri).read_bytes())
    return doc, buffers


def _accessor(doc, buffers, index):
    a = doc["accessors"][index]
    view = doc["bufferViews"][a["bufferView"]]
    comps = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[a["type"]]
    dtype = {5126: np.float32, 5125: np.uint32, 5123: np.uint16, 5121: np.uint8}[a["componentType"]]
    item = np.dtype(dtype).itemsize * comps
    stride = view.get("byteStride", item)
    start = view.get("byteOffset", 0) + a.get("byteOffset", 0)
    raw = buffers[view["buffer"]]
    out = np.empty((a["count"], comps), dtype)
    for k in range(a["count"]):
        out[k] = np.frombuffer(raw, dtype, comps, start + k * stride)
    return out


def _node_matrix(node):
    if "matrix" in node:
        return np.array(node["matrix"], float).reshape(4, 4).T
    m = np.eye(4)
    if "scale" in node:
        m = np.diag(list(node["scale"]) + [1.0]) @ m
    if "rotation" in node:
        x, y, z, w = node["rotation"]
        r = np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
        rm = np.eye(4)
        rm[:3, :3] = r
        m = rm @ m
    if "translation" in node:
        t = np.eye(4)
        t[:3, 3] = node["translation"]
        m = t @ m
    return m


def read_gltf(path):
    """Positions (mm, +Z up), triangles and each vertex's body (the node that places it) of
    every mesh primitive of the default scene."""
    doc, buffers = _gltf_document(path)
    positions, triangles, bodies = [], [], []
    count = 0
    placed = 0

    def visit(index, parent):
        nonlocal count, placed
        node = doc["nodes"][index]
        m = parent @ _node_matrix(node)
        if "mesh" in node:
            placed += 1
            for prim in doc["meshes"][node["mesh"]]["primitives"]:
                p = _accessor(doc, buffers, prim["attributes"]["POSITION"]).astype(float)
                p = (m @ np.c_[p, np.ones(len(p))].T).T[:, :3]
                if "indices" in prim:
                    idx = _accessor(doc, buffers, prim["indices"]).astype(np.int64).reshape(-1, 3)
                else:
                    idx = np.arange(len(p)).reshape(-1, 3)
                positions.append(p)
                triangles.append(idx + count)
                bodies.append(np.full(len(p), placed - 1, np.int64))
                count += len(p)
        for c in node.get("children", []):
            visit(c, m)

    scene = doc["scenes"][doc.get("scene", 0)]
    for n in scene["nodes"]:
        visit(n, np.eye(4))
    p = np.concatenate(positions) if positions else np.zeros((0, 3))
    t = np.concatenate(triangles) if triangles else np.zeros((0, 3), np.int64)
    # glTF metres, +Y up -> CAD millimetres, +Z up: (x, y, z) -> (x, -z, y) * 1000.
    p = np.c_[p[:, 0], -p[:, 2], p[:, 1]] * 1000.0
    return p, t, (np.concatenate(bodies) if bodies else np.zeros(0, np.int64))


def read_mesh(path):
    suffix = pathlib.Path(path).suffix.lower()
    if suffix == ".obj":
        return read_obj(path)
    if suffix in (".glb", ".gltf"):
        return read_gltf(path)
    raise SystemExit(f"{path}: not an OBJ, glTF or GLB file")


def diagonal(shape):
    """The bounding-box diagonal of a shape's faces (mm), as OpenCASCADE measures it: what
    relative tolerances are fractions of. Faces only: key_catia5r5 also holds edges out to
    1e6 mm (reference planes drawn as rectangles), which made E 2.8 m on a 120 mm part."""
    box = Bnd_Box()
    for f in faces_of(shape):
        BRepBndLib.Add_s(f, box)
    lo, hi = box.CornerMin(), box.CornerMax()
    return float(np.linalg.norm([hi.X() - lo.X(), hi.Y() - lo.Y(), hi.Z() - lo.Z()]))


# ---- OpenCASCADE's own mesh --------------------------------------------------------------

def faces_of(shape):
    out = []
    exp = TopExp_Explorer(shape, TopAbs_FACE)
    while exp.More():
        out.append(TopoDS.Face(exp.Current()))
        exp.Next()
    return out


def face_triangulation(f):
    """The triangulation BRepMesh left on a face: node positions (placed) and 0-based
    triangles, or None."""
    loc = TopLoc_Location()
    tri = BRep_Tool.Triangulation_s(f, loc)
    if tri is None or tri.NbTriangles() == 0:
        return None
    trsf = loc.Transformation()
    p = np.array([[q.X(), q.Y(), q.Z()] for q in
                  (tri.Node(i).Transformed(trsf) for i in range(1, tri.NbNodes() + 1))])
    t = np.array([[tri.Triangle(i).Value(k) for k in (1, 2, 3)]
                  for i in range(1, tri.NbTriangles() + 1)], np.int64) - 1
    return p, t


def occ_triangles(shape):
    """The triangulations BRepMesh left on the faces, oriented by each face, and each node's
    body (the solid the face bounds; one more for faces of no solid)."""
    owned = []  # (face, body): the faces of each solid, then those of no solid
    exp = TopExp_Explorer(shape, TopAbs_SOLID)
    solids = 0
    while exp.More():
        solids += 1
        owned += [(f, solids) for f in faces_of(exp.Current())]
        exp.Next()
    loose = TopExp_Explorer(shape, TopAbs_FACE, TopAbs_SOLID)
    while loose.More():
        owned.append((TopoDS.Face(loose.Current()), 0))
        loose.Next()
    positions, triangles, bodies = [], [], []
    count = 0
    for f, body in owned:
        found = face_triangulation(f)
        if found is None:
            continue
        p, t = found
        if f.Orientation() == TopAbs_REVERSED:
            t = t[:, [0, 2, 1]]
        positions.append(p)
        triangles.append(t + count)
        bodies.append(np.full(len(p), body, np.int64))
        count += len(p)
    p = np.concatenate(positions) if positions else np.zeros((0, 3))
    t = np.concatenate(triangles) if triangles else np.zeros((0, 3), np.int64)
    return p, t, (np.concatenate(bodies) if bodies else np.zeros(0, np.int64))


def occ_mesh(shape, tolerance):
    BRepTools.Clean_s(shape)
    start = time.perf_counter()
    BRepMesh_IncrementalMesh(shape, tolerance, False, 0.5, True)
    seconds = time.perf_counter() - start
    p, t, body = occ_triangles(shape)
    BRepTools.Clean_s(shape)
    return p, t, seconds, body


# ---- measures ----------------------------------------------------------------------------

def topology(p, t, body=None):
    """Boundary, non-manifold and degenerate counts, vertices welded by exact equality within
    each body (`body`: per vertex; two parts of an assembly that touch share positions, not
    edges)."""
    key = p if body is None or len(body) != len(p) else np.c_[body, p]
    _, weld = np.unique(key, axis=0, return_inverse=True)
    weld = weld.reshape(-1)
    w = weld[t]
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    area2 = np.linalg.norm(np.cross(b - a, c - a), axis=1)
    degenerate = int(np.sum((w[:, 0] == w[:, 1]) | (w[:, 1] == w[:, 2]) | (w[:, 2] == w[:, 0])
                            | (area2 == 0.0)))
    e = np.concatenate([w[:, [0, 1]], w[:, [1, 2]], w[:, [2, 0]]])
    forward = e[:, 0] < e[:, 1]
    key = np.sort(e, axis=1)
    uniq, inverse, counts = np.unique(key, axis=0, return_inverse=True, return_counts=True)
    inverse = inverse.reshape(-1)
    fwd = np.bincount(inverse, weights=forward, minlength=len(uniq))
    boundary = int(np.sum(counts == 1))
    opposed = (counts == 2) & (fwd != 1)
    nonmanifold = int(np.sum((counts > 2) | opposed))
    # opposed_edges: edges whose two triangles run them the same way (their faces disagree in
    # sense), part of nonmanifold_edges.
    return {"vertices": int(weld.max() + 1) if len(weld) else 0, "triangles": int(len(t)),
            "boundary_edges": boundary, "nonmanifold_edges": nonmanifold,
            "opposed_edges": int(np.sum(opposed)),
            "degenerate_triangles": degenerate}


def mesh_area_volume(p, t):
    a, b, c = p[t[:, 0]], p[t[:, 1]], p[t[:, 2]]
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1).sum()
    volume = np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0
    return float(area), float(volume)


class ExactFaces:
    """Distance from points to the nearest face of a shape (see the module docstring)."""

    def __init__(self, shape, margin, verify_above=0.0):
        # Only values above this are made exact (the pass mark's neighbourhood suffices).
        self.verify_above = verify_above
        self.uncertified = 0
        self.shape = shape
        self.faces = faces_of(shape)
        self.margin = margin
        boxes = []
        for f in self.faces:
            box = Bnd_Box()
            # The union of both of OpenCASCADE's boxes, each of which can fall short of the
            # face, so points on it were measured against its neighbours: BRepBndLib.Add's box
            # of a thin torus strip stopped 0.2 mm short (stress model 2:358: a correct mesh
            # failed at 2.6 E), AddOptimal's of a 295-degree revolution 1.9 mm short of its
            # own triangulation (3:259: 69 E).
            BRepBndLib.AddOptimal_s(f, box, False, False)
            BRepBndLib.Add_s(f, box, False)
            if box.IsVoid():
                boxes.append((0, 0, 0, -1, -1, -1))
            else:
                lo, hi = box.CornerMin(), box.CornerMax()
                boxes.append((lo.X(), lo.Y(), lo.Z(), hi.X(), hi.Y(), hi.Z()))
        self.lo = np.array([b[:3] for b in boxes], float)
        self.hi = np.array([b[3:] for b in boxes], float)
        self._proj = {}

    def _tools(self, i):
        if i not in self._proj:
            f = self.faces[i]
            surface = BRep_Tool.Surface_s(f)
            u0, u1, v0, v1 = BRepTools.UVBounds_s(f)
            proj = GeomAPI_ProjectPointOnSurf()
            # The tree of surface samples, not the default gradient search from a grid: the
            # same maxima at a third of the stress campaign's time (a swept B-spline face,
            # 2000 points: 0.33 s against 2.9).
            proj.Init(surface, u0, u1, v0, v1, Extrema_ExtAlgo_Tree)
            self._proj[i] = (proj, IntTools_FClass2d(f, 1e-7), surface)
        return self._proj[i]

    def projected(self, i, q):
        """Distance from q to face i by projection onto its surface when the foot is inside the
        face, else None. (The extrema search can miss the nearest foot on a B-spline, which only
        overestimates: `distances` makes the largest values exact.)"""
        proj, classifier, _ = self._tools(i)
        proj.Perform(q)
        if proj.NbPoints() > 0:
            u, v = proj.LowerDistanceParameters()
            if classifier.Perform(gp_Pnt2d(u, v)) != TopAbs_OUT:
                return proj.LowerDistance()
        return None

    def exact_distance(self, i, q):
        d = BRepExtrema_DistShapeShape(BRepBuilderAPI_MakeVertex(q).Vertex(), self.faces[i])
        return d.Value() if d.IsDone() else math.inf

    def face_distance(self, i, q):
        d = self.projected(i, q)
        return self.exact_distance(i, q) if d is None else d

    def nearest(self, q, cand):
        """Distance to the nearest of the candidate faces: projections first; the exact
        distance to faces whose foot fell outside is needed only if no projection is already
        within `verify_above`."""
        best, outside = math.inf, []
        for i in cand:
            d = self.projected(i, q)
            if d is None:
                outside.append(i)
            else:
                best = min(best, d)
        if best > self.verify_above:
            for i in outside:
                best = min(best, self.exact_distance(i, q))
        return best

    def distances(self, points):
        """Distances by projection, then the largest ones made exact (BRepExtrema) from the
        worst down until the next projected value is no more than the largest exact one: a
        projection that misses the nearest foot only overestimates, so the maximum is exact
        (at most 5000 exact checks; `self.uncertified` counts any left over)."""
        out = np.empty(len(points))
        candidates = []
        for s in range(0, len(points), 2048):
            chunk = points[s:s + 2048]
            inside = np.all((chunk[:, None, :] >= self.lo[None] - self.margin)
                            & (chunk[:, None, :] <= self.hi[None] + self.margin), axis=2)
            for k, x in enumerate(chunk):
                q = gp_Pnt(*map(float, x))
                cand = np.nonzero(inside[k])[0]
                candidates.append(cand)
                if len(cand) == 0:
                    d = BRepExtrema_DistShapeShape(BRepBuilderAPI_MakeVertex(q).Vertex(), self.shape)
                    out[s + k] = d.Value()
                else:
                    out[s + k] = self.nearest(q, cand)
        exact_max = 0.0
        self.uncertified = 0
        for n, i in enumerate(np.argsort(-out, kind="stable")):
            if out[i] <= exact_max or out[i] <= self.verify_above:
                break
            if n >= 5000:
                self.uncertified = int(np.sum(out > exact_max))
                break
            vertex = BRepBuilderAPI_MakeVertex(gp_Pnt(*map(float, points[i]))).Vertex()
            exact = [BRepExtrema_DistShapeShape(vertex, self.faces[f]) for f in candidates[i]]
            values = [d.Value() for d in exact if d.IsDone()]
            if values:
                out[i] = min(out[i], min(values))
            if out[i] > self.verify_above:
                # A face whose box still misses it is found by the whole shape's distance.
                whole = BRepExtrema_DistShapeShape(vertex, self.shape)
                if whole.IsDone():
                    out[i] = min(out[i], whole.Value())
            exact_max = max(exact_max, out[i])
        return out

    def samples(self, tolerance, count, rng):
        """Area-uniform points on every face (at least 8 each), exactly on the surfaces, and
        each face's area and mean largest principal curvature."""
        BRepTools.Clean_s(self.shape)
        BRepMesh_IncrementalMesh(self.shape, tolerance / 4.0, False, 0.2, True)
        per_face = []
        for i, f in enumerate(self.faces):
            props = GProp_GProps()
            BRepGProp.SurfaceProperties_s(f, props)
            found = face_triangulation(f)
            if found is None:
                per_face.append((i, np.zeros((0, 3, 3)), props.Mass()))
                continue
            p, t = found
            per_face.append((i, p[t], props.Mass()))
        BRepTools.Clean_s(self.shape)
        total = sum(a for _, _, a in per_face) or 1.0
        points, curvature = [], []
        for i, tris, area in per_face:
            if len(tris) == 0:
                continue
            n = max(8, int(round(count * area / total)))
            a = 0.5 * np.linalg.norm(np.cross(tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]), axis=1)
            pick = rng.choice(len(tris), n, p=a / a.sum()) if a.sum() > 0 else rng.integers(0, len(tris), n)
            r1, r2 = rng.random(n), rng.random(n)
            s1 = np.sqrt(r1)
            w = np.c_[1 - s1, s1 * (1 - r2), s1 * r2]
            pts = np.einsum("nk,nkd->nd", w, tris[pick])
            proj, classifier, surface = self._tools(i)
            kappa = []
            inside = np.ones(len(pts), bool)
            for k, x in enumerate(pts):
                q = gp_Pnt(*map(float, x))
                proj.Perform(q)
                found = proj
                if proj.NbPoints() == 0:
                    # The sample tree found no foot: the default search, else the sample is
                    # not on the surface (bowden_fusion_atf126: BRepMesh triangles 1.4 mm off
                    # their cylinder, whose samples stayed there, 9.3 E "missing").
                    found = GeomAPI_ProjectPointOnSurf(q, surface)
                if found.NbPoints() > 0:
                    foot = found.NearestPoint()
                    x[:] = (foot.X(), foot.Y(), foot.Z())
                    u, v = found.LowerDistanceParameters()
                    inside[k] = classifier.Perform(gp_Pnt2d(u, v)) != TopAbs_OUT
                    k = largest_curvature(surface, u, v, tolerance)
                    if k is not None:
                        kappa.append(k)
                else:
                    inside[k] = False
            # A sample of BRepMesh's triangles can lie beyond the face (cylblock_inv2015:
            # a torus face's triangle 0.87 mm past its trim, taken for 10 E of missing
            # surface): its foot must be found and in the face, unless that rejects most of
            # them (then it is the projection or the classifier that is wrong).
            if inside.sum() >= 0.5 * len(pts):
                pts = pts[inside]
            points.append(pts)
            curvature.append((area, float(np.mean(kappa)) if kappa else 0.0))
        return np.concatenate(points), curvature


def point_triangle_distance(p, a, b, c):
    """Exact distances from points p[i] to triangles (a[i], b[i], c[i]) (Ericson 5.1.5)."""
    ab, ac, ap = b - a, c - a, p - a
    d1, d2 = np.einsum("ij,ij->i", ab, ap), np.einsum("ij,ij->i", ac, ap)
    bp = p - b
    d3, d4 = np.einsum("ij,ij->i", ab, bp), np.einsum("ij,ij->i", ac, bp)
    cp = p - c
    d5, d6 = np.einsum("ij,ij->i", ab, cp), np.einsum("ij,ij->i", ac, cp)
    va, vb, vc = d3 * d6 - d5 * d4, d5 * d2 - d1 * d6, d1 * d4 - d3 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        denom = va + vb + vc
        v = np.where(denom != 0, vb / denom, 0.0)
        w = np.where(denom != 0, vc / denom, 0.0)
        closest = a + ab * v[:, None] + ac * w[:, None]
        # Vertex and edge regions.
        cases = [
            ((d1 <= 0) & (d2 <= 0), a),
            ((d3 >= 0) & (d4 <= d3), b),
            ((d6 >= 0) & (d5 <= d6), c),
        ]
        t_ab = np.clip(np.where(d1 - d3 != 0, d1 / (d1 - d3), 0), 0, 1)
        t_ac = np.clip(np.where(d2 - d6 != 0, d2 / (d2 - d6), 0), 0, 1)
        t_bc = np.clip(np.where((d4 - d3) + (d5 - d6) != 0, (d4 - d3) / ((d4 - d3) + (d5 - d6)), 0), 0, 1)
        edge = [
            ((vc <= 0) & (d1 >= 0) & (d3 <= 0), a + ab * t_ab[:, None]),
            ((vb <= 0) & (d2 >= 0) & (d6 <= 0), a + ac * t_ac[:, None]),
            ((va <= 0) & ((d4 - d3) >= 0) & ((d5 - d6) >= 0), b + (c - b) * t_bc[:, None]),
        ]
    for mask, q in reversed(edge):
        closest = np.where(mask[:, None], q, closest)
    for mask, q in reversed(cases):
        closest = np.where(mask[:, None], q, closest)
    return np.linalg.norm(p - closest, axis=1)


def mesh_distances(points, p, t):
    """Exact distance from each point to the nearest triangle: centroid trees per size class
    (a triangle of circumradius R whose centroid is c away is at least c - R away)."""
    tri = p[t]
    centroid = tri.mean(axis=1)
    radius = np.linalg.norm(tri - centroid[:, None], axis=2).max(axis=1)
    tree = cKDTree(centroid)
    k = min(8, len(t))
    _, near = tree.query(points, k=k)
    near = near.reshape(len(points), -1)
    best = np.full(len(points), np.inf)
    for j in range(near.shape[1]):
        idx = near[:, j]
        best = np.minimum(best, point_triangle_distance(points, tri[idx, 0], tri[idx, 1], tri[idx, 2]))
    # Certify: every triangle that could be closer (by the bound) is measured.
    classes = np.floor(np.log2(np.maximum(radius, 1e-300))).astype(int)
    for cls in np.unique(classes):
        members = np.nonzero(classes == cls)[0]
        sub = cKDTree(centroid[members])
        reach = best + radius[members].max()
        lists = sub.query_ball_point(points, reach)
        lengths = np.fromiter((len(c) for c in lists), np.int64, len(lists))
        if lengths.sum() == 0:
            continue
        pi = np.repeat(np.arange(len(points)), lengths)
        ti = members[np.fromiter((j for c in lists for j in c), np.int64, int(lengths.sum()))]
        for s0 in range(0, len(pi), 1 << 20):
            a, b = pi[s0:s0 + (1 << 20)], ti[s0:s0 + (1 << 20)]
            d = point_triangle_distance(points[a], tri[b, 0], tri[b, 1], tri[b, 2])
            np.minimum.at(best, a, d)
    return best


def mesh_samples(p, t, rng):
    """Vertices, edge midpoints, centroids and two random barycentric points per triangle."""
    used = np.unique(t)
    e = np.unique(np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1), axis=0)
    r = rng.random((len(t), 2, 2))
    s = np.sqrt(r[..., 0])
    w = np.stack([1 - s, s * (1 - r[..., 1]), s * r[..., 1]], axis=-1)
    tri = p[t]
    random_pts = np.einsum("tsk,tkd->tsd", w, tri).reshape(-1, 3)
    return np.concatenate([p[used], 0.5 * (p[e[:, 0]] + p[e[:, 1]]), tri.mean(axis=1), random_pts])


# Relative precision of OpenCASCADE's adaptive area integration. Neither its default (fixed
# Gauss points) nor the adaptive one is right everywhere: the default is 1.2% low on the
# revolution of a whole circle that crosses the axis (stress 2:177: 1421.3 mm^2 against
# Pappus's 1437.9; adaptive 1437.916), the adaptive one 6% low on a cylinder written as the
# extrusion of a rational B-spline circle (fixtures/swept_closed_profiles.step: 885.9 against
# 942.5; default 945.4). Where they disagree, the face's BRepMesh triangulation decides.
GPROP_EPS = 1e-7


def rectangle_area(f, order=96):
    """The area of the face's surface over the face's whole (u, v) bounding rectangle, by
    Gauss-Legendre quadrature of |S_u x S_v|: the face's area where the face is its natural
    bounds (a whole circle's revolution bounded by a vertex loop)."""
    u0, u1, v0, v1 = BRepTools.UVBounds_s(f)
    surface = BRep_Tool.Surface_s(f)
    x, w = np.polynomial.legendre.leggauss(order)
    p, du, dv = gp_Pnt(), gp_Vec(), gp_Vec()
    total = 0.0
    for xi, wi in zip(x, w):
        u = u0 + (u1 - u0) * (xi + 1.0) / 2.0
        for yj, wj in zip(x, w):
            surface.D1(u, v0 + (v1 - v0) * (yj + 1.0) / 2.0, p, du, dv)
            total += wi * wj * du.Crossed(dv).Magnitude()
    return total * (u1 - u0) * (v1 - v0) / 4.0


def face_area(f, arbitrate):
    """A face's area: OpenCASCADE's default integration, or where `arbitrate` (the face has a
    fine BRepMesh triangulation) and the adaptive one disagrees with it by over 1e-4, whichever
    of the two is nearer an independent estimate: the quadrature over the face's (u, v)
    rectangle where that is within 1% of one of them (the face is its natural bounds; stress
    4:882, a whole circle's revolution through the axis, whose BRepMesh triangulation is 7%
    over and OpenCASCADE's default integration 0.55% over Pappus's area, the adaptive one
    exact), else the triangulation's area."""
    fixed = GProp_GProps()
    BRepGProp.SurfaceProperties_s(f, fixed)
    if not arbitrate:
        return fixed.Mass()
    adaptive = GProp_GProps()
    BRepGProp.SurfaceProperties_s(f, adaptive, GPROP_EPS)
    a, b = fixed.Mass(), adaptive.Mass()
    if abs(a - b) <= 1e-4 * max(abs(a), abs(b)):
        return a
    whole = rectangle_area(f)
    if min(abs(a - whole), abs(b - whole)) <= 1e-2 * max(abs(a), abs(b)):
        return a if abs(a - whole) <= abs(b - whole) else b
    found = face_triangulation(f)
    if found is None:
        return a
    p, t = found
    tri = p[t]
    mesh = 0.5 * np.linalg.norm(np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), axis=1).sum()
    return a if abs(a - mesh) <= abs(b - mesh) else b


def brep_facts(shape, arbitrate=False):
    """Area, volume, solids, faces, each face's area, free edges, edge length and largest edge
    tolerance. `arbitrate`: the shape's faces carry a fine BRepMesh triangulation, which
    decides a face's area where OpenCASCADE's two integrations disagree (`face_area`)."""
    face_areas = [face_area(f, arbitrate) for f in faces_of(shape)]
    area = float(sum(face_areas))
    solids = 0
    exp = TopExp_Explorer(shape, TopAbs_SOLID)
    while exp.More():
        solids += 1
        exp.Next()
    shells = 0
    exp = TopExp_Explorer(shape, TopAbs_SHELL)
    while exp.More():
        shells += 1
        exp.Next()
    volume = None
    if solids:
        vp = GProp_GProps()
        BRepGProp.VolumeProperties_s(shape, vp)
        volume = vp.Mass()
    # Free edges: used once by the faces (a seam is used twice by its face; degenerate edges
    # at poles have no extent).
    uses = {}
    for f in faces_of(shape):
        exp = TopExp_Explorer(f, TopAbs_EDGE)
        while exp.More():
            edge = TopoDS.Edge(exp.Current())
            group = uses.setdefault(hash(edge), [])
            for entry in group:
                if entry[0].IsSame(edge):
                    entry[1] += 1
                    break
            else:
                group.append([edge, 1])
            exp.Next()
    free = sum(1 for group in uses.values() for edge, n in group
               if n == 1 and not BRep_Tool.Degenerated_s(edge))
    length, edge_tolerance = 0.0, 0.0
    for group in uses.values():
        for edge, _ in group:
            if not BRep_Tool.Degenerated_s(edge):
                lp = GProp_GProps()
                BRepGProp.LinearProperties_s(edge, lp)
                length += lp.Mass()
                edge_tolerance = max(edge_tolerance, BRep_Tool.Tolerance_s(edge))
    vertex_tolerance = 0.0
    exp = TopExp_Explorer(shape, TopAbs_VERTEX)
    while exp.More():
        vertex_tolerance = max(vertex_tolerance, BRep_Tool.Tolerance_s(TopoDS.Vertex(exp.Current())))
        exp.Next()
    # edge_tolerance: OpenCASCADE's largest edge tolerance, the B-rep's own uncertainty (how far
    # an edge's 3D curve and its pcurves on its faces may disagree); far below E, or the
    # reference is not exact enough to judge a mesh against E. vertex_tolerance: the same for
    # vertices (how far the edges meeting at one may end from it).
    return {"area": area, "volume": volume, "solids": solids, "shells": shells,
            "faces": len(faces_of(shape)),
            "face_areas": face_areas, "free_edges": free, "edge_length": length,
            "edge_tolerance": edge_tolerance, "vertex_tolerance": vertex_tolerance}


class Reference:
    """The exact B-rep as the measures need it: its facts, the face distance tool, the
    area-uniform samples of its faces and the area error the tolerance explains."""

    def __init__(self, shape, tolerance, samples, seed):
        self.tolerance = tolerance
        # Distances near the pass mark are verified exactly.
        self.exact = ExactFaces(shape, margin=3.0 * tolerance, verify_above=0.9 * tolerance)
        self.rng = np.random.default_rng(seed)
        self.samples, curvature = self.exact.samples(tolerance, samples, self.rng)
        # The samples meshed the shape at E / 4: that triangulation decides areas where
        # OpenCASCADE's two integrations disagree.
        self.facts = brep_facts(shape, arbitrate=True)
        # Curved faces lose up to 2 E / R of their area; along every edge the strip between
        # chord and curve is at most E wide (counted for both faces of the edge).
        self.area_bound = (2.0 * tolerance * sum(a * k for a, k in curvature)
                           + 2.0 * tolerance * self.facts["edge_length"] + 1e-6 * self.facts["area"])


def evaluate(ref, p, t, body=None):
    """Every figure of the mesh (positions p, triangles t, each vertex's body) against the
    reference, with the list of checks it fails."""
    exact, facts, tolerance = ref.exact, ref.facts, ref.tolerance
    samples, rng, area_bound = ref.samples, ref.rng, ref.area_bound
    figures = topology(p, t, body)
    pts = mesh_samples(p, t, rng)
    d = exact.distances(pts)
    figures["mesh_to_exact"] = {"max": float(d.max()), "rms": float(np.sqrt(np.mean(d * d))),
                                "samples": int(len(d)), "uncertified": exact.uncertified}
    back = mesh_distances(samples, p, t)
    figures["exact_to_mesh"] = {"max": float(back.max()), "rms": float(np.sqrt(np.mean(back * back))),
                                "samples": int(len(back))}
    area, volume = mesh_area_volume(p, t)
    figures["area"] = area
    figures["area_error"] = area - facts["area"]
    figures["area_bound"] = area_bound
    if facts["volume"] is not None:
        figures["volume"] = volume
        # A B-rep whose faces all face inwards has a negative volume (OpenCASCADE's smooth
        # loft of twisted rectangles, stress 20261224:408: -1010 mm^3, valid by its checker);
        # bubblemesh turns a closed body's faces outward (`flipped_faces`), so its mesh holds
        # the same volume positive.
        expected = abs(facts["volume"])
        figures["volume_error"] = volume - expected
        figures["volume_bound"] = tolerance * facts["area"]
    failures = []
    closed = facts["free_edges"] == 0
    if not closed and facts["shells"] > 1:
        # Open shells are each oriented on their own (t4_proe1996: a surface model of seven
        # OPEN_SHELLs, one face each, whose separate edges coincide): where two of them meet,
        # positions weld their meshes with opposed senses, as the file has them.
        figures["nonmanifold_edges"] -= figures["opposed_edges"]
    if figures["nonmanifold_edges"] or figures["degenerate_triangles"] or (closed and figures["boundary_edges"]):
        failures.append(f"not watertight: {figures['boundary_edges']} boundary, "
                        f"{figures['nonmanifold_edges']} non-manifold edges, "
                        f"{figures['degenerate_triangles']} degenerate triangles")
    if figures["mesh_to_exact"]["max"] > 1.05 * tolerance:
        failures.append(f"mesh -> exact {figures['mesh_to_exact']['max']:.4g} > 1.05 E")
    if figures["exact_to_mesh"]["max"] > 2.0 * tolerance:
        failures.append(f"exact -> mesh {figures['exact_to_mesh']['max']:.4g} > 2 E (missing surface)")
    if abs(figures["area_error"]) > area_bound:
        failures.append(f"area error {figures['area_error']:.4g} beyond {area_bound:.4g}")
    if "volume_error" in figures and abs(figures["volume_error"]) > figures["volume_bound"]:
        failures.append(f"volume error {figures['volume_error']:.4g} beyond {figures['volume_bound']:.4g}")
    figures["failures"] = failures
    figures["pass"] = not failures
    return figures


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("step")
    ap.add_argument("mesh")
    ap.add_argument("--tolerance", "-t", type=float, required=True, help="chord tolerance E, mm")
    ap.add_argument("--occ", action="store_true", help="also measure OpenCASCADE's BRepMesh")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--check", action="store_true", help="exit 1 unless the mesh passes")
    ap.add_argument("--samples", type=int, default=20000, help="exact-surface samples (default 20000)")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args(argv)
    e = args.tolerance
    shape = read_reference(args.step, e)
    ref = Reference(shape, e, args.samples, args.seed)
    facts = ref.facts
    result = {"step": str(args.step), "mesh": str(args.mesh), "tolerance": e, "exact": facts}
    result["bubblemesh"] = evaluate(ref, *read_mesh(args.mesh))
    if args.occ:
        op, ot, seconds, obody = occ_mesh(shape, e)
        result["occ"] = evaluate(ref, op, ot, obody)
        result["occ"]["seconds"] = seconds
    if args.json:
        print(json.dumps(result, indent=1))
    else:
        print(f"{args.step}: exact area {facts['area']:.6g} mm^2"
              + (f", volume {facts['volume']:.6g} mm^3" if facts["volume"] is not None else "")
              + f", {facts['faces']} faces, {facts['free_edges']} free edges, edge tolerance"
              f" {facts['edge_tolerance']:.3g}; tolerance {e}")
        for key in ("bubblemesh", "occ"):
            if key not in result:
                continue
            r = result[key]
            line = (f"  {key:10} {r['triangles']:8d} triangles  mesh->exact max {r['mesh_to_exact']['max']:.4g}"
                    f" rms {r['mesh_to_exact']['rms']:.3g}  exact->mesh max {r['exact_to_mesh']['max']:.4g}"
                    f"  area err {r['area_error']:+.3g}")
            if "volume_error" in r:
                line += f"  volume err {r['volume_error']:+.3g}"
            line += f"  {r['boundary_edges']} boundary / {r['nonmanifold_edges']} non-manifold edges"
            if "seconds" in r:
                line += f"  {r['seconds']:.3f} s"
            line += "  PASS" if r["pass"] else "  FAIL: " + "; ".join(r["failures"])
            print(line)
    if args.check and not result["bubblemesh"]["pass"]:
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
