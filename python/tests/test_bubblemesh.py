"""The Python module against the CLI it wraps, on the project's fixtures and on
../shared/step-corpus-2 (skipped when absent): the same triangles, face ids and report as
`bubblemesh mesh`, byte-identical files from `convert`, numpy arrays of the documented
dtypes and shapes, watertight where closed (trimesh), cascadio's signature and trimesh's
STEP loader swapped onto it, the documented exceptions, a process pool, threads and Ctrl-C.

Run with `.venv/bin/python -m pytest python/tests` after `pip install ./python`; the CLI is
`$BUBBLEMESH_BIN`, else target/release/bubblemesh.
"""
import inspect
import json
import multiprocessing
import os
import pathlib
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest
import trimesh

import bubblemesh

ROOT = pathlib.Path(__file__).resolve().parents[2]
FIXTURES = ROOT / "fixtures"
CORPUS2 = ROOT.parent / "shared" / "step-corpus-2"
BIN = os.environ.get("BUBBLEMESH_BIN", str(ROOT / "target" / "release" / "bubblemesh"))
READABLE = (".step", ".stp", ".igs", ".iges")
# The report's fields that differ between two runs of one file (times, memory, paths).
VOLATILE = {"seconds", "peak_memory_bytes", "peak_memory_scope", "output", "outputs"}


def fixture_files():
    """Every fixture the CLI meshes (not the damaged ones, whose errors are tested apart)."""
    return sorted(p for p in FIXTURES.iterdir()
                  if p.suffix in READABLE and not p.name.startswith("bad_"))


def corpus_files():
    if not CORPUS2.is_dir():
        return []
    return sorted(p for p in CORPUS2.iterdir() if p.suffix.lower() in READABLE)


def cli(*args):
    return subprocess.run([BIN, *map(str, args)], capture_output=True, text=True)


def stable(report):
    """The report without what changes from run to run, face reports included."""
    out = {k: v for k, v in report.items() if k not in VOLATILE}
    return json.loads(json.dumps(out))


@pytest.fixture(scope="session", autouse=True)
def cli_binary():
    if not pathlib.Path(BIN).exists():
        pytest.fail(f"{BIN} not found: build it first (cargo build --release)")


@pytest.mark.parametrize("path", fixture_files(), ids=lambda p: p.name)
def test_fixture_arrays_and_report_are_the_clis(path, tmp_path):
    """The module's bodies, concatenated, are the CLI's PLY (float32 positions, triangles,
    each triangle's face and body), and its report is the CLI's but for times and paths."""
    ply, report = tmp_path / "out.ply", tmp_path / "report.json"
    run = cli("mesh", path, "-o", ply, "--relative", "1e-3", "--report", report, "-q")
    assert ply.exists(), run.stderr
    result = bubblemesh.mesh(path, relative=1e-3)
    want = json.loads(report.read_text())[0]
    assert stable(result.report) == stable(want)
    assert result.status == want["status"]
    m = trimesh.load(ply, process=False)
    raw = m.metadata["_ply_raw"]["face"]["data"]
    offset, vertices, triangles, faces, bodies = 0, [], [], [], []
    for k, b in enumerate(result.bodies):
        vertices.append(b.vertices.astype(np.float32))
        triangles.append(b.triangles.astype(np.int64) + offset)
        faces.append(b.face_ids)
        bodies.append(np.full(len(b.triangles), k))
        offset += len(b.vertices)
    assert np.array_equal(np.concatenate(vertices), m.vertices.astype(np.float32))
    assert np.array_equal(np.concatenate(triangles), m.faces)
    assert np.array_equal(np.concatenate(faces), raw["face_id"])
    assert np.array_equal(np.concatenate(bodies), raw["body_id"])


@pytest.mark.parametrize("path", fixture_files() + corpus_files(), ids=lambda p: p.name)
def test_convert_writes_the_clis_glb_byte_for_byte(path, tmp_path):
    ours, theirs = tmp_path / "module.glb", tmp_path / "cli.glb"
    run = cli("mesh", path, "-o", theirs, "--relative", "1e-3", "--edges", "-q")
    report = bubblemesh.convert(path, ours, relative=1e-3, edges=True)
    assert theirs.exists() == ours.exists(), run.stderr
    assert ours.read_bytes() == theirs.read_bytes()
    assert report["status"] in ("ok", "degraded")


