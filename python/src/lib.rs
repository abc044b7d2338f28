//! `bubblemesh._native`: the library's `mesh` job for Python. Keyword arguments arrive as the
//! command line's arguments and are parsed by its very parser (`bubblemesh::cli`), so the
//! module takes the CLI's options with the CLI's defaults and checks; the meshing runs on a
//! thread of its own with the GIL released, while the calling thread watches for Ctrl-C
//! (which cancels it through the budget) and reports progress. Failures are exceptions of
//! the classes the Python package documents, carrying the file and the report.

use bubblemesh::batch::{BatchOptions, ErrorClass, MeshReport, Meshed, Progress};
use bubblemesh::cli::{Cli, Command};
use clap::Parser;
use numpy::IntoPyArray;
use numpy::ndarray::{Array1, Array2};
use pyo3::create_exception;
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

create_exception!(
    _native,
    BubblemeshError,
    PyException,
    "Any failure of bubblemesh."
);
create_exception!(
    _native,
    ReadError,
    BubblemeshError,
    "The file could not be read into a model: not STEP or IGES, truncated, unsupported."
);
create_exception!(
    _native,
    MeshError,
    BubblemeshError,
    "The file was read but no mesh came of it (no face meshed, the output not written, a bug \
     caught)."
);
create_exception!(
    _native,
    LimitError,
    BubblemeshError,
    "A limit was reached: the timeout or the triangle limit (nothing is returned)."
);

/// The batch options the command line `bubblemesh mesh INPUT ARGS...` would use.
fn options(input: &Path, args: &[String]) -> PyResult<BatchOptions> {
    let mut argv: Vec<std::ffi::OsString> = vec!["bubblemesh".into(), "mesh".into()];
    argv.push(input.as_os_str().to_owned());
    argv.extend(args.iter().map(Into::into));
    let cli = Cli::try_parse_from(argv).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let Command::Mesh(mesh) = cli.command else {
        unreachable!("the argument list starts with `mesh`");
    };
    mesh.batch_options(&[input.to_path_buf()], false)
        .map_err(PyValueError::new_err)
}

/// Faces started and done, for the progress callback.
#[derive(Default)]
struct Counts {
    total: AtomicUsize,
    done: AtomicUsize,
}

impl Progress for Counts {
    fn faces_started(&self, _input: &Path, faces: usize) {
        self.total.store(faces, Ordering::Relaxed);
    }
    fn face_done(&self) {
        self.done.fetch_add(1, Ordering::Relaxed);
    }
    fn file_done(&self, _report: &MeshReport) {}
}

/// Runs `job(opts, counts)` on a thread of its own in a pool of `threads` (all cores when
/// None), the GIL released, `opts` given a cancel flag and handed back with the result; every
/// 50 ms the calling thread checks for signals (Ctrl-C sets the flag, waits for the job to
/// stop and raises KeyboardInterrupt) and calls `progress(done, total)`.
fn run<T: Send + 'static>(
    py: Python<'_>,
    threads: Option<usize>,
    progress: Option<&Bound<'_, PyAny>>,
    mut opts: BatchOptions,
    job: impl FnOnce(&BatchOptions, &Counts) -> T + Send + 'static,
) -> PyResult<(T, BatchOptions)> {
    let cancel = Arc::new(AtomicBool::new(false));
    opts.cancel = Some(cancel.clone());
    let counts = Arc::new(Counts::default());
    let job_counts = counts.clone();
    let mut pool = rayon::ThreadPoolBuilder::new();
    if let Some(n) = threads {
        if n == 0 {
            return Err(PyValueError::new_err("threads must be at least 1"));
        }
        pool = pool.num_threads(n);
    }
    let pool = pool
        .build()
        .map_err(|e| PyValueError::new_err(format!("cannot start {threads:?} threads: {e}")))?;
    let handle = std::thread::spawn(move || {
        let out = pool.install(|| job(&opts, &job_counts));
        (out, opts)
    });
    // Cancels the job and waits for it: the budget is checked within one packing iteration.
    let stop = |py: Python<'_>,
                handle: &std::thread::JoinHandle<(T, BatchOptions)>,
                err: PyErr|
     -> PyErr {
        cancel.store(true, Ordering::Relaxed);
        py.detach(|| handle_join_quietly(handle));
        err
    };
    let mut shown = None;
    while !handle.is_finished() {
        py.detach(|| std::thread::sleep(std::time::Duration::from_millis(50)));
        if let Err(e) = py.check_signals() {
            return Err(stop(py, &handle, e));
        }
        if let Some(cb) = progress {
            let now = (
                counts.done.load(Ordering::Relaxed),
                counts.total.load(Ordering::Relaxed),
            );
            if shown != Some(now) {
                shown = Some(now);
                if let Err(e) = cb.call1(now) {
                    return Err(stop(py, &handle, e));
                }
            }
        }
    }
    let out = py
        .detach(|| handle.join())
        .map_err(|_| MeshError::new_err("internal error: the meshing thread panicked"))?;
    if let Some(cb) = progress {
        let n = counts.total.load(Ordering::Relaxed);
        cb.call1((counts.done.load(Ordering::Relaxed).max(n), n))?;
    }
    Ok(out)
}

