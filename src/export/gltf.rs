//! glTF 2.0, as JSON with an embedded buffer (.gltf) or binary (.glb), the document built
//! with gltf-json.
//!
//! Contract (what the glTF spec and its viewers expect of CAD exports, as OpenCASCADE's
//! RWGltf writer and build123d do it):
//! - the STEP assembly tree as the scene's nodes, a node per product occurrence with its
//!   transform as the node's matrix (an occurrence placing one body carries its mesh and is
//!   named after it, product and instance); bodies outside the tree are root nodes;
//! - each product's mesh written once in its own coordinates, shared by its occurrences;
//! - by default one primitive per material (draw calls are materials, not
//!   faces), each vertex carrying its B-rep face as a feature id (EXT_mesh_features,
//!   `_FEATURE_ID_0`, an index into the mesh's `extras.features` of `{face, step_id}`) and each
//!   primitive its faces' triangle ranges (`extras.faces`: `[feature, first, count]`, which
//!   also serve `--normals none`, whose shared vertices lie on several faces); with
//!   `Primitives::Face` one primitive per B-rep face, `extras: {"face", "step_id"}`;
//! - positions in metres with +Y up, glTF's own frame: CAD (x, y, z) in mm becomes
//!   (x, z, -y) / 1000; `--up z` keeps the CAD axes and `--units mm` the millimetres, for
//!   pipelines that want those (the file then says so in `asset.extras`);
//! - POSITION accessors with exact min/max; unit NORMALs (the exact surface normals, so split
//!   along every face boundary and smooth within a face) unless `normals` is off; with normals
//!   off all primitives of a body index one shared POSITION accessor, so the file itself is
//!   index-watertight;
//! - one material per distinct STEP face colour (sRGB converted to linear), a neutral grey for
//!   faces without one; double-sided only for open bodies;
//! - with `Compress::Meshopt`, positions on a 16-bit grid per mesh where it keeps every face
//!   within its tolerance (dequantized by the drawing node's matrix), 8-bit normals, and
//!   every buffer view but the instance transforms compressed ([`super::meshopt`]);
//! - output is a pure function of the meshes, so equal meshes give byte-identical files.

use crate::mesh::assemble::BodyMesh;
use crate::model::Model;
use glam::DVec3;
use gltf_json as json;
use json::validation::{Checked::Valid, USize64};
use std::collections::BTreeMap;
use std::io::Write;

/// What to write.
#[derive(Debug, Clone, Copy)]
pub struct GltfOptions {
    /// GLB (binary) instead of .gltf (JSON with the buffer as a data URI).
    pub binary: bool,
    /// Write NORMAL attributes (one vertex set per face) or not (one shared vertex set per body).
    pub normals: bool,
    /// The up axis and the length unit.
    pub axes: Axes,
    /// One primitive per body and material (with B-rep face ids), or one per face.
    pub primitives: Primitives,
    /// A LINES primitive per body with its model edges (`--edges`).
    pub edges: bool,
    /// How repeated products are drawn.
    pub instancing: Instancing,
    /// Whether the buffer is compressed (`--compress meshopt`).
    pub compress: Compress,
}

/// Buffer compression.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Compress {
    /// f32 positions and normals, u32 indices, as they are.
    #[default]
    None,
    /// KHR_mesh_quantization (positions on a 16-bit grid whose step keeps every face within
    /// its tolerance, normals in 8 bits) and EXT_meshopt_compression (every view but the
    /// instance transforms), both required to read the file.
    Meshopt,
}

/// How occurrences of one product are written (each product's mesh is written once either
/// way).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Instancing {
    /// A node per occurrence referencing the product's mesh.
    #[default]
    Nodes,
    /// Sibling occurrences of one product as one node with EXT_mesh_gpu_instancing (one draw
    /// call for all of them in viewers that support it).
    Gpu,
}

/// How a body's triangles are split into primitives (draw calls).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Primitives {
    /// One primitive per body and material: each vertex carries its B-rep face as a feature
    /// id (EXT_mesh_features, `_FEATURE_ID_0`), each primitive its faces' triangle ranges.
    #[default]
    Material,
    /// One primitive per B-rep face (`extras: {"face", "step_id"}`).
    Face,
}

/// Which axis points up in the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Up {
    /// +Y, glTF's convention (CAD (x, y, z) becomes (x, z, -y)).
    #[default]
    Y,
    /// +Z, the CAD axes as they are.
    Z,
}

/// The length unit of the file's positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum Units {
    /// Metres, glTF's convention.
    #[default]
    M,
    /// Millimetres, the CAD unit.
    Mm,
}

/// The frame positions and normals are written in. Default: glTF's (+Y up, metres).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Axes {
    /// The up axis (default +Y).
    pub up: Up,
    /// The unit (default metres).
    pub units: Units,
}

impl Axes {
    /// True for glTF's own frame.
    pub fn is_standard(self) -> bool {
        self == Axes::default()
    }

    /// A direction, CAD axes in, the file's axes out (right-handed either way).
    fn turn(self, v: DVec3) -> DVec3 {
        match self.up {
            Up::Y => DVec3::new(v.x, v.z, -v.y),
            Up::Z => v,
        }
    }

    /// CAD millimetres, +Z up -> the file's frame.
    fn point(self, p: DVec3) -> [f32; 3] {
        let scale = match self.units {
            Units::M => 1e-3,
            Units::Mm => 1.0,
        };
        let q = self.turn(p) * scale;
        [q.x as f32, q.y as f32, q.z as f32]
    }

    fn normal(self, n: DVec3) -> [f32; 3] {
        let n = self.turn(n).normalize_or(self.turn(DVec3::Z));
        [n.x as f32, n.y as f32, n.z as f32]
    }
}

/// CAD millimetres, +Z up -> glTF metres, +Y up.
#[cfg(test)]
fn to_gltf(p: DVec3) -> [f32; 3] {
    Axes::default().point(p)
}

fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// A stream of the binary buffer: each becomes one buffer view.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
enum Stream {
    /// f32 VEC3 vertex attributes (positions, normals), stride 12.
    Vertex,
    /// Quantized positions, u16 VEC3 padded to 8 bytes (`--compress meshopt`).
    Position16,
    /// Quantized normals, i8 VEC3 normalized padded to 4 bytes (`--compress meshopt`).
    Normal8,
    /// Scalar f32 vertex attributes (feature ids), stride 4.
    Scalar,
    /// u32 triangle lists.
    Triangles,
    /// u32 line pairs (`--edges`); in the triangles' view unless compressed, where they need
    /// a codec of their own.
    Lines,
    /// Per-instance transforms (EXT_mesh_gpu_instancing), read by the application.
    Instance,
}

