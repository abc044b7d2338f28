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

/// The binary buffer and its views: one for vertex attributes (stride 12: every attribute is
/// a VEC3 of f32), one for indices.
#[derive(Default)]
struct Buffers {
    /// Per-instance transforms (EXT_mesh_gpu_instancing), a view of their own.
    instance: Vec<u8>,
    vertex: Vec<u8>,
    /// Scalar f32 vertex attributes (feature ids), in a view of their own (stride 4).
    scalar: Vec<u8>,
    index: Vec<u8>,
}

struct Document {
    root: json::Root,
    buffers: Buffers,
    /// Accessors, to be given their view once the two views' places are known.
    vertex_accessors: Vec<json::Index<json::Accessor>>,
    scalar_accessors: Vec<json::Index<json::Accessor>>,
    instance_accessors: Vec<json::Index<json::Accessor>>,
    index_accessors: Vec<json::Index<json::Accessor>>,
}

/// An accessor of `count` elements of `type_` at `offset` in a buffer view that is given
/// once the views' places are known; `bounds` are a POSITION accessor's min and max.
fn accessor(
    offset: usize,
    count: usize,
    component: json::accessor::ComponentType,
    type_: json::accessor::Type,
    bounds: Option<([f32; 3], [f32; 3])>,
) -> json::Accessor {
    let bound = |b: [f32; 3]| serde_json::json!([b[0] as f64, b[1] as f64, b[2] as f64]);
    json::Accessor {
        buffer_view: None,
        byte_offset: Some(USize64::from(offset)),
        count: USize64::from(count),
        component_type: Valid(json::accessor::GenericComponentType(component)),
        extensions: None,
        extras: None,
        type_: Valid(type_),
        min: bounds.map(|b| bound(b.0)),
        max: bounds.map(|b| bound(b.1)),
        name: None,
        normalized: false,
        sparse: None,
    }
}

fn push_f32s(buffer: &mut Vec<u8>, values: &[f32]) -> usize {
    let offset = buffer.len();
    for v in values {
        buffer.extend_from_slice(&v.to_le_bytes());
    }
    offset
}

impl Document {
    /// Per-instance f32 data of `count` elements of `type_`.
    fn instance_data(
        &mut self,
        values: &[f32],
        type_: json::accessor::Type,
        count: usize,
    ) -> json::Index<json::Accessor> {
        let offset = push_f32s(&mut self.buffers.instance, values);
        let f32s = json::accessor::ComponentType::F32;
        let a = self.root.push(accessor(offset, count, f32s, type_, None));
        self.instance_accessors.push(a);
        a
    }

    /// A SCALAR f32 vertex attribute (exact for integers below 2^24: glTF has no 32-bit
    /// integer vertex attributes).
    fn scalars(&mut self, values: &[f32]) -> json::Index<json::Accessor> {
        let offset = push_f32s(&mut self.buffers.scalar, values);
        let (f32s, scalar) = (
            json::accessor::ComponentType::F32,
            json::accessor::Type::Scalar,
        );
        let a = self
            .root
            .push(accessor(offset, values.len(), f32s, scalar, None));
        self.scalar_accessors.push(a);
        a
    }

    fn vec3s(&mut self, values: &[[f32; 3]], with_bounds: bool) -> json::Index<json::Accessor> {
        let offset = push_f32s(&mut self.buffers.vertex, values.as_flattened());
        let (mut lo, mut hi) = ([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]);
        for v in values {
            for k in 0..3 {
                lo[k] = lo[k].min(v[k]);
                hi[k] = hi[k].max(v[k]);
            }
        }
        let (f32s, vec3) = (
            json::accessor::ComponentType::F32,
            json::accessor::Type::Vec3,
        );
        let bounds = with_bounds.then_some((lo, hi));
        let a = self
            .root
            .push(accessor(offset, values.len(), f32s, vec3, bounds));
        self.vertex_accessors.push(a);
        a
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
        self.index_list(triangles.as_flattened())
    }