/// Waits for a thread that was asked to stop (its result is dropped).
fn handle_join_quietly<T>(handle: &std::thread::JoinHandle<T>) {
    while !handle.is_finished() {
        std::thread::sleep(std::time::Duration::from_millis(5));
    }
}

/// The exception for a failed file's report, with `file` and `report_json` set on it.
fn failure(py: Python<'_>, report: &MeshReport) -> PyErr {
    let message = report.error.clone().unwrap_or_else(|| "failed".into());
    let json = bubblemesh::batch::reports_json(std::slice::from_ref(report));
    let err = match report.error_class {
        Some(ErrorClass::Read) => ReadError::new_err(message),
        Some(ErrorClass::Timeout | ErrorClass::TooManyTriangles | ErrorClass::OutOfMemory) => {
            LimitError::new_err(message)
        }
        Some(ErrorClass::Cancelled) => pyo3::exceptions::PyKeyboardInterrupt::new_err(message),
        _ => MeshError::new_err(message),
    };
    let value = err.value(py);
    let _ = value.setattr("file", report.input.clone());
    let _ = value.setattr("report_json", json);
    err
}

/// A body's arrays and facts as a dict.
fn body_dict<'py>(py: Python<'py>, meshed: &Meshed, index: usize) -> PyResult<Bound<'py, PyDict>> {
    let b = &meshed.bodies[index];
    let placed = &meshed.model.bodies[index];
    let d = PyDict::new(py);
    d.set_item("name", b.label())?;
    d.set_item("product", &b.name)?;
    d.set_item("instance", b.instance.clone())?;
    d.set_item("part", placed.part.index())?;
    let m = glam::DMat4::from(placed.placement);
    let placement = Array2::from_shape_fn((4, 4), |(r, c)| m.col(c)[r]);
    d.set_item("placement", placement.into_pyarray(py))?;
    let n = b.positions.len();
    let vertices = Array2::from_shape_fn((n, 3), |(i, k)| b.positions[i][k]);
    d.set_item("vertices", vertices.into_pyarray(py))?;
    let m_tri = b.triangles.len();
    let triangles = Array2::from_shape_fn((m_tri, 3), |(i, k)| b.triangles[i][k]);
    d.set_item("triangles", triangles.into_pyarray(py))?;
    // Each vertex's unit normal: its faces' exact surface normals there, averaged.
    let mut sum = vec![glam::DVec3::ZERO; n];
    let mut face_ids = Array1::<u32>::zeros(m_tri);
    let mut step_ids = Vec::with_capacity(b.faces.len());
    for f in &b.faces {
        for (v, nv) in f.vertices.iter().zip(&f.normals) {
            sum[*v as usize] += *nv;
        }
        for t in f.triangles.clone() {
            face_ids[t] = f.face.0;
        }
        step_ids.push((f.face.0, meshed.model.faces[f.face.index()].step_id));
    }
    let normals = Array2::from_shape_fn((n, 3), |(i, k)| sum[i].normalize_or_zero()[k]);
    d.set_item("normals", normals.into_pyarray(py))?;
    d.set_item("face_ids", face_ids.into_pyarray(py))?;
    d.set_item("face_step_ids", step_ids)?;
    let edges = PyList::empty(py);
    for e in &b.brep_edges {
        for run in &e.runs {
            let pts =
                Array2::from_shape_fn((run.len(), 3), |(i, k)| b.positions[run[i] as usize][k]);
            edges.append((e.edge.0, pts.into_pyarray(py)))?;
        }
    }
    d.set_item("edges", edges)?;
    d.set_item("closed", b.closed)?;
    d.set_item("watertight", b.watertight())?;
    d.set_item("occurrence", placed.occurrence)?;
    Ok(d)
}

