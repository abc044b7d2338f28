"""bubblemesh: anisotropic triangle meshes of CAD models (STEP, IGES, patch files) by close
packing of ellipsoidal bubbles (Shimada, Yamada & Itoh 2000), from Python.

    import bubblemesh
    result = bubblemesh.mesh("part.step", relative=1e-3)
    for body in result.bodies:
        print(body.name, body.vertices.shape, body.triangles.shape, result.status)

The options are the ``bubblemesh mesh`` command's, as keyword arguments (``max_size=5.0``
for ``--max-size 5``, ``flag=True`` for ``--flag``); they are parsed by the command line's own
parser, so their defaults and checks are the CLI's (``bubblemesh.mesh_help()`` lists them).
The meshing runs with the GIL released, on ``threads`` threads (default: all cores); Ctrl-C
stops it (``KeyboardInterrupt``), and ``progress(done, total)`` is called with the faces
meshed as it goes. Failures raise ``ReadError``, ``MeshError`` or ``LimitError`` (all
``BubblemeshError``) with ``.file``, ``.report`` (the JSON report as a dict) and ``.reasons``
(each face's, where faces failed); a degraded mesh is returned, with ``status == "degraded"`` and the faces' reasons in its report.
"""

import json
import os
import pathlib
import tempfile

import numpy as np

from . import _native
from ._native import BubblemeshError, LimitError, MeshError, ReadError

__version__ = _native.__version__
__all__ = [
    "Body",
    "BubblemeshError",
    "LimitError",
    "MeshError",
    "ReadError",
    "Result",
    "convert",
    "load",
    "mesh",
    "mesh_bytes",
    "mesh_help",
    "register_trimesh",
    "step_to_glb",
]


def _report_of(err):
    """The report an exception carries, as a dict (None if it has none)."""
    raw = getattr(err, "report_json", None)
    return json.loads(raw)[0] if raw else None


def _reasons_of(err):
    """Each face's reason, where the report has faces that are not ok."""
    report = _report_of(err) or {}
    return [f"face {f['face']}" + (f" (#{f['step_id']})" if f.get("step_id") is not None else "")
            + f": {f.get('reason')}" for f in report.get("face_reports", [])
            if f.get("status") != "ok"]


for _cls in (BubblemeshError, ReadError, MeshError, LimitError):
    _cls.report = property(_report_of)
    _cls.reasons = property(_reasons_of)


class Body:
    """One placed body of the mesh, watertight where its shells are closed.

    Attributes: ``name`` (``product:instance``), ``product``, ``instance``, ``part`` (the part
    index: bodies of one part share its mesh), ``placement`` (4 x 4 float64, part to model
    coordinates), ``vertices`` (N x 3 float64, mm, placed), ``triangles`` (M x 3 uint32, out
    of the material), ``normals`` (N x 3 float64: the faces' exact surface normals at each
    vertex, averaged), ``face_ids`` (M uint32: each triangle's B-rep face, the index the
    report's ``face_reports`` use), ``face_step_ids`` ({face: STEP or IGES entity id}),
    ``edges`` (list of (edge id, K x 3 float64 polyline) on the very vertices the faces
    share), ``closed``, ``watertight``, ``occurrence`` (index into ``Result.occurrences``).
    """

    def __init__(self, d):
        self.name = d["name"]
        self.product = d["product"]
        self.instance = d["instance"]
        self.part = d["part"]
        self.placement = d["placement"]
        self.vertices = d["vertices"]
        self.triangles = d["triangles"]
        self.normals = d["normals"]
        self.face_ids = d["face_ids"]
        self.face_step_ids = dict(d["face_step_ids"])
        self.edges = d["edges"]
        self.closed = d["closed"]
        self.watertight = d["watertight"]
        self.occurrence = d["occurrence"]

    def __repr__(self):
        return (f"Body({self.name!r}, {len(self.vertices)} vertices, "
                f"{len(self.triangles)} triangles, watertight={self.watertight})")


class Result:
    """A meshed file: ``status`` ("ok" or "degraded"), ``report`` (the JSON report's fields,
    as ``bubblemesh mesh --report`` writes them), ``bodies`` (list of :class:`Body`) and
    ``occurrences`` (the assembly tree: dicts with ``name``, ``instance``, ``label``
    (``product:instance``), ``parent`` index or None, and ``transform``, 4 x 4 to the
    parent's coordinates)."""

    def __init__(self, raw):
        self.report = json.loads(raw["report"])[0]
        self.status = self.report["status"]
        self.bodies = [Body(b) for b in raw["bodies"]]
        self.occurrences = raw["occurrences"]

    def __repr__(self):
        return f"Result({self.report['input']!r}, {self.status}, {len(self.bodies)} bodies)"