@pytest.mark.parametrize("path", fixture_files() + corpus_files(), ids=lambda p: p.name)
def test_arrays_have_the_documented_types_and_close(path):
    result = bubblemesh.mesh(path, relative=1e-3)
    assert result.bodies, path
    for b in result.bodies:
        n, m = len(b.vertices), len(b.triangles)
        assert b.vertices.dtype == np.float64 and b.vertices.shape == (n, 3)
        assert b.triangles.dtype == np.uint32 and b.triangles.shape == (m, 3)
        assert b.normals.dtype == np.float64 and b.normals.shape == (n, 3)
        assert b.face_ids.dtype == np.uint32 and b.face_ids.shape == (m,)
        assert b.placement.shape == (4, 4) and np.allclose(b.placement[3], [0, 0, 0, 1])
        assert m == 0 or b.triangles.max() < n
        lengths = np.linalg.norm(b.normals, axis=1)
        assert np.all((np.abs(lengths - 1) < 1e-9) | (lengths == 0))
        assert set(np.unique(b.face_ids)) <= set(b.face_step_ids)
        for edge, points in b.edges:
            assert points.ndim == 2 and points.shape[1] == 3 and len(points) >= 2
        if b.closed and b.watertight:
            tm = trimesh.Trimesh(b.vertices, b.triangles.astype(np.int64), process=False)
            assert tm.is_watertight and tm.is_winding_consistent, b.name
            assert tm.volume > 0, f"{b.name}: triangles face into the material"


def test_mesh_bytes_is_mesh_of_the_file():
    path = FIXTURES / "holed_plate.step"
    a = bubblemesh.mesh(path, tolerance=0.05)
    b = bubblemesh.mesh_bytes(path.read_bytes(), "step", tolerance=0.05)
    assert np.array_equal(a.bodies[0].vertices, b.bodies[0].vertices)
    assert np.array_equal(a.bodies[0].triangles, b.bodies[0].triangles)
    iges = FIXTURES / "iges_bracket_faces.igs"
    c = bubblemesh.mesh_bytes(iges.read_bytes(), "igs", relative=1e-3)
    assert c.report["triangles"] == bubblemesh.mesh(iges, relative=1e-3).report["triangles"]


def test_keyword_arguments_are_the_clis_options(tmp_path):
    """Named sizing arguments, and any other option by its long name, are the CLI's."""
    path = FIXTURES / "fillet_box.step"
    report = tmp_path / "r.json"
    cli("mesh", path, "-o", tmp_path / "a.glb", "-t", "0.02", "--max-size", "3",
        "--gradation", "1.3", "--chord-rule", "edge", "--flip-tensor", "average",
        "--report", report, "-q")
    want = json.loads(report.read_text())[0]
    got = bubblemesh.mesh(path, tolerance=0.02, max_size=3.0, gradation=1.3,
                          chord_rule="edge", flip_tensor="average")
    assert stable(got.report) == stable(want)
    assert "--max-size" in bubblemesh.mesh_help()
    assert "max_size" in inspect.signature(bubblemesh.mesh).parameters
    assert "max_size" in bubblemesh.mesh.__doc__


def test_any_thread_count_gives_the_same_mesh():
    path = FIXTURES / "torus_patches.step"
    one = bubblemesh.mesh(path, relative=1e-3, threads=1)
    two = bubblemesh.mesh(path, relative=1e-3, threads=2)
    for a, b in zip(one.bodies, two.bodies):
        assert np.array_equal(a.vertices, b.vertices)
        assert np.array_equal(a.triangles, b.triangles)
    with pytest.raises(ValueError):
        bubblemesh.mesh(path, threads=0)