impl Stream {
    /// Vertex streams' byte stride.
    fn stride(self) -> Option<usize> {
        match self {
            Stream::Vertex => Some(12),
            Stream::Position16 => Some(8),
            Stream::Normal8 | Stream::Scalar => Some(4),
            Stream::Triangles | Stream::Lines | Stream::Instance => None,
        }
    }

    fn target(self) -> Option<json::buffer::Target> {
        match self {
            Stream::Triangles | Stream::Lines => Some(json::buffer::Target::ElementArrayBuffer),
            // Instance attributes are not bound as vertex data: no target.
            Stream::Instance => None,
            _ => Some(json::buffer::Target::ArrayBuffer),
        }
    }

    /// How it is compressed (instance transforms are few and stay as they are).
    fn codec(self) -> Option<super::meshopt::Mode> {
        use super::meshopt::Mode;
        match self {
            Stream::Triangles => Some(Mode::Triangles),
            Stream::Lines => Some(Mode::Indices),
            Stream::Instance => None,
            s => s.stride().map(|stride| Mode::Attributes { stride }),
        }
    }
}

struct Document {
    root: json::Root,
    /// The bytes of each stream.
    streams: BTreeMap<Stream, Vec<u8>>,
    /// Accessors and their stream, to be given their view once the views' places are known.
    accessors: Vec<(Stream, json::Index<json::Accessor>)>,
    /// `--compress meshopt`: quantized normals, optimized orders, compressed views.
    compress: bool,
    /// The position grid of the mesh being written, if its positions are quantized.
    grid: Option<super::meshopt::Grid>,
}

/// An accessor of `count` elements of `type_` at `offset` in a buffer view that is given
/// once the views' places are known; `bounds` are a POSITION accessor's min and max.
fn accessor(
    offset: usize,
    count: usize,
    component: json::accessor::ComponentType,
    type_: json::accessor::Type,
    bounds: Option<(serde_json::Value, serde_json::Value)>,
) -> json::Accessor {
    json::Accessor {
        buffer_view: None,
        byte_offset: Some(USize64::from(offset)),
        count: USize64::from(count),
        component_type: Valid(json::accessor::GenericComponentType(component)),
        extensions: None,
        extras: None,
        type_: Valid(type_),
        min: bounds.as_ref().map(|b| b.0.clone()),
        max: bounds.map(|b| b.1),
        name: None,
        normalized: false,
        sparse: None,
    }
}

/// The componentwise min and max of `values`.
fn bounds<T: Copy + PartialOrd>(values: &[[T; 3]]) -> Option<([T; 3], [T; 3])> {
    let first = *values.first()?;
    let (mut lo, mut hi) = (first, first);
    for v in values {
        for k in 0..3 {
            if v[k] < lo[k] {
                lo[k] = v[k];
            }
            if v[k] > hi[k] {
                hi[k] = v[k];
            }
        }
    }
    Some((lo, hi))
}

impl Document {
    /// `bytes` appended to `stream`, with an accessor over them.
    fn push(
        &mut self,
        stream: Stream,
        bytes: &[u8],
        a: json::Accessor,
    ) -> json::Index<json::Accessor> {
        self.streams
            .entry(stream)
            .or_default()
            .extend_from_slice(bytes);
        let a = self.root.push(a);
        self.accessors.push((stream, a));
        a
    }

    fn offset(&self, stream: Stream) -> usize {
        self.streams.get(&stream).map_or(0, Vec::len)
    }

    /// f32 data of `count` elements of `type_`, `bounds` given for POSITION accessors.
    fn f32s(
        &mut self,
        stream: Stream,
        values: &[f32],
        count: usize,
        type_: json::accessor::Type,
        bounds: Option<(serde_json::Value, serde_json::Value)>,
    ) -> json::Index<json::Accessor> {
        let offset = self.offset(stream);
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let f32s = json::accessor::ComponentType::F32;
        self.push(stream, &bytes, accessor(offset, count, f32s, type_, bounds))
    }

    /// Per-instance f32 data of `count` elements of `type_`.
    fn instance_data(
        &mut self,
        values: &[f32],
        type_: json::accessor::Type,
        count: usize,
    ) -> json::Index<json::Accessor> {
        self.f32s(Stream::Instance, values, count, type_, None)
    }

    /// A SCALAR f32 vertex attribute (exact for integers below 2^24: glTF has no 32-bit
    /// integer vertex attributes).
    fn scalars(&mut self, values: &[f32]) -> json::Index<json::Accessor> {
        let scalar = json::accessor::Type::Scalar;
        self.f32s(Stream::Scalar, values, values.len(), scalar, None)
    }

    /// A POSITION accessor with its exact min and max: f32, or on the mesh's grid.
    fn positions(&mut self, values: &[[f32; 3]]) -> json::Index<json::Accessor> {
        let vec3 = json::accessor::Type::Vec3;
        let Some(grid) = self.grid else {
            let b = bounds(values).map(|(lo, hi)| {
                let j = |b: [f32; 3]| serde_json::json!(b.map(|v| v as f64));
                (j(lo), j(hi))
            });
            return self.f32s(Stream::Vertex, values.as_flattened(), values.len(), vec3, b);
        };
        let q: Vec<[u16; 4]> = values.iter().map(|&p| grid.quantize(p)).collect();
        let xyz: Vec<[u16; 3]> = q.iter().map(|q| [q[0], q[1], q[2]]).collect();
        let b = bounds(&xyz).map(|(lo, hi)| (serde_json::json!(lo), serde_json::json!(hi)));
        let offset = self.offset(Stream::Position16);
        let bytes: Vec<u8> = q
            .as_flattened()
            .iter()
            .flat_map(|c| c.to_le_bytes())
            .collect();
        let u16s = json::accessor::ComponentType::U16;
        self.push(
            Stream::Position16,
            &bytes,
            accessor(offset, values.len(), u16s, vec3, b),
        )
    }

    /// A NORMAL accessor: f32, or 8-bit normalized when compressing.
    fn normals(&mut self, values: &[[f32; 3]]) -> json::Index<json::Accessor> {
        let vec3 = json::accessor::Type::Vec3;
        if !self.compress {
            return self.f32s(
                Stream::Vertex,
                values.as_flattened(),
                values.len(),
                vec3,
                None,
            );
        }
        let offset = self.offset(Stream::Normal8);
        let bytes: Vec<u8> = values
            .iter()
            .flat_map(|&n| super::meshopt::quantize_normal(n).map(|c| c as u8))
            .collect();
        let mut a = accessor(
            offset,
            values.len(),
            json::accessor::ComponentType::I8,
            vec3,
            None,
        );
        a.normalized = true;
        self.push(Stream::Normal8, &bytes, a)
    }