def _args(tolerance=None, relative=None, **options):
    """The command line's arguments for these keyword arguments."""
    args = []
    if tolerance is not None:
        args += ["--tolerance", repr(float(tolerance))]
    if relative is not None:
        args += ["--relative", repr(float(relative))]
    for key, value in options.items():
        flag = "--" + key.replace("_", "-")
        if value is None or value is False:
            continue
        if value is True:
            args.append(flag)
        elif isinstance(value, float):
            args += [flag, repr(value)]
        else:
            args += [flag, str(value)]
    return args


_SIZING_DOC = """
    Sizing and limits (None: the CLI's default, in brackets):

    - ``tolerance``: chord tolerance e in mm [0.1]: the mesh stays within e of the surface.
    - ``relative``: e as this fraction of each model's bounding-box diagonal, instead.
    - ``max_size``, ``min_size``: bubble diameter bounds in mm [each face's extent; e].
    - ``angle``: largest angle in radians between the normals at an element's ends [none].
    - ``gradation``: largest ratio of neighbouring sizes per element [1.5].
    - ``chord_rule``: "face" (deviation at triangle centroids) or "edge" (eq. 11) ["face"].
    - ``metric``: "curvature", "isotropic" or a JSON field file ["curvature"].
    - ``min_angle``: degrees a face meshed from its boundary is refined toward [20].
    - ``iterations``: face relaxation iterations [60].
    - ``split_closed``: split faces on surfaces closed one way at two iso-lines [False].
    - ``sew``: "auto" or "off", for IGES faces that share no edge ["auto"].
    - ``timeout``: seconds allowed (LimitError past it) [none].
    - ``max_triangles``: triangles allowed (LimitError past it; 0: no limit) [20,000,000].
    - ``threads``: worker threads [all cores]; ``progress``: called as progress(done, total)
      with the faces meshed.

    Any other ``mesh`` option goes by its long name (``flip_tensor="average"``); the full
    list with defaults is ``bubblemesh.mesh_help()``.
    """


def mesh(path, tolerance=None, relative=None, *, max_size=None, min_size=None, angle=None,
         gradation=None, chord_rule=None, metric=None, min_angle=None, iterations=None,
         split_closed=False, sew=None, timeout=None, max_triangles=None, threads=None,
         progress=None, **options):
    raw = _native.mesh(os.fspath(path),
                       _args(tolerance, relative, max_size=max_size, min_size=min_size,
                             angle=angle, gradation=gradation, chord_rule=chord_rule,
                             metric=metric, min_angle=min_angle, iterations=iterations,
                             split_closed=split_closed, sew=sew, timeout=timeout,
                             max_triangles=max_triangles, **options),
                       threads, progress)
    return Result(raw)


mesh.__doc__ = """Reads and meshes ``path`` (STEP, IGES or patch JSON); returns a
    :class:`Result`. Nothing is written.
""" + _SIZING_DOC


def mesh_bytes(data, file_type="step", tolerance=None, relative=None, **kwargs):
    """:func:`mesh` of a file's bytes; ``file_type`` is its extension (step, stp, igs, iges,
    json), which decides the reader."""
    suffix = "." + file_type.lower().lstrip(".")
    with tempfile.TemporaryDirectory() as tmp:
        path = pathlib.Path(tmp) / ("input" + suffix)
        path.write_bytes(bytes(data))
        result = mesh(path, tolerance, relative, **kwargs)
    return result


def convert(path, output, format=None, tolerance=None, relative=None, *, threads=None,
            progress=None, **options):
    if format is not None:
        options["format"] = format
    raw = _native.convert(os.fspath(path), os.fspath(output),
                          _args(tolerance, relative, **options), threads, progress)
    return json.loads(raw)[0]


convert.__doc__ = """Meshes ``path`` and writes ``output`` exactly as ``bubblemesh mesh PATH -o
    OUTPUT`` would (byte for byte, with the same options); ``format`` (glb, gltf, obj, stl,
    ply, 3mf) defaults to the output's extension; the output options go by their long names
    too (``edges=True``, ``up="z"``, ``units="mm"``, ``compress="meshopt"``). Returns the
    report as a dict.
""" + _SIZING_DOC