def test_cascadio_signature_and_trimesh_swap(tmp_path):
    """`step_to_glb` takes cascadio's arguments and returns its 0/1; trimesh's own STEP
    loader, with bubblemesh as its cascadio, loads a corpus file (else a fixture) through
    it, and `register_trimesh` makes plain `trimesh.load` use `bubblemesh.load`'s scene."""
    names = ["input_path", "output_path", "tol_linear", "tol_angular", "tol_relative",
             "merge_primitives", "use_parallel", "include_brep", "brep_types",
             "include_materials"]
    assert list(inspect.signature(bubblemesh.step_to_glb).parameters) == names
    try:
        import cascadio
    except ImportError:
        cascadio = None
    if cascadio is not None:
        # pybind11 states the signature in the docstring's first line.
        first = cascadio.step_to_glb.__doc__.splitlines()[0]
        arguments = first.split("(", 1)[1].rsplit(") ->", 1)[0]
        theirs = [a.split(":")[0].strip() for a in arguments.split(", ")]
        assert theirs == names, theirs
    path = (corpus_files() or [FIXTURES / "fillet_box.step"])[0]
    out = tmp_path / "a.glb"
    assert bubblemesh.step_to_glb(str(path), str(out), tol_linear=1e-3, tol_relative=True) == 0
    assert out.stat().st_size > 0
    edges = tmp_path / "edges.glb"
    assert bubblemesh.step_to_glb(str(path), str(edges), tol_linear=1e-3, tol_relative=True,
                                  include_brep=True) == 0
    assert edges.stat().st_size > out.stat().st_size
    assert bubblemesh.step_to_glb(str(FIXTURES / "bad_iges_pointer.igs"), str(tmp_path / "b.glb")) == 1
    assert not (tmp_path / "b.glb").exists()
    import trimesh.exchange.cascade as cascade
    import trimesh.exchange.load as trimesh_load
    saved = getattr(cascade, "cascadio", None)
    cascade.cascadio = bubblemesh
    trimesh_load.mesh_loaders["step"] = cascade.load_step
    try:
        scene = trimesh.load(path, file_type="step", tol_linear=1e-3, tol_relative=True)
        ours = bubblemesh.mesh(path, relative=1e-3, angle=0.5)
        assert sum(len(g.faces) for g in scene.dump()) == ours.report["triangles"]
    finally:
        if saved is None:
            del cascade.cascadio
        else:
            cascade.cascadio = saved
    bubblemesh.register_trimesh(relative=1e-3)
    scene = trimesh.load(path)
    assert sum(len(g.faces) for g in scene.dump()) == bubblemesh.mesh(path, relative=1e-3).report["triangles"]


def test_load_gives_a_scene_of_the_assembly_with_face_ids():
    path = FIXTURES / "assembly.step"
    result = bubblemesh.mesh(path, relative=1e-3)
    scene = bubblemesh.load(path, relative=1e-3)
    assert isinstance(scene, trimesh.Scene)
    assert len(scene.geometry) == len({b.part for b in result.bodies})
    placed = scene.dump()
    assert len(placed) == len(result.bodies)
    total = sum(len(g.faces) for g in placed)
    assert total == result.report["triangles"]
    for g in scene.geometry.values():
        assert g.face_attributes["face_id"].shape == (len(g.faces),)
    # The placed scene is where the bodies are: the same bounds.
    lo = np.min([b.vertices.min(axis=0) for b in result.bodies], axis=0)
    hi = np.max([b.vertices.max(axis=0) for b in result.bodies], axis=0)
    assert np.allclose(scene.bounds, [lo, hi], atol=1e-6)
    if result.occurrences:
        assert len(scene.graph.nodes) > len(result.bodies)


