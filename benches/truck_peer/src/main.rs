//! truck-meshalgo as a benchmark peer (scripts/bench.py): reads a STEP file with
//! truck-stepio 0.3, tessellates every shell with `robust_triangulation(tolerance)`, writes
//! the triangles as OBJ and prints one JSON line with the timings and counts.
//!
//! Usage: truck-peer MODEL.step TOLERANCE_MM OUT.obj
//!
//! truck-stepio's known defects (faces dropped with a message, placements and units ignored,
//! NaN on unclamped B-splines) show up in the verified result, which is the point: bench.py
//! reports a peer whose mesh misses the tolerance or the model as such.
use std::time::Instant;
use truck_meshalgo::prelude::*;
use truck_stepio::r#in::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() != 4 {
        eprintln!("usage: truck-peer MODEL.step TOLERANCE_MM OUT.obj");
        std::process::exit(2);
    }
    let tolerance: f64 = args[2].parse().expect("tolerance must be a number");
    let text = std::fs::read_to_string(&args[1]).expect("cannot read the STEP file");
    let start = Instant::now();
    let table = match Table::from_step(&text) {
        Some(t) => t,
        None => {
            eprintln!("{}: truck-stepio cannot parse this file", args[1]);
            std::process::exit(1);
        }
    };
    let mut shells = Vec::new();
    let mut failed_shells = 0;
    for step_shell in table.shell.values() {
        match table.to_compressed_shell(step_shell) {
            Ok(s) => shells.push(s),
            Err(_) => failed_shells += 1,
        }
    }
    let read_s = start.elapsed().as_secs_f64();
    let start = Instant::now();
    let mut mesh = PolygonMesh::default();
    let mut faces = 0;
    let mut faces_without_mesh = 0;
    for shell in &shells {
        let tessellated = shell.robust_triangulation(tolerance);
        for face in &tessellated.faces {
            faces += 1;
            match &face.surface {
                Some(_) => {}
                None => faces_without_mesh += 1,
            }
        }
        mesh.merge(tessellated.to_polygon());
    }
    let mesh_s = start.elapsed().as_secs_f64();
    let triangles: usize = mesh.faces().tri_faces().len()
        + 2 * mesh.faces().quad_faces().len()
        + mesh
            .faces()
            .other_faces()
            .iter()
            .map(|f| f.len().saturating_sub(2))
            .sum::<usize>();
    let file = std::fs::File::create(&args[3]).expect("cannot create the OBJ file");
    obj::write(&mesh, file).expect("cannot write the OBJ file");
    println!(
        "{{\"read_s\": {read_s}, \"mesh_s\": {mesh_s}, \"triangles\": {triangles}, \"shells\": {}, \
         \"failed_shells\": {failed_shells}, \"faces\": {faces}, \"faces_without_mesh\": {faces_without_mesh}}}",
        shells.len()
    );
}
