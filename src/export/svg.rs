//! Pictures of faces in parameter space, like the paper's Figures 9a, 13a and 15: bubbles as
//! ellipses (the unit ball of M_uv at each node), mesh edges, boundary and inside curves.
//! One SVG per face, `<input stem>.face<N>.svg` in the directory given.
//!
//! Contract: pictures are a pure function of the tessellation (fixed number formatting);
//! each is written atomically.

use crate::mesh::tessellate::{FaceMesh, Tessellation};
use crate::metric::tensor::eigen2;
use crate::model::Model;
use glam::{DMat2, DVec2};
use std::path::Path;
use svg::Document;
use svg::node::element::path::Data;
use svg::node::element::{Ellipse, Group, Path as SvgPath, Rectangle, Text};

const SIZE: f64 = 800.0;
const MARGIN: f64 = 20.0;

fn r3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// The picture of one face.
pub fn face_document(
    fm: &FaceMesh,
    metric: Option<&crate::metric::FaceMetric>,
    title: &str,
) -> Document {
    let (lo, hi) = crate::geom::uv_bounds(fm.uv())
        .filter(|(lo, hi)| lo.is_finite() && hi.is_finite())
        .unwrap_or((DVec2::ZERO, DVec2::ONE));
    let ext = (hi - lo).max(DVec2::splat(1e-12));
    // Uniform scale unless the box is very elongated (a cylinder's radians against its
    // millimetres), then each axis fills the picture; ellipses follow the same map.
    let (mut sx, mut sy) = ((SIZE - 2.0 * MARGIN) / ext.x, (SIZE - 2.0 * MARGIN) / ext.y);
    if (sx / sy).max(sy / sx) < 4.0 {
        sx = sx.min(sy);
        sy = sx;
    }
    let to = |q: DVec2| {
        DVec2::new(
            MARGIN + (q.x - lo.x) * sx,
            SIZE - MARGIN - (q.y - lo.y) * sy,
        )
    };
    let mut doc = Document::new()
        .set("viewBox", (0, 0, SIZE, SIZE))
        .set("width", SIZE)
        .set("height", SIZE)
        .add(
            Rectangle::new()
                .set("width", SIZE)
                .set("height", SIZE)
                .set("fill", "white"),
        );
    // Bubbles.
    if let Some(metric) = metric {
        let inv = DMat2::from_diagonal(DVec2::new(1.0 / sx, 1.0 / sy));
        let mut g = Group::new()
            .set("fill", "#9ecae1")
            .set("fill-opacity", 0.35)
            .set("stroke", "#3182bd")
            .set("stroke-width", 0.5);
        for q in fm.uv() {
            // M in picture units: S^-1 M S^-1 (the y flip only mirrors the angle).
            let m = inv * metric.m_uv(*q) * inv;
            let (l, e) = eigen2(m);
            let (r0, r1) = (1.0 / l[0].max(1e-300).sqrt(), 1.0 / l[1].max(1e-300).sqrt());
            if !(r0.is_finite() && r1.is_finite()) || r0 > 4.0 * SIZE {
                continue;
            }
            let c = to(*q);
            let angle = -e[0].y.atan2(e[0].x).to_degrees();
            g = g.add(
                Ellipse::new()
                    .set("cx", r3(c.x))
                    .set("cy", r3(c.y))
                    .set("rx", r3(r0))
                    .set("ry", r3(r1))
                    .set(
                        "transform",
                        format!("rotate({} {} {})", r3(angle), r3(c.x), r3(c.y)),
                    ),
            );
        }
        doc = doc.add(g);
    }
    // Mesh edges, then constraints on top.
    let mut free = Data::new();
    let mut fixed = Data::new();
    for (a, b, constrained) in fm.uv_mesh.edges() {
        let (p, q) = (to(fm.uv_mesh.uv[a as usize]), to(fm.uv_mesh.uv[b as usize]));
        let d = if constrained { &mut fixed } else { &mut free };
        *d = std::mem::take(d)
            .move_to((r3(p.x), r3(p.y)))
            .line_to((r3(q.x), r3(q.y)));
    }
    doc = doc
        .add(
            SvgPath::new()
                .set("d", free)
                .set("fill", "none")
                .set("stroke", "#333")
                .set("stroke-width", 0.6),
        )
        .add(
            SvgPath::new()
                .set("d", fixed)
                .set("fill", "none")
                .set("stroke", "#d62728")
                .set("stroke-width", 1.5),
        )
        .add(
            Text::new(title)
                .set("x", MARGIN)
                .set("y", 14)
                .set("font-family", "sans-serif")
                .set("font-size", 12),
        );
    doc
}

/// Writes one picture per face of `input` into `dir`.
pub fn write_faces(
    model: &Model,
    tess: &Tessellation,
    input: &Path,
    dir: &Path,
) -> Result<(), String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
    let stem = input
        .file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .to_string();
    for fm in &tess.faces {
        let f = &model.faces[fm.face.index()];
        let title = format!(
            "{stem} face {}{} ({}): {} nodes, {} triangles, eps_t {:.3}, eps_g {:.4}",
            fm.face.index(),
            f.step_id.map(|i| format!(" #{i}")).unwrap_or_default(),
            model.surface(f).kind().name(),
            fm.uv().len(),
            fm.triangles.len(),
            fm.quality.eps_t,
            fm.quality.eps_g
        );
        let doc = face_document(fm, tess.metrics[fm.face.index()].as_ref(), &title);
        let path = dir.join(format!("{stem}.face{}.svg", fm.face.index()));
        crate::export::write_atomic(&path, |w| svg::write(w, &doc))?;
    }
    Ok(())
}