    /// Per-vertex feature ids (`_FEATURE_ID_0`) added to `attributes`, and the primitive's
    /// EXT_mesh_features naming them: `count` features, `label`.
    fn feature_ids(
        &mut self,
        attributes: &mut BTreeMap<
            json::validation::Checked<json::mesh::Semantic>,
            json::Index<json::Accessor>,
        >,
        ids: &[f32],
        count: usize,
        label: &str,
    ) -> json::extensions::mesh::Primitive {
        let a = self.scalars(ids);
        attributes.insert(
            Valid(json::mesh::Semantic::Extras("FEATURE_ID_0".into())),
            a,
        );
        let mut others = serde_json::Map::new();
        others.insert(
            "EXT_mesh_features".into(),
            serde_json::json!({"featureIds": [{
                "featureCount": count,
                "attribute": 0,
                "label": label,
            }]}),
        );
        json::extensions::mesh::Primitive { others }
    }

    fn indices(&mut self, triangles: &[[u32; 3]]) -> json::Index<json::Accessor> {
        self.index_list(Stream::Triangles, triangles.as_flattened())
    }

    fn index_list(&mut self, stream: Stream, list: &[u32]) -> json::Index<json::Accessor> {
        let offset = self.offset(stream);
        let bytes: Vec<u8> = list.iter().flat_map(|i| i.to_le_bytes()).collect();
        let (u32s, scalar) = (
            json::accessor::ComponentType::U32,
            json::accessor::Type::Scalar,
        );
        self.push(
            stream,
            &bytes,
            accessor(offset, list.len(), u32s, scalar, None),
        )
    }
}

/// `world` (a placed body's mesh) in its part's coordinates: positions and normals through
/// the inverse of `placement`, and a mirroring placement's winding turned back.
fn in_part_coordinates(world: &BodyMesh, placement: glam::DAffine3) -> BodyMesh {
    let mut b = world.clone();
    if placement == glam::DAffine3::IDENTITY {
        return b;
    }
    let inverse = placement.inverse();
    for p in &mut b.positions {
        *p = inverse.transform_point3(*p);
    }
    // Normals went through the inverse transpose; back through the transpose.
    let back = placement.matrix3.transpose();
    for f in &mut b.faces {
        for n in &mut f.normals {
            *n = (back * *n).normalize_or_zero();
        }
    }
    if placement.matrix3.determinant() < 0.0 {
        for t in &mut b.triangles {
            t.swap(1, 2);
        }
    }
    b
}

/// A placement as a glTF node matrix, in the file's frame (axes and unit): the frame change
/// applied around it. None for the identity.
fn node_matrix(placement: glam::DAffine3, axes: Axes) -> Option<[f32; 16]> {
    if placement == glam::DAffine3::IDENTITY {
        return None;
    }
    let frame = |v: DVec3| {
        let q = axes.point(v);
        DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64)
    };
    // Columns: the images of the file's unit axes, then of its origin. The frame map F is
    // linear (a rotation and a scale), so F M F^-1 takes file axis e to F(M(F^-1 e)).
    let unscale = frame(DVec3::X).length();
    let inverse = |e: DVec3| -> DVec3 {
        // F^-1 of a file direction: turn back, unscale.
        let turned = match axes.up {
            Up::Y => DVec3::new(e.x, -e.z, e.y),
            Up::Z => e,
        };
        turned / unscale
    };
    let column = |e: DVec3| frame(placement.matrix3 * inverse(e));
    let (x, y, z) = (column(DVec3::X), column(DVec3::Y), column(DVec3::Z));
    let t = frame(placement.translation);
    Some([
        x.x as f32, x.y as f32, x.z as f32, 0.0, y.x as f32, y.y as f32, y.z as f32, 0.0,
        z.x as f32, z.y as f32, z.z as f32, 0.0, t.x as f32, t.y as f32, t.z as f32, 1.0,
    ])
}