/// Reads and meshes `path` with the `mesh` command's `args`; returns
/// `{"report": JSON, "bodies": [dict, ...]}`. Nothing is written.
#[pyfunction]
#[pyo3(signature = (path, args, threads=None, progress=None))]
fn mesh<'py>(
    py: Python<'py>,
    path: PathBuf,
    args: Vec<String>,
    threads: Option<usize>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let opts = options(&path, &args)?;
    let p = path.clone();
    let (result, opts) = run(py, threads, progress.as_ref(), opts, move |opts, counts| {
        bubblemesh::batch::mesh_model(&p, opts, counts)
    })?;
    let meshed = result.map_err(|r| failure(py, &r))?;
    let report = meshed.report(&path, None, &opts);
    let out = PyDict::new(py);
    out.set_item(
        "report",
        bubblemesh::batch::reports_json(std::slice::from_ref(&report)),
    )?;
    let bodies = PyList::empty(py);
    for i in 0..meshed.bodies.len() {
        bodies.append(body_dict(py, &meshed, i)?)?;
    }
    out.set_item("bodies", bodies)?;
    let occurrences = PyList::empty(py);
    for o in &meshed.model.occurrences {
        let d = PyDict::new(py);
        d.set_item("name", &o.name)?;
        d.set_item("instance", o.instance.clone())?;
        d.set_item(
            "label",
            bubblemesh::model::instance_label(&o.name, o.instance.as_deref()),
        )?;
        d.set_item("parent", o.parent)?;
        let m = glam::DMat4::from(o.transform);
        let t = Array2::from_shape_fn((4, 4), |(r, c)| m.col(c)[r]);
        d.set_item("transform", t.into_pyarray(py))?;
        occurrences.append(d)?;
    }
    out.set_item("occurrences", occurrences)?;
    Ok(out)
}

/// Meshes `path` and writes `output` as the `mesh` command does with `args` (which name the
/// format); returns the report's JSON. The file is the CLI's, byte for byte.
#[pyfunction]
#[pyo3(signature = (path, output, args, threads=None, progress=None))]
fn convert<'py>(
    py: Python<'py>,
    path: PathBuf,
    output: PathBuf,
    args: Vec<String>,
    threads: Option<usize>,
    progress: Option<Bound<'py, PyAny>>,
) -> PyResult<String> {
    let mut args = args;
    args.extend(["-o".to_string(), output.display().to_string()]);
    let opts = options(&path, &args)?;
    let (report, _) = run(py, threads, progress.as_ref(), opts, move |opts, counts| {
        bubblemesh::batch::mesh_file(&path, &output, opts, counts)
    })?;
    if report.status == bubblemesh::FileStatus::Failed {
        return Err(failure(py, &report));
    }
    Ok(bubblemesh::batch::reports_json(std::slice::from_ref(
        &report,
    )))
}

/// The `mesh` command's help: every option with its default.
#[pyfunction]
fn mesh_help() -> String {
    use clap::CommandFactory;
    let mut cmd = Cli::command();
    cmd.find_subcommand_mut("mesh")
        .map(|m| m.render_long_help().to_string())
        .unwrap_or_default()
}

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    let py = m.py();
    m.add_function(wrap_pyfunction!(mesh, m)?)?;
    m.add_function(wrap_pyfunction!(convert, m)?)?;
    m.add_function(wrap_pyfunction!(mesh_help, m)?)?;
    m.add("BubblemeshError", py.get_type::<BubblemeshError>())?;
    m.add("ReadError", py.get_type::<ReadError>())?;
    m.add("MeshError", py.get_type::<MeshError>())?;
    m.add("LimitError", py.get_type::<LimitError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