    fn index_list(&mut self, list: &[u32]) -> json::Index<json::Accessor> {
        let offset = self.buffers.index.len();
        for i in list {
            self.buffers.index.extend_from_slice(&i.to_le_bytes());
        }
        let (u32s, scalar) = (
            json::accessor::ComponentType::U32,
            json::accessor::Type::Scalar,
        );
        let a = self
            .root
            .push(accessor(offset, list.len(), u32s, scalar, None));
        self.index_accessors.push(a);
        a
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
    let group_nodes: Vec<json::Index<json::Node>> = groups
        .iter()
        .map(|(mesh, members)| {
            let (mut t, mut r, mut sc) = (vec![], vec![], vec![]);
            for &k in members {
                let m = node_matrix(model.occurrences[k].transform, axes)
                    .map_or(glam::Mat4::IDENTITY, |c| glam::Mat4::from_cols_array(&c));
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
            doc.root.push(json::Node {
                mesh: Some(*mesh),
                name: Some(format!("{} x{}", first.name, members.len())),
                extensions: Some(json::extensions::scene::Node { others }),
                ..Default::default()
            })
        })
        .collect();
    for p in 0..n {
        let Some(node) = index[p] else { continue };
        let mut added = vec![false; groups.len()];
        for &k in &kids[p] {
            let child = match group_of[k] {
                Some(g) if added[g] => continue,
                Some(g) => {
                    added[g] = true;
                    group_nodes[g]
                }
                None => match index[k] {
                    Some(c) => c,
                    None => continue,
                },
            };
            let parent = &mut doc.root.nodes[node.value()];
            parent.children.get_or_insert_with(Vec::new).push(child);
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
        None => doc.vec3s(&p, true),
    };
    attributes.insert(Valid(json::mesh::Semantic::Positions), position);
    let features = shared.is_none();
    let extensions = features
        .then(|| doc.feature_ids(&mut attributes, &ids, body.brep_edges.len(), "brep_edge"));
    let indices = doc.index_list(pairs.as_flattened());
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
        buffers: Buffers::default(),
        vertex_accessors: vec![],
        scalar_accessors: vec![],
        instance_accessors: vec![],
        index_accessors: vec![],
    };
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
        let shared = (!opts.normals && !body.triangles.is_empty()).then(|| {
            let p: Vec<[f32; 3]> = body.positions.iter().map(|&p| opts.axes.point(p)).collect();
            doc.vec3s(&p, true)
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
                    let tris: Vec<[u32; 3]> = faces
                        .iter()
                        .flat_map(|&k| {
                            body.triangles[body.faces[k].triangles.clone()]
                                .iter()
                                .copied()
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
                        p.extend(
                            f.vertices
                                .iter()
                                .map(|&v| opts.axes.point(body.positions[v as usize])),
                        );
                        n.extend(f.normals.iter().map(|&n| opts.axes.normal(n)));
                        ids.extend(std::iter::repeat_n(k as f32, f.vertices.len()));
                        tris.extend(
                            f.local_triangles(&body.triangles)
                                .iter()
                                .map(|t| t.map(|i| i + base)),
                        );
                    }
                    let pa = doc.vec3s(&p, true);
                    let na = doc.vec3s(&n, false);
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
        part_meshes.insert(part, mesh);
        body_meshes.push(mesh);
    }
    let gpu = opts.instancing == Instancing::Gpu;
    let (nodes, instanced) = node_tree(&mut doc, model, bodies, &body_meshes, opts.axes, gpu);
    if any_features {
        doc.root.extensions_used.push("EXT_mesh_features".into());
    }
    if instanced {
        doc.root
            .extensions_used
            .push("EXT_mesh_gpu_instancing".into());
    }
    let scene = doc.root.push(json::Scene {
        extensions: None,
        extras: None,
        name: Some(model.provenance.originating_system.clone()).filter(|s| !s.is_empty()),
        nodes,
    });
    doc.root.scene = Some(scene);
    // One buffer: vertex data, then indices (both multiples of 4 bytes long).
    let Buffers {
        instance,
        vertex,
        scalar,
        index,
    } = doc.buffers;
    let mut bin = vertex;
    let vertex_len = bin.len();
    bin.extend_from_slice(&scalar);
    let scalar_len = scalar.len();
    bin.extend_from_slice(&index);
    let instance_at = bin.len();
    bin.extend_from_slice(&instance);
    if !bin.is_empty() {
        let buffer = doc.root.push(json::Buffer {
            byte_length: USize64::from(bin.len()),
            name: None,
            uri: (!opts.binary).then(|| {
                format!(
                    "data:application/octet-stream;base64,{}",
                    super::base64::encode(&bin)
                )
            }),
            extensions: None,
            extras: None,
        });
        let mut view = |offset: usize, len: usize, stride, target| {
            doc.root.push(json::buffer::View {
                buffer,
                byte_length: USize64::from(len),
                byte_offset: Some(USize64::from(offset)),
                byte_stride: stride,
                name: None,
                target: Some(Valid(target)),
                extensions: None,
                extras: None,
            })
        };
        let vertex_view = (vertex_len > 0).then(|| {
            view(
                0,
                vertex_len,
                Some(json::buffer::Stride(12)),
                json::buffer::Target::ArrayBuffer,
            )
        });
        let scalar_view = (scalar_len > 0).then(|| {
            view(
                vertex_len,
                scalar_len,
                Some(json::buffer::Stride(4)),
                json::buffer::Target::ArrayBuffer,
            )
        });
        let index_view = view(
            vertex_len + scalar_len,
            index.len(),
            None,
            json::buffer::Target::ElementArrayBuffer,
        );
        for a in doc.vertex_accessors {
            doc.root.accessors[a.value()].buffer_view = vertex_view;
        }
        for a in doc.scalar_accessors {
            doc.root.accessors[a.value()].buffer_view = scalar_view;
        }
        if !instance.is_empty() {
            // Instance attributes are read by the application, not bound as vertex data:
            // no target, no stride.
            let v = doc.root.push(json::buffer::View {
                buffer,
                byte_length: USize64::from(instance.len()),
                byte_offset: Some(USize64::from(instance_at)),
                byte_stride: None,
                name: None,
                target: None,
                extensions: None,
                extras: None,
            });
            for a in doc.instance_accessors {
                doc.root.accessors[a.value()].buffer_view = Some(v);
            }
        }
        for a in doc.index_accessors {
            doc.root.accessors[a.value()].buffer_view = Some(index_view);
        }
    }
    if !opts.binary {
        bin.clear();
    }
    (doc.root, bin)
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

    #[test]
    fn srgb_black_white_and_mid_grey() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-6);
        assert!((srgb_to_linear(0.5) - 0.2140).abs() < 1e-3);
    }
}