/// The scene's nodes: the assembly tree, a node per product occurrence named after it, with
/// its transform as the node's matrix; an occurrence placing one body carries that body's
/// mesh itself, one placing several has a child node per body. Bodies outside the tree are
/// root nodes with their placement. With `gpu`, sibling occurrences that each place one body
/// of one product and nothing else become one node of that mesh with EXT_mesh_gpu_instancing
/// (their transforms as TRANSLATION, ROTATION, SCALE). Returns the root nodes and whether
/// instancing was used.
fn node_tree(
    doc: &mut Document,
    model: &Model,
    bodies: &[BodyMesh],
    meshes: &[Option<json::Index<json::Mesh>>],
    axes: Axes,
    grids: &mut BTreeMap<usize, super::meshopt::Grid>,
    gpu: bool,
) -> (Vec<json::Index<json::Node>>, bool) {
    let linked = model.bodies.len() == bodies.len();
    let n = model.occurrences.len();
    let mut of_occurrence: Vec<Vec<usize>> = vec![vec![]; n];
    let mut loose = Vec::new();
    for bi in 0..bodies.len() {
        match model
            .bodies
            .get(bi)
            .filter(|_| linked)
            .and_then(|b| b.occurrence)
        {
            Some(o) if o < n => of_occurrence[o].push(bi),
            _ => loose.push(bi),
        }
    }
    let mut kids: Vec<Vec<usize>> = vec![vec![]; n];
    let mut roots_o = Vec::new();
    for (o, occ) in model.occurrences.iter().enumerate() {
        match occ.parent.filter(|&p| p < o) {
            Some(p) => kids[p].push(o),
            None => roots_o.push(o),
        }
    }
    let own_mesh = |o: usize| match of_occurrence[o].as_slice() {
        [only] => meshes[*only],
        _ => None,
    };
    // Instance groups: per parent, its leaf children by mesh, two or more.
    let mut group_of: Vec<Option<usize>> = vec![None; n];
    let mut groups: Vec<(json::Index<json::Mesh>, Vec<usize>)> = Vec::new();
    if gpu {
        for p in 0..n {
            let mut by_mesh: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
            for &k in &kids[p] {
                if let (true, Some(m)) = (kids[k].is_empty(), own_mesh(k)) {
                    by_mesh.entry(m.value()).or_default().push(k);
                }
            }
            for members in by_mesh.into_values().filter(|m| m.len() >= 2) {
                let mesh = own_mesh(members[0]).expect("a mesh");
                for &k in &members {
                    group_of[k] = Some(groups.len());
                }
                groups.push((mesh, members));
            }
        }
    }
    let mut index: Vec<Option<json::Index<json::Node>>> = vec![None; n];
    for (o, occ) in model.occurrences.iter().enumerate() {
        if group_of[o].is_some() {
            continue;
        }
        let mut children = Vec::new();
        if of_occurrence[o].len() > 1 {
            for &bi in &of_occurrence[o] {
                let b = &bodies[bi];
                children.push(doc.root.push(json::Node {
                    mesh: meshes[bi],
                    name: Some(b.label()),
                    ..Default::default()
                }));
            }
        }
        let name = match of_occurrence[o].as_slice() {
            [only] => bodies[*only].label(),
            _ => crate::model::instance_label(&occ.name, occ.instance.as_deref()),
        };
        index[o] = Some(doc.root.push(json::Node {
            mesh: own_mesh(o),
            name: Some(name),
            matrix: node_matrix(occ.transform, axes),
            children: (!children.is_empty()).then_some(children),
            ..Default::default()
        }));
    }
    // Viewers instance triangles only (three.js falls back to one copy when a mesh has
    // lines): an instanced mesh with `--edges` lines is drawn as a mesh of its triangle
    // primitives, instanced, and one of its line primitives on a node per occurrence; both
    // share the original's accessors, so nothing is stored twice.
    let mut split: BTreeMap<usize, (json::Index<json::Mesh>, Option<json::Index<json::Mesh>>)> =
        BTreeMap::new();
    // Meshes some node draws whole (not instanced): those keep their lines.
    let mut drawn_whole = std::collections::BTreeSet::new();
    for o in 0..n {
        match of_occurrence[o].as_slice() {
            [only] if group_of[o].is_none() => drawn_whole.extend(meshes[*only]),
            [_] => {}
            several => drawn_whole.extend(several.iter().filter_map(|&bi| meshes[bi])),
        }
    }
    drawn_whole.extend(loose.iter().filter_map(|&bi| meshes[bi]));
    for (mesh, _) in &groups {
        let m = &doc.root.meshes[mesh.value()];
        let is_lines = |p: &json::mesh::Primitive| p.mode == Valid(json::mesh::Mode::Lines);
        if !m.primitives.iter().any(is_lines) || split.contains_key(&mesh.value()) {
            continue;
        }
        let part = |lines: bool| json::Mesh {
            primitives: m
                .primitives
                .iter()
                .filter(|p| is_lines(p) == lines)
                .cloned()
                .collect(),
            name: m.name.as_ref().map(|n| {
                if lines {
                    format!("{n} edges")
                } else {
                    n.clone()
                }
            }),
            extras: m.extras.clone(),
            extensions: None,
            weights: None,
        };
        let (faces, lines) = (part(false), part(true));
        let faces = if drawn_whole.contains(mesh) {
            doc.root.push(faces)
        } else {
            // Only instanced: the mesh itself loses its lines.
            doc.root.meshes[mesh.value()] = faces;
            *mesh
        };
        let lines = doc.root.push(lines);
        if let Some(&g) = grids.get(&mesh.value()) {
            grids.insert(faces.value(), g);
            grids.insert(lines.value(), g);
        }
        split.insert(mesh.value(), (faces, Some(lines)));
    }
    // Each group's nodes: the instanced one, then its occurrences' edge nodes.
    let group_nodes: Vec<Vec<json::Index<json::Node>>> = groups
        .iter()
        .map(|(mesh, members)| {
            let (mesh, lines) = split.get(&mesh.value()).copied().unwrap_or((*mesh, None));
            let (mut t, mut r, mut sc) = (vec![], vec![], vec![]);
            for &k in members {
                let mut m = node_matrix(model.occurrences[k].transform, axes)
                    .map_or(glam::Mat4::IDENTITY, |c| glam::Mat4::from_cols_array(&c));
                // A quantized mesh's dequantization (a uniform scale and a translation)
                // goes into each instance's transform: still a TRS.
                if let Some(g) = grids.get(&mesh.value()) {
                    m *= glam::Mat4::from_cols_array(&g.matrix());
                }
                let (scale, rotation, translation) = m.to_scale_rotation_translation();
                t.push(translation.to_array());
                r.push(rotation.normalize().to_array());
                sc.push(scale.to_array());
            }
            let ta = doc.instance_data(&t.concat(), json::accessor::Type::Vec3, t.len());
            let ra = doc.instance_data(&r.concat(), json::accessor::Type::Vec4, r.len());
            let sa = doc.instance_data(&sc.concat(), json::accessor::Type::Vec3, sc.len());
            let mut others = serde_json::Map::new();
            others.insert(
                "EXT_mesh_gpu_instancing".into(),
                serde_json::json!({"attributes": {
                    "TRANSLATION": ta.value(),
                    "ROTATION": ra.value(),
                    "SCALE": sa.value(),
                }}),
            );
            let first = &model.occurrences[members[0]];
            let mut nodes = vec![doc.root.push(json::Node {
                mesh: Some(mesh),
                name: Some(format!("{} x{}", first.name, members.len())),
                extensions: Some(json::extensions::scene::Node { others }),
                ..Default::default()
            })];
            for &k in members.iter().filter(|_| lines.is_some()) {
                let occ = &model.occurrences[k];
                let label = crate::model::instance_label(&occ.name, occ.instance.as_deref());
                nodes.push(doc.root.push(json::Node {
                    mesh: lines,
                    name: Some(format!("{label} edges")),
                    matrix: node_matrix(occ.transform, axes),
                    ..Default::default()
                }));
            }
            nodes
        })
        .collect();
    for p in 0..n {
        let Some(node) = index[p] else { continue };
        let mut added = vec![false; groups.len()];
        for &k in &kids[p] {
            let children = match group_of[k] {
                Some(g) if added[g] => continue,
                Some(g) => {
                    added[g] = true;
                    group_nodes[g].clone()
                }
                None => match index[k] {
                    Some(c) => vec![c],
                    None => continue,
                },
            };
            let parent = &mut doc.root.nodes[node.value()];
            parent
                .children
                .get_or_insert_with(Vec::new)
                .extend(children);
        }
    }
    let mut roots: Vec<json::Index<json::Node>> =
        roots_o.iter().filter_map(|&o| index[o]).collect();
    for bi in loose {
        let b = &bodies[bi];
        let placement = model
            .bodies
            .get(bi)
            .filter(|_| linked)
            .map_or(glam::DAffine3::IDENTITY, |x| x.placement);
        roots.push(doc.root.push(json::Node {
            mesh: meshes[bi],
            name: Some(b.label()),
            matrix: node_matrix(placement, axes),
            ..Default::default()
        }));
    }
    (roots, !groups.is_empty())
}