def test_failures_are_the_documented_exceptions(tmp_path):
    for bad in sorted(FIXTURES.glob("bad_*")):
        with pytest.raises(bubblemesh.ReadError) as err:
            bubblemesh.mesh(bad)
        assert err.value.file == str(bad)
        assert bad.name in str(err.value)
        assert err.value.report["error_class"] == "read"
    with pytest.raises(bubblemesh.ReadError):
        bubblemesh.mesh_bytes(b"\x00garbage\xff" * 100, "step")
    with pytest.raises(bubblemesh.LimitError) as err:
        bubblemesh.mesh(FIXTURES / "torus.step", tolerance=1e-4, max_triangles=1000)
    assert "max-triangles" in str(err.value)
    assert isinstance(err.value, bubblemesh.BubblemeshError)
    path = FIXTURES / "holed_plate.step"
    with pytest.raises(bubblemesh.MeshError) as err:
        bubblemesh.convert(path, path)
    assert "overwrite" in str(err.value)
    assert path.read_bytes()[:5] == b"ISO-1"
    # A file none of whose faces can be meshed (every surface of an unknown type).
    text = path.read_text().replace("PLANE(", "PLANEX(").replace(
        "CYLINDRICAL_SURFACE(", "CYLINDRICAL_SURFACEX(")
    with pytest.raises(bubblemesh.MeshError) as err:
        bubblemesh.mesh_bytes(text.encode(), "step")
    assert err.value.report["error_class"] == "no_face_meshed"
    assert len(err.value.reasons) == err.value.report["faces"] > 1
    assert all("PLANEX" in r or "CYLINDRICAL_SURFACEX" in r for r in err.value.reasons)
    with pytest.raises(ValueError):
        bubblemesh.mesh(path, no_such_option=1)
    with pytest.raises(ValueError):
        bubblemesh.mesh(path, relative=2.0)


def test_a_degraded_mesh_is_returned_with_its_reasons(tmp_path):
    """A face whose edges run beyond its B-spline's range (fixtures/beyond_bspline_edges.step,
    a tolerant B-rep) misses the tolerance: degraded, returned, the reason said, as the
    CLI's exit code 3 says."""
    path = FIXTURES / "beyond_bspline_edges.step"
    result = bubblemesh.mesh(path, relative=1e-3)
    assert result.status == "degraded"
    bad = [f for f in result.report["face_reports"] if f["status"] != "ok"]
    assert bad and all(f.get("reason") for f in bad)
    assert cli("mesh", path, "--relative", "1e-3", "-o", tmp_path / "a.glb", "-q").returncode == 3


def test_progress_is_reported_and_ctrl_c_stops_the_meshing():
    seen = []
    bubblemesh.mesh(FIXTURES / "torus_patches.step", relative=1e-3,
                    progress=lambda done, total: seen.append((done, total)))
    assert seen and seen[-1][0] == seen[-1][1] > 0
    assert all(a[0] <= b[0] for a, b in zip(seen, seen[1:]))
    # A mesh of a few million triangles, interrupted after half a second.
    timer = threading.Timer(0.5, lambda: os.kill(os.getpid(), signal.SIGINT))
    start = time.monotonic()
    timer.start()
    with pytest.raises(KeyboardInterrupt):
        bubblemesh.mesh(FIXTURES / "torus.step", tolerance=2e-4)
    assert time.monotonic() - start < 60
    timer.cancel()
    # A progress callback that raises stops the meshing with its exception.
    def refuse(done, total):
        raise RuntimeError("stop")
    with pytest.raises(RuntimeError, match="stop"):
        bubblemesh.mesh(FIXTURES / "torus.step", tolerance=2e-4, progress=refuse)


def summary(path):
    r = bubblemesh.mesh(path, relative=1e-3, threads=1)
    return path.name, r.status, r.report["triangles"], [b.triangles.sum() for b in r.bodies]


def test_a_process_pool_meshes_a_corpus_as_one_process_does():
    files = (corpus_files() or fixture_files())[:12]
    with multiprocessing.get_context("spawn").Pool(2) as pool:
        pooled = pool.map(summary, files)
    assert pooled == [summary(f) for f in files]


def test_the_readme_example_runs_as_written():
    """The README's Python block, run from the checkout as a reader would."""
    text = (ROOT / "README.md").read_text()
    block = text.split("```python\n", 1)[1].split("```", 1)[0]
    out = ROOT / "holed_plate.glb"
    try:
        run = subprocess.run([sys.executable, "-c", block],
                             cwd=ROOT, capture_output=True, text=True)
        assert run.returncode == 0, run.stderr
        assert run.stdout.startswith("ok "), run.stdout
        assert out.exists()
    finally:
        out.unlink(missing_ok=True)
