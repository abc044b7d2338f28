//! Face packing throughput and convergence (issue 4): on anisotropic faces of about 10k and
//! 100k bubbles (a plane square with a rotating, growing tensor field), one thread:
//! bubble-iterations per second of the relaxation, and the iterations needed to reach
//! eps_t <= 0.3. `cargo bench --bench pack` (prints a table; not criterion: each run is long).
use bubblemesh::mesh::tessellate::{MeshOptions, tessellate};

fn square(side: f64) -> bubblemesh::model::Model {
    bubblemesh::io::patch::square_plane(
        side,
        serde_json::json!({"type": "expression", "d1": format!("2 + 2 * x / {side}"), "d2": "1",
                           "direction": [format!("cos(3 * y / {side})"), format!("sin(3 * y / {side})")]}),
    )
}

fn main() {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    pool.install(|| {
        println!("| face | bubbles | iterations | pack+triangulate s | bubble-iterations/s | eps_t | eps_g |");
        println!("|---|---:|---:|---:|---:|---:|---:|");
        for (label, side) in [("10k", 185.0), ("100k", 585.0)] {
            let model = square(side);
            let mut reached = None;
            for iters in [0usize, 5, 10, 20, 40, 60] {
                let opts = MeshOptions {
                    faces: bubblemesh::mesh::faces::FacePacking {
                        max_iterations: iters,
                        ..bubblemesh::mesh::faces::FacePacking::DEFAULT
                    },
                    ..MeshOptions::with_tolerance(1.0)
                };
                let t = tessellate(&model, &opts, None);
                let f = &t.faces[0];
                let n = f.uv().len() - f.fixed();
                let rate = (n * f.stats.iterations) as f64 / t.seconds.faces;
                println!(
                    "| {label} | {n} | {} | {:.2} | {:.3e} | {:.3} | {:.4} |",
                    f.stats.iterations, t.seconds.faces, rate, f.quality.eps_t, f.quality.eps_g
                );
                if reached.is_none() && f.quality.eps_t <= 0.3 {
                    reached = Some(f.stats.iterations);
                }
            }
            match reached {
                Some(k) => println!("| {label}: eps_t <= 0.3 after {k} iterations | | | | | | |"),
                None => println!("| {label}: eps_t <= 0.3 not reached in 60 iterations | | | | | | |"),
            }
        }
    });
}