/// A body's model edges as one LINES primitive: over the body's shared positions (`shared`,
/// `--normals none`: the faces' very vertices) with segment ranges per edge in its extras, or
/// with positions of its own and each vertex's edge as a feature id (EXT_mesh_features,
/// label `brep_edge`). Returns it and whether it carries feature ids.
fn edge_lines(
    doc: &mut Document,
    body: &BodyMesh,
    shared: Option<json::Index<json::Accessor>>,
    axes: Axes,
    material: json::Index<json::Material>,
) -> (json::mesh::Primitive, bool) {
    let mut attributes = BTreeMap::new();
    let mut pairs: Vec<[u32; 2]> = Vec::new();
    let mut ranges: Vec<[usize; 3]> = Vec::new();
    let (mut p, mut ids) = (Vec::new(), Vec::new());
    for (k, e) in body.brep_edges.iter().enumerate() {
        let first = pairs.len();
        for run in &e.runs {
            match shared {
                Some(_) => pairs.extend(run.windows(2).map(|w| [w[0], w[1]])),
                None => {
                    let base = p.len() as u32;
                    p.extend(run.iter().map(|&v| axes.point(body.positions[v as usize])));
                    ids.extend(std::iter::repeat_n(k as f32, run.len()));
                    pairs.extend((0..run.len() as u32 - 1).map(|i| [base + i, base + i + 1]));
                }
            }
        }
        ranges.push([k, first, pairs.len() - first]);
    }
    let position = match shared {
        Some(a) => a,
        None => doc.positions(&p),
    };
    attributes.insert(Valid(json::mesh::Semantic::Positions), position);
    let features = shared.is_none();
    let extensions = features
        .then(|| doc.feature_ids(&mut attributes, &ids, body.brep_edges.len(), "brep_edge"));
    let indices = doc.index_list(Stream::Lines, pairs.as_flattened());
    // Edge feature, first segment and segment count of each edge.
    let extras = format!("{{\"edges\":{}}}", serde_json::json!(ranges));
    let primitive = json::mesh::Primitive {
        attributes,
        extensions,
        extras: Some(serde_json::value::RawValue::from_string(extras).expect("valid JSON")),
        indices: Some(indices),
        material: Some(material),
        mode: Valid(json::mesh::Mode::Lines),
        targets: None,
    };
    (primitive, features)
}

/// The material of a face colour on a body, made on first use: sRGB turned linear, opaque
/// unless its alpha says otherwise, double-sided on open bodies.
fn material(
    doc: &mut Document,
    materials: &mut BTreeMap<([u32; 4], bool), json::Index<json::Material>>,
    color: Option<[f32; 4]>,
    body: &BodyMesh,
) -> json::Index<json::Material> {
    let rgba = color.unwrap_or([0.8, 0.8, 0.8, 1.0]);
    let key = (rgba.map(f32::to_bits), !body.closed);
    if let Some(&m) = materials.get(&key) {
        return m;
    }
    let opaque = rgba[3] >= 1.0;
    let m = doc.root.push(json::Material {
        name: Some(format!(
            "{}{}",
            match color {
                Some(c) => format!("rgba({:.3}, {:.3}, {:.3}, {:.3})", c[0], c[1], c[2], c[3]),
                None => "default".into(),
            },
            if body.closed { "" } else { " double-sided" }
        )),
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor([
                srgb_to_linear(rgba[0]),
                srgb_to_linear(rgba[1]),
                srgb_to_linear(rgba[2]),
                rgba[3].clamp(0.0, 1.0),
            ]),
            metallic_factor: json::material::StrengthFactor(0.0),
            roughness_factor: json::material::StrengthFactor(0.5),
            ..Default::default()
        },
        alpha_mode: Valid(if opaque {
            json::material::AlphaMode::Opaque
        } else {
            json::material::AlphaMode::Blend
        }),
        double_sided: !body.closed,
        ..Default::default()
    });
    materials.insert(key, m);
    m
}