def step_to_glb(input_path, output_path, tol_linear=0.01, tol_angular=0.5, tol_relative=False,
                merge_primitives=True, use_parallel=True, include_brep=False,
                brep_types=frozenset(), include_materials=False):
    """cascadio's ``step_to_glb``, by bubblemesh: the same signature and return value (0 when
    the GLB was written, 1 when not), so ``cascadio.step_to_glb`` can be swapped for it.

    ``tol_linear`` is the chord tolerance (mm, or with ``tol_relative`` a fraction of each
    model's bounding-box diagonal, where cascadio's is of each edge's length);
    ``tol_angular`` (radians) bounds the angle between the normals at an element's ends
    (``--angle``), as BRepMesh's angular deflection does; ``merge_primitives`` writes one
    primitive per body and material (else one per B-rep face); ``use_parallel`` False meshes
    on one thread; ``include_brep`` adds the B-rep edges as LINES primitives (``--edges``: all
    of them, whatever ``brep_types`` names); the file's colours are written as materials
    whatever ``include_materials`` says. Any input bubblemesh reads works, IGES too."""
    options = {"angle": float(tol_angular),
               "primitives": "material" if merge_primitives else "face",
               "edges": bool(include_brep)}
    tolerance, relative = (None, tol_linear) if tol_relative else (tol_linear, None)
    try:
        convert(input_path, output_path, "glb", tolerance, relative,
                threads=None if use_parallel else 1, **options)
    except BubblemeshError:
        return 1
    return 0


def mesh_help():
    """The ``mesh`` command's options, with their defaults (the CLI's ``--help``)."""
    return _native.mesh_help()


def load(path, tolerance=None, relative=None, **kwargs):
    """:func:`mesh` as a ``trimesh.Scene``: a node per occurrence of the assembly tree (with
    its transform), under it a node per body holding its part's mesh in part coordinates
    (bodies of one part share it), each triangle's B-rep face as the face attribute
    ``face_id``. Needs trimesh (``pip install bubblemesh[trimesh]``)."""
    result = mesh(path, tolerance, relative, **kwargs)
    return _scene(result, pathlib.Path(os.fspath(path)).name)


def _scene(result, root_name):
    import trimesh

    scene = trimesh.Scene(base_frame=root_name)
    parts = {}
    for b in result.bodies:
        if b.part not in parts:
            inv = np.linalg.inv(b.placement)
            local = b.vertices @ inv[:3, :3].T + inv[:3, 3]
            geom = trimesh.Trimesh(vertices=local, faces=b.triangles.astype(np.int64),
                                   vertex_normals=b.normals @ b.placement[:3, :3],
                                   face_attributes={"face_id": b.face_ids}, process=False)
            name = f"part{b.part}:{b.product}"
            parts[b.part] = name
            # Geometry with no node of its own: the bodies' nodes below reference it.
            scene.geometry[name] = geom
    names = {}

    def occurrence_node(i):
        if i is None:
            return root_name
        if i in names:
            return names[i]
        o = result.occurrences[i]
        name = f"{o['label']}#{i}"
        names[i] = name
        scene.graph.update(frame_from=occurrence_node(o["parent"]), frame_to=name,
                           matrix=o["transform"])
        return name

    for k, b in enumerate(result.bodies):
        if b.occurrence is not None:
            parent, matrix = occurrence_node(b.occurrence), np.eye(4)
        else:
            parent, matrix = root_name, b.placement
        scene.graph.update(frame_from=parent, frame_to=f"{b.name}#{k}", matrix=matrix,
                           geometry=parts[b.part])
    return scene


def register_trimesh(tolerance=None, relative=1e-3, **kwargs):
    """Makes ``trimesh.load`` read STEP and IGES through bubblemesh (``.step``, ``.stp``,
    ``.igs``, ``.iges``): the scene :func:`load` gives, at these options."""
    from trimesh.exchange import load as trimesh_load

    def loader(file_obj, file_type=None, **_ignored):
        result = mesh_bytes(file_obj.read(), file_type or "step", tolerance, relative, **kwargs)
        scene = _scene(result, "world")
        # trimesh builds each geometry from its keyword arguments.
        geometry = {name: {"vertices": g.vertices, "faces": g.faces,
                           "vertex_normals": g.vertex_normals,
                           "face_attributes": dict(g.face_attributes), "process": False}
                    for name, g in scene.geometry.items()}
        return {"geometry": geometry, "graph": scene.graph.to_edgelist(),
                "base_frame": "world"}

    for ext in ("step", "stp", "igs", "iges"):
        trimesh_load.mesh_loaders[ext] = loader
