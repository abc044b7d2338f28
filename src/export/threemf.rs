//! 3MF (3D Manufacturing Format, core specification 1.3): one mesh object per placed body,
//! named after its product, coloured by its faces' STEP colours (a base material per colour;
//! each triangle names its face's), and one build item per object. 3MF is millimetres with +Z
//! up, the CAD frame: positions are written as the model has them, placements applied, so
//! each item's transform is the identity.
//!
//! The package is a zip (the `zip` crate, deflate) of `[Content_Types].xml`, `_rels/.rels`
//! and `3D/3dmodel.model`, with a fixed timestamp, so equal meshes give equal bytes.

use crate::mesh::assemble::BodyMesh;
use crate::model::Model;
use std::collections::BTreeMap;
use std::io::Write;

const CONTENT_TYPES: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<Types xmlns="http://schemas.openxmlformats.org/package/2006/content-types">
 <Default Extension="rels" ContentType="application/vnd.openxmlformats-package.relationships+xml"/>
 <Default Extension="model" ContentType="application/vnd.ms-package.3dmanufacturing-3dmodel+xml"/>
</Types>
"#;

const RELS: &str = r#"<?xml version="1.0" encoding="UTF-8"?>
<Relationships xmlns="http://schemas.openxmlformats.org/package/2006/relationships">
 <Relationship Target="/3D/3dmodel.model" Id="rel0" Type="http://schemas.microsoft.com/3dmanufacturing/2013/01/3dmodel"/>
</Relationships>
"#;

/// The grey of faces without a colour (as the glTF writer's).
const DEFAULT_COLOR: [f32; 4] = [0.8, 0.8, 0.8, 1.0];

fn escape(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
        .replace('\'', "&apos;")
}

/// `#RRGGBBAA` of an sRGB colour with alpha.
fn hex(c: [f32; 4]) -> String {
    let b = c.map(|x| (x.clamp(0.0, 1.0) * 255.0).round() as u8);
    format!("#{:02X}{:02X}{:02X}{:02X}", b[0], b[1], b[2], b[3])
}

/// The model part: the XML of every body.
pub fn model_xml(model: &Model, bodies: &[BodyMesh]) -> String {
    use std::fmt::Write as _;
    // Base materials in order of first use.
    let mut colors: BTreeMap<[u32; 4], usize> = BTreeMap::new();
    let mut order: Vec<[f32; 4]> = Vec::new();
    let mut index_of = |c: [f32; 4]| -> usize {
        *colors.entry(c.map(f32::to_bits)).or_insert_with(|| {
            order.push(c);
            order.len() - 1
        })
    };
    let face_color = |f: &crate::mesh::assemble::BodyFace| {
        model.faces[f.face.index()].color.unwrap_or(DEFAULT_COLOR)
    };
    let per_body: Vec<Vec<usize>> = bodies
        .iter()
        .map(|b| b.faces.iter().map(|f| index_of(face_color(f))).collect())
        .collect();
    let mut x = String::new();
    x.push_str("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n");
    x.push_str(
        "<model unit=\"millimeter\" xml:lang=\"en-US\" \
         xmlns=\"http://schemas.microsoft.com/3dmanufacturing/core/2015/02\">\n",
    );
    let _ = writeln!(
        x,
        " <metadata name=\"Application\">bubblemesh {}</metadata>",
        env!("CARGO_PKG_VERSION")
    );
    x.push_str(" <resources>\n  <basematerials id=\"1\">\n");
    for c in &order {
        let _ = writeln!(
            x,
            "   <base name=\"{}\" displaycolor=\"{}\"/>",
            hex(*c),
            hex(*c)
        );
    }
    x.push_str("  </basematerials>\n");
    for (bi, (b, mats)) in bodies.iter().zip(&per_body).enumerate() {
        let _ = writeln!(
            x,
            "  <object id=\"{}\" type=\"model\" name=\"{}\" pid=\"1\" pindex=\"{}\">",
            bi + 2,
            escape(&b.label()),
            mats.first().copied().unwrap_or(0)
        );
        x.push_str("   <mesh>\n    <vertices>\n");
        for p in &b.positions {
            let _ = writeln!(
                x,
                "     <vertex x=\"{:.6}\" y=\"{:.6}\" z=\"{:.6}\"/>",
                p.x, p.y, p.z
            );
        }
        x.push_str("    </vertices>\n    <triangles>\n");
        for (f, m) in b.faces.iter().zip(mats) {
            for t in &b.triangles[f.triangles.clone()] {
                let _ = writeln!(
                    x,
                    "     <triangle v1=\"{}\" v2=\"{}\" v3=\"{}\" pid=\"1\" p1=\"{m}\"/>",
                    t[0], t[1], t[2]
                );
            }
        }
        x.push_str("    </triangles>\n   </mesh>\n  </object>\n");
    }
    x.push_str(" </resources>\n <build>\n");
    for bi in 0..bodies.len() {
        let _ = writeln!(x, "  <item objectid=\"{}\"/>", bi + 2);
    }
    x.push_str(" </build>\n</model>\n");
    x
}

/// Writes the 3MF package.
pub fn write_3mf(model: &Model, bodies: &[BodyMesh], w: &mut dyn Write) -> std::io::Result<()> {
    let mut buffer = std::io::Cursor::new(Vec::new());
    {
        let mut zip = zip::ZipWriter::new(&mut buffer);
        let options = zip::write::SimpleFileOptions::default()
            .compression_method(zip::CompressionMethod::Deflated)
            .last_modified_time(zip::DateTime::default());
        let parts = [
            ("[Content_Types].xml", CONTENT_TYPES.to_string()),
            ("_rels/.rels", RELS.to_string()),
            ("3D/3dmodel.model", model_xml(model, bodies)),
        ];
        for (name, text) in parts {
            zip.start_file(name, options)
                .map_err(std::io::Error::other)?;
            zip.write_all(text.as_bytes())?;
        }
        zip.finish().map_err(std::io::Error::other)?;
    }
    w.write_all(&buffer.into_inner())
}