/// Builds the glTF document and its binary buffer (module contract).
fn build(model: &Model, bodies: &[BodyMesh], opts: GltfOptions) -> (json::Root, Vec<u8>) {
    let mut doc = Document {
        root: json::Root {
            asset: json::Asset {
                generator: Some(format!("bubblemesh {}", env!("CARGO_PKG_VERSION"))),
                version: "2.0".into(),
                // A frame other than glTF's is named, so a reader can undo it.
                extras: (!opts.axes.is_standard()).then(|| {
                    let text = serde_json::json!({
                        "up": opts.axes.up,
                        "units": opts.axes.units,
                    })
                    .to_string();
                    serde_json::value::RawValue::from_string(text).expect("valid JSON extras")
                }),
                ..Default::default()
            },
            ..Default::default()
        },
        streams: BTreeMap::new(),
        accessors: vec![],
        compress: opts.compress == Compress::Meshopt,
        grid: None,
    };
    // The position grid of each quantized mesh (by mesh index), for its nodes.
    let mut grids: BTreeMap<usize, super::meshopt::Grid> = BTreeMap::new();
    // Materials in order of first use, keyed by colour bits and sidedness.
    let mut materials: BTreeMap<([u32; 4], bool), json::Index<json::Material>> = BTreeMap::new();
    let mut any_features = false;
    let mut edge_material = None;
    // One mesh per part, in the part's own coordinates, referenced by every body placing it.
    let mut part_meshes: BTreeMap<usize, Option<json::Index<json::Mesh>>> = BTreeMap::new();
    let mut body_meshes: Vec<Option<json::Index<json::Mesh>>> = Vec::with_capacity(bodies.len());
    for (bi, world) in bodies.iter().enumerate() {
        let placed = model
            .bodies
            .get(bi)
            .filter(|_| model.bodies.len() == bodies.len());
        let part = placed.map_or(usize::MAX - bi, |b| b.part.index());
        if let Some(&m) = part_meshes.get(&part) {
            body_meshes.push(m);
            continue;
        }
        let local = in_part_coordinates(
            world,
            placed.map_or(glam::DAffine3::IDENTITY, |b| b.placement),
        );
        let body = &local;
        doc.grid = if doc.compress {
            position_grid(body, placed.map(|b| b.placement), opts.axes)
        } else {
            None
        };
        let shared = (!opts.normals && !body.triangles.is_empty()).then(|| {
            let p: Vec<[f32; 3]> = body.positions.iter().map(|&p| opts.axes.point(p)).collect();
            doc.positions(&p)
        });
        // The faces of each primitive, in order of first appearance: one face each, or every
        // face of one material.
        let mut groups: Vec<(json::Index<json::Material>, Vec<usize>)> = Vec::new();
        for (k, f) in body.faces.iter().enumerate() {
            if f.triangles.is_empty() {
                continue;
            }
            let m = material(
                &mut doc,
                &mut materials,
                model.faces[f.face.index()].color,
                body,
            );
            match groups.iter_mut().find(|g| g.0 == m) {
                Some(g) if opts.primitives == Primitives::Material => g.1.push(k),
                _ => groups.push((m, vec![k])),
            }
        }
        let mut primitives = Vec::new();
        for (material, faces) in groups {
            let mut attributes = BTreeMap::new();
            let mut ranges: Vec<[usize; 3]> = Vec::new();
            let mut first = 0usize;
            for &k in &faces {
                let n = body.faces[k].triangles.len();
                ranges.push([k, first, n]);
                first += n;
            }
            let features = opts.primitives == Primitives::Material && shared.is_none();
            let mut extensions = None;
            let indices = match shared {
                Some(p) => {
                    attributes.insert(Valid(json::mesh::Semantic::Positions), p);
                    let n = body.positions.len();
                    let tris: Vec<[u32; 3]> = faces
                        .iter()
                        .flat_map(|&k| {
                            let face = &body.triangles[body.faces[k].triangles.clone()];
                            if doc.compress {
                                super::meshopt::optimize_triangles(face, n)
                            } else {
                                face.to_vec()
                            }
                        })
                        .collect();
                    doc.indices(&tris)
                }
                None => {
                    // Each face's own vertex set, numbered in first-use order, one after another.
                    let (mut p, mut n, mut ids, mut tris) = (vec![], vec![], vec![], vec![]);
                    for &k in &faces {
                        let f = &body.faces[k];
                        let base = p.len() as u32;
                        let mut local = f.local_triangles(&body.triangles);
                        // Compressed: cache order, then vertices by first use.
                        let order: Vec<u32> = if doc.compress {
                            let (t, order) =
                                super::meshopt::optimize_face(&local, f.vertices.len());
                            local = t;
                            order
                        } else {
                            (0..f.vertices.len() as u32).collect()
                        };
                        p.extend(order.iter().map(|&i| {
                            opts.axes
                                .point(body.positions[f.vertices[i as usize] as usize])
                        }));
                        n.extend(
                            order
                                .iter()
                                .map(|&i| opts.axes.normal(f.normals[i as usize])),
                        );
                        ids.extend(std::iter::repeat_n(k as f32, order.len()));
                        tris.extend(local.iter().map(|t| t.map(|i| i + base)));
                    }
                    let pa = doc.positions(&p);
                    let na = doc.normals(&n);
                    attributes.insert(Valid(json::mesh::Semantic::Positions), pa);
                    attributes.insert(Valid(json::mesh::Semantic::Normals), na);
                    if features {
                        let count = body.faces.len();
                        extensions =
                            Some(doc.feature_ids(&mut attributes, &ids, count, "brep_face"));
                    }
                    doc.indices(&tris)
                }
            };
            let extras = match opts.primitives {
                Primitives::Face => {
                    let f = &body.faces[faces[0]];
                    match model.faces[f.face.index()].step_id {
                        Some(id) => format!("{{\"face\":{},\"step_id\":{id}}}", f.face.index()),
                        None => format!("{{\"face\":{}}}", f.face.index()),
                    }
                }
                // Feature (the face's index in the mesh's feature table), first triangle and
                // triangle count of each face, in index order.
                Primitives::Material => format!("{{\"faces\":{}}}", serde_json::json!(ranges)),
            };
            any_features |= extensions.is_some();
            primitives.push(json::mesh::Primitive {
                attributes,
                extensions,
                extras: Some(
                    serde_json::value::RawValue::from_string(extras).expect("valid JSON extras"),
                ),
                indices: Some(indices),
                material: Some(material),
                mode: Valid(json::mesh::Mode::Triangles),
                targets: None,
            });
        }
        if opts.edges && !body.brep_edges.is_empty() {
            let m = *edge_material.get_or_insert_with(|| {
                doc.root.push(json::Material {
                    name: Some("edges".into()),
                    pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                        base_color_factor: json::material::PbrBaseColorFactor([0.0, 0.0, 0.0, 1.0]),
                        metallic_factor: json::material::StrengthFactor(0.0),
                        roughness_factor: json::material::StrengthFactor(1.0),
                        ..Default::default()
                    },
                    ..Default::default()
                })
            });
            let (p, any) = edge_lines(&mut doc, body, shared, opts.axes, m);
            any_features |= any;
            primitives.push(p);
        }
        // The feature tables: feature k is the body's k-th face, edge feature k its k-th
        // model edge.
        let mut tables = serde_json::Map::new();
        if opts.primitives == Primitives::Material {
            let features: Vec<serde_json::Value> = body
                .faces
                .iter()
                .map(|f| match model.faces[f.face.index()].step_id {
                    Some(id) => serde_json::json!({"face": f.face.index(), "step_id": id}),
                    None => serde_json::json!({"face": f.face.index()}),
                })
                .collect();
            tables.insert("features".into(), features.into());
        }
        if opts.edges {
            let edges: Vec<serde_json::Value> = body
                .brep_edges
                .iter()
                .map(|e| match model.edges[e.edge.index()].step_id {
                    Some(id) => serde_json::json!({"edge": e.edge.index(), "step_id": id}),
                    None => serde_json::json!({"edge": e.edge.index()}),
                })
                .collect();
            tables.insert("edge_features".into(), edges.into());
        }
        let table = (!tables.is_empty()).then(|| {
            let text = serde_json::Value::Object(tables).to_string();
            serde_json::value::RawValue::from_string(text).expect("valid JSON extras")
        });
        let mesh = (!primitives.is_empty()).then(|| {
            doc.root.push(json::Mesh {
                extensions: None,
                extras: table,
                name: Some(body.name.clone()),
                primitives,
                weights: None,
            })
        });
        if let (Some(m), Some(g)) = (mesh, doc.grid) {
            grids.insert(m.value(), g);
        }
        part_meshes.insert(part, mesh);
        body_meshes.push(mesh);
    }
    let gpu = opts.instancing == Instancing::Gpu;
    let (nodes, instanced) = node_tree(
        &mut doc,
        model,
        bodies,
        &body_meshes,
        opts.axes,
        &mut grids,
        gpu,
    );
    dequantize_on_nodes(&mut doc.root, &grids);
    let mut used = Vec::new();
    if any_features {
        used.push("EXT_mesh_features");
    }
    if instanced {
        used.push("EXT_mesh_gpu_instancing");
    }
    let quantized = !grids.is_empty() || doc.streams.contains_key(&Stream::Normal8);
    let mut required = Vec::new();
    if quantized {
        required.push("KHR_mesh_quantization");
    }
    if doc.compress && doc.streams.values().any(|s| !s.is_empty()) {
        required.push("EXT_meshopt_compression");
    }
    doc.root.extensions_used = used
        .iter()
        .chain(&required)
        .map(|s| s.to_string())
        .collect();
    doc.root.extensions_required = required.iter().map(|s| s.to_string()).collect();
    let scene = doc.root.push(json::Scene {
        extensions: None,
        extras: None,
        name: Some(model.provenance.originating_system.clone()).filter(|s| !s.is_empty()),
        nodes,
    });
    doc.root.scene = Some(scene);
    let bin = if doc.compress {
        compressed_layout(&mut doc, opts.binary)
    } else {
        plain_layout(&mut doc, opts.binary)
    };
    (doc.root, if opts.binary { bin } else { Vec::new() })
}

/// The grid a part's mesh is quantized on, if one keeps it within its faces' tolerances:
/// the step bound of [`super::meshopt::max_step`] in the file's unit, divided by how much the
/// placement can stretch a distance (placements are rigid motions, this is 1 for them).
fn position_grid(
    body: &BodyMesh,
    placement: Option<glam::DAffine3>,
    axes: Axes,
) -> Option<super::meshopt::Grid> {
    let faces = body
        .faces
        .iter()
        .filter(|f| !f.triangles.is_empty())
        .map(|f| (f.tolerance, f.max_chord_error));
    let stretch = placement.map_or(1.0, |p| {
        let m = p.matrix3;
        [m.x_axis, m.y_axis, m.z_axis]
            .map(|c| c.length())
            .into_iter()
            .fold(1.0, f64::max)
    });
    let unit = match axes.units {
        Units::M => 1e-3,
        Units::Mm => 1.0,
    };
    let max_step = super::meshopt::max_step(faces) * unit / stretch;
    let points: Vec<[f32; 3]> = body.positions.iter().map(|&p| axes.point(p)).collect();
    super::meshopt::Grid::fit(&points, max_step).filter(|g| g.keeps(&points, &body.triangles))
}

/// Every node drawing a quantized mesh (other than GPU instances, whose transforms already
/// include it) dequantizes it: the grid's matrix as the node's own where the node has no
/// transform or children, else on a child node that takes over the mesh.
fn dequantize_on_nodes(root: &mut json::Root, grids: &BTreeMap<usize, super::meshopt::Grid>) {
    for i in 0..root.nodes.len() {
        let node = &root.nodes[i];
        let Some(grid) = node.mesh.and_then(|m| grids.get(&m.value())) else {
            continue;
        };
        if node.extensions.is_some() {
            continue;
        }
        if node.matrix.is_none() && node.children.is_none() {
            root.nodes[i].matrix = Some(grid.matrix());
            continue;
        }
        let (mesh, name) = (root.nodes[i].mesh.take(), root.nodes[i].name.clone());
        let child = root.push(json::Node {
            mesh,
            name,
            matrix: Some(grid.matrix()),
            ..Default::default()
        });
        root.nodes[i]
            .children
            .get_or_insert_with(Vec::new)
            .insert(0, child);
    }
}

/// One buffer: vertex data, feature ids, indices (triangles, then lines), instance
/// transforms, each stream one view. Returns the buffer's bytes.
fn plain_layout(doc: &mut Document, binary: bool) -> Vec<u8> {
    // Line pairs share the triangles' view here.
    if let Some(lines) = doc.streams.remove(&Stream::Lines) {
        let shift = doc.offset(Stream::Triangles);
        for (stream, a) in &mut doc.accessors {
            if *stream == Stream::Lines {
                *stream = Stream::Triangles;
                let acc = &mut doc.root.accessors[a.value()];
                let at = acc.byte_offset.map_or(0, |o| o.0 as usize);
                acc.byte_offset = Some(USize64::from(at + shift));
            }
        }
        doc.streams
            .entry(Stream::Triangles)
            .or_default()
            .extend_from_slice(&lines);
    }
    let mut bin = Vec::new();
    let mut places = Vec::new();
    for (&stream, bytes) in &doc.streams {
        places.push((stream, bin.len(), bytes.len()));
        bin.extend_from_slice(bytes);
    }
    if bin.is_empty() {
        return bin;
    }
    let buffer = data_buffer(&mut doc.root, &bin, binary);
    let mut view_of = BTreeMap::new();
    for (stream, offset, len) in places {
        let v = stream_view(&mut doc.root, stream, buffer, offset, len, None);
        view_of.insert(stream, v);
    }
    give_views(doc, &view_of);
    bin
}

/// EXT_meshopt_compression: buffer 0 holds each stream compressed (padded to 4 bytes) and
/// the instance transforms as they are; buffer 1 is the fallback, no data, only the size the
/// decoded views take, which the compressed views' parents point into. Returns buffer 0.
fn compressed_layout(doc: &mut Document, binary: bool) -> Vec<u8> {
    let mut bin = Vec::new();
    let mut fallback_len = 0usize;
    // (stream, compressed offset and length, fallback offset, decoded length)
    let mut places = Vec::new();
    for (&stream, bytes) in doc.streams.iter().filter(|s| !s.1.is_empty()) {
        let at = bin.len();
        match stream.codec() {
            Some(mode) => {
                let encoded = super::meshopt::encode(bytes, mode);
                bin.extend_from_slice(&encoded);
                while bin.len() % 4 != 0 {
                    bin.push(0);
                }
                places.push((stream, at, encoded.len(), Some(fallback_len), bytes.len()));
                fallback_len += bytes.len();
            }
            None => {
                bin.extend_from_slice(bytes);
                places.push((stream, at, bytes.len(), None, bytes.len()));
            }
        }
    }
    if places.is_empty() {
        return bin;
    }
    let buffer = data_buffer(&mut doc.root, &bin, binary);
    let fallback = (fallback_len > 0).then(|| {
        let mut others = serde_json::Map::new();
        others.insert(
            "EXT_meshopt_compression".into(),
            serde_json::json!({"fallback": true}),
        );
        doc.root.push(json::Buffer {
            byte_length: USize64::from(fallback_len),
            name: None,
            uri: None,
            extensions: Some(json::extensions::buffer::Buffer { others }),
            extras: None,
        })
    });
    let mut view_of = BTreeMap::new();
    for (stream, at, len, decoded_at, decoded_len) in places {
        let (parent, offset, length, extensions) = match (decoded_at, fallback) {
            (Some(decoded_at), Some(fallback)) => {
                let mode = stream.codec().expect("a compressed stream");
                let mut others = serde_json::Map::new();
                others.insert(
                    "EXT_meshopt_compression".into(),
                    serde_json::json!({
                        "buffer": buffer.value(),
                        "byteOffset": at,
                        "byteLength": len,
                        "byteStride": mode.stride(),
                        "mode": mode.name(),
                        "count": decoded_len / mode.stride(),
                    }),
                );
                let ext = json::extensions::buffer::View { others };
                (fallback, decoded_at, decoded_len, Some(ext))
            }
            _ => (buffer, at, len, None),
        };
        let v = stream_view(&mut doc.root, stream, parent, offset, length, extensions);
        view_of.insert(stream, v);
    }
    give_views(doc, &view_of);
    bin
}

/// The buffer holding `bin`: the GLB's BIN chunk, or a data URI in a .gltf.
fn data_buffer(root: &mut json::Root, bin: &[u8], binary: bool) -> json::Index<json::Buffer> {
    root.push(json::Buffer {
        byte_length: USize64::from(bin.len()),
        name: None,
        uri: (!binary).then(|| data_uri(bin)),
        extensions: None,
        extras: None,
    })
}

/// The view of `stream`'s `len` bytes at `offset` in `buffer`, with its stride and target.
fn stream_view(
    root: &mut json::Root,
    stream: Stream,
    buffer: json::Index<json::Buffer>,
    offset: usize,
    len: usize,
    extensions: Option<json::extensions::buffer::View>,
) -> json::Index<json::buffer::View> {
    root.push(json::buffer::View {
        buffer,
        byte_length: USize64::from(len),
        byte_offset: Some(USize64::from(offset)),
        byte_stride: stream.stride().map(json::buffer::Stride),
        name: None,
        target: stream.target().map(Valid),
        extensions,
        extras: None,
    })
}

/// Each accessor its stream's view.
fn give_views(doc: &mut Document, view_of: &BTreeMap<Stream, json::Index<json::buffer::View>>) {
    for (stream, a) in &doc.accessors {
        doc.root.accessors[a.value()].buffer_view = view_of.get(stream).copied();
    }
}

fn data_uri(bin: &[u8]) -> String {
    format!(
        "data:application/octet-stream;base64,{}",
        super::base64::encode(bin)
    )
}

/// Writes all bodies as one glTF or GLB document.
pub fn write_gltf(
    model: &Model,
    bodies: &[BodyMesh],
    opts: GltfOptions,
    w: &mut dyn Write,
) -> std::io::Result<()> {
    let (root, bin) = build(model, bodies, opts);
    let mut text = root.to_vec().map_err(std::io::Error::other)?;
    if !opts.binary {
        return w.write_all(&text);
    }
    // GLB: 12-byte header, JSON chunk padded with spaces, BIN chunk padded with zeros.
    while text.len() % 4 != 0 {
        text.push(b' ');
    }
    let mut bin = bin;
    while bin.len() % 4 != 0 {
        bin.push(0);
    }
    let bin_chunk = if bin.is_empty() { 0 } else { 8 + bin.len() };
    let total = 12 + 8 + text.len() + bin_chunk;
    let total = u32::try_from(total)
        .map_err(|_| std::io::Error::other("the mesh is too large for one GLB (4 GiB)"))?;
    w.write_all(b"glTF")?;
    w.write_all(&2u32.to_le_bytes())?;
    w.write_all(&total.to_le_bytes())?;
    w.write_all(&(text.len() as u32).to_le_bytes())?;
    w.write_all(b"JSON")?;
    w.write_all(&text)?;
    if !bin.is_empty() {
        w.write_all(&(bin.len() as u32).to_le_bytes())?;
        w.write_all(b"BIN\0")?;
        w.write_all(&bin)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// CAD +Z up becomes glTF +Y up, millimetres become metres, and the frame stays
    /// right-handed (x cross y = z holds after the map).
    #[test]
    fn axes_and_units() {
        assert_eq!(to_gltf(DVec3::new(0.0, 0.0, 1000.0)), [0.0, 1.0, 0.0]);
        assert_eq!(to_gltf(DVec3::new(0.0, 1000.0, 0.0)), [0.0, 0.0, -1.0]);
        let [x, y, z] = [DVec3::X, DVec3::Y, DVec3::Z].map(|v| {
            let p = to_gltf(v * 1000.0);
            DVec3::new(p[0] as f64, p[1] as f64, p[2] as f64)
        });
        assert!((x.cross(y) - z).length() < 1e-12);
    }

    /// `--up z --units mm` writes the CAD coordinates as they are; `--up z` alone scales only.
    #[test]
    fn other_axes_and_units() {
        let p = DVec3::new(1.0, 2.0, 3.0);
        let mm_z = Axes {
            up: Up::Z,
            units: Units::Mm,
        };
        assert_eq!(mm_z.point(p), [1.0, 2.0, 3.0]);
        let m_z = Axes {
            up: Up::Z,
            units: Units::M,
        };
        assert_eq!(m_z.point(p), [0.001, 0.002, 0.003]);
        let mm_y = Axes {
            up: Up::Y,
            units: Units::Mm,
        };
        assert_eq!(mm_y.point(p), [1.0, 3.0, -2.0]);
        assert_eq!(mm_z.normal(DVec3::Z), [0.0, 0.0, 1.0]);
        assert!(!mm_z.is_standard() && Axes::default().is_standard());
    }

    /// A bare node drawing a quantized mesh takes the grid's matrix itself; one with a
    /// transform (an occurrence) keeps it and hands the mesh to a child with the grid's
    /// matrix, first among its children; a node of an unquantized mesh is left alone.
    #[test]
    fn dequantization_goes_where_it_cannot_move_anything_else() {
        let mut root = json::Root::default();
        let mesh = |root: &mut json::Root| {
            root.push(json::Mesh {
                extensions: None,
                extras: None,
                name: None,
                primitives: vec![],
                weights: None,
            })
        };
        let (quantized, plain) = (mesh(&mut root), mesh(&mut root));
        let grid = super::super::meshopt::Grid {
            origin: [1.0, 2.0, 3.0],
            step: 0.5,
        };
        let placed = [0.0f32; 16];
        let other = root.push(json::Node::default());
        let bare = root.push(json::Node {
            mesh: Some(quantized),
            ..Default::default()
        });
        let occurrence = root.push(json::Node {
            mesh: Some(quantized),
            matrix: Some(placed),
            children: Some(vec![other]),
            ..Default::default()
        });
        let untouched = root.push(json::Node {
            mesh: Some(plain),
            ..Default::default()
        });
        let grids = BTreeMap::from([(quantized.value(), grid)]);
        dequantize_on_nodes(&mut root, &grids);
        assert_eq!(root.nodes[bare.value()].matrix, Some(grid.matrix()));
        let o = &root.nodes[occurrence.value()];
        assert_eq!((o.mesh, o.matrix), (None, Some(placed)));
        let children = o.children.clone().unwrap();
        assert_eq!(children.len(), 2);
        assert_eq!(children[1], other);
        let child = &root.nodes[children[0].value()];
        assert_eq!(
            (child.mesh, child.matrix),
            (Some(quantized), Some(grid.matrix()))
        );
        assert_eq!(root.nodes[untouched.value()].matrix, None);
        assert_eq!(grid.matrix()[12..15], [1.0, 2.0, 3.0]);
    }

    #[test]
    fn srgb_black_white_and_mid_grey() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        assert!((srgb_to_linear(0.5) - 0.2140).abs() < 1e-3);
    }
}
