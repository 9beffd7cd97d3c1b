//! glTF 2.0 binary (`.glb`) output of metric meshes in the camera frame.
//!
//! # Layout
//!
//! One scene with one root node, whose only job is the axis change below, and one child node
//! per [`GlbMesh`] (named after it). Each mesh has one triangle primitive: `POSITION` (f32
//! VEC3, with the `min`/`max` the spec requires), `NORMAL` (f32 VEC3, area-weighted vertex
//! normals; +z for a vertex on no proper triangle, as glTF wants unit normals), `u32` indices,
//! and its own PBR material with the mesh colour as base colour (metallic 0, roughness 0.9,
//! blended when alpha < 1, double-sided so a flipped predicted face still shows). Units are
//! metres, as glTF specifies. All data lives in the one binary chunk; a mesh without
//! triangles gets a node without a mesh.
//!
//! # Frames
//!
//! Vertices are written exactly as given, in the OpenCV camera frame (x right, y down,
//! z forward). glTF's frame is x right, y up, z backward (the camera looks along −z). The two
//! differ by a rotation of 180° about x, `(x, y, z) → (x, −y, −z)`, applied **once**, as the
//! root node's rotation quaternion `[x, y, z, w] = [1, 0, 0, 0]`. A viewer thus shows the scene
//! as the camera saw it, and the positions in the file stay the camera-frame numbers that the
//! rest of msos uses.

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::Path;

use gltf_json as json;
use json::validation::Checked::Valid;
use json::validation::USize64;

use super::IoError;
use super::atomic::write_atomic;
use crate::geometry::TriMesh;

/// `gltf_from_camera`: the root node's rotation as a quaternion `[x, y, z, w]`, 180° about x
/// (OpenCV camera axes → glTF axes: y up, z towards the viewer).
pub const GLTF_FROM_CAMERA: [f32; 4] = [1.0, 0.0, 0.0, 0.0];

/// One mesh of a `.glb` scene.
#[derive(Debug, Clone)]
pub struct GlbMesh<'a> {
    /// Node and mesh name in the file.
    pub name: String,
    /// Vertices in the camera frame, metres.
    pub mesh_in_camera: &'a TriMesh,
    /// Linear RGBA in [0, 1].
    pub color_rgba: [f32; 4],
}

/// The `.glb` bytes of a scene of `meshes` (see the module docs for the layout).
pub fn write_glb(meshes: &[GlbMesh<'_>]) -> Result<Vec<u8>, IoError> {
    let mut root = json::Root {
        asset: json::Asset { generator: Some(format!("msos {}", env!("CARGO_PKG_VERSION"))), ..Default::default() },
        ..Default::default()
    };
    let mut bin: Vec<u8> = Vec::new();
    // Views are filled in as the bytes are appended; the buffer comes first so views can
    // point at it.
    let buffer = root.push(json::Buffer {
        byte_length: USize64(0),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });

    let mut children = Vec::with_capacity(meshes.len());
    for glb_mesh in meshes {
        validate_color(glb_mesh)?;
        let mesh = glb_mesh.mesh_in_camera;
        let node_mesh = if mesh.triangles().is_empty() {
            None
        } else {
            let positions: Vec<[f32; 3]> = mesh.positions().iter().map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
            let normals: Vec<[f32; 3]> = mesh
                .vertex_normals()
                .iter()
                .map(|n| if n.norm_squared() > 0.0 { [n.x as f32, n.y as f32, n.z as f32] } else { [0.0, 0.0, 1.0] })
                .collect();
            let (min, max) = bounds(&positions);
            let count = positions.len();
            let position_view = push_view(&mut root, buffer, &mut bin, bytes_of_vec3(&positions), json::buffer::Target::ArrayBuffer);
            let normal_view = push_view(&mut root, buffer, &mut bin, bytes_of_vec3(&normals), json::buffer::Target::ArrayBuffer);
            let indices: Vec<u8> = mesh.triangles().iter().flatten().flat_map(|i| i.to_le_bytes()).collect();
            let index_view = push_view(&mut root, buffer, &mut bin, indices, json::buffer::Target::ElementArrayBuffer);
            let vec3 = |view, min_max: Option<([f32; 3], [f32; 3])>| json::Accessor {
                buffer_view: Some(view),
                byte_offset: None,
                count: USize64::from(count),
                component_type: Valid(json::accessor::GenericComponentType(json::accessor::ComponentType::F32)),
                extensions: None,
                extras: Default::default(),
                type_: Valid(json::accessor::Type::Vec3),
                min: min_max.map(|(lo, _)| json::Value::from(lo.to_vec())),
                max: min_max.map(|(_, hi)| json::Value::from(hi.to_vec())),
                name: None,
                normalized: false,
                sparse: None,
            };
            let position_accessor = root.push(vec3(position_view, Some((min, max))));
            let normal_accessor = root.push(vec3(normal_view, None));
            let index_accessor = root.push(json::Accessor {
                buffer_view: Some(index_view),
                byte_offset: None,
                count: USize64::from(mesh.triangles().len() * 3),
                component_type: Valid(json::accessor::GenericComponentType(json::accessor::ComponentType::U32)),
                extensions: None,
                extras: Default::default(),
                type_: Valid(json::accessor::Type::Scalar),
                min: None,
                max: None,
                name: None,
                normalized: false,
                sparse: None,
            });
            let material = root.push(material(glb_mesh));
            let attributes = BTreeMap::from([
                (Valid(json::mesh::Semantic::Positions), position_accessor),
                (Valid(json::mesh::Semantic::Normals), normal_accessor),
            ]);
            Some(root.push(json::Mesh {
                extensions: None,
                extras: Default::default(),
                name: Some(glb_mesh.name.clone()),
                primitives: vec![json::mesh::Primitive {
                    attributes,
                    extensions: None,
                    extras: Default::default(),
                    indices: Some(index_accessor),
                    material: Some(material),
                    mode: Valid(json::mesh::Mode::Triangles),
                    targets: None,
                }],
                weights: None,
            }))
        };
        children.push(root.push(json::Node { mesh: node_mesh, name: Some(glb_mesh.name.clone()), ..Default::default() }));
    }
    let camera_root = root.push(json::Node {
        name: Some("opencv_camera_to_gltf".into()),
        rotation: Some(json::scene::UnitQuaternion(GLTF_FROM_CAMERA)),
        children: (!children.is_empty()).then_some(children),
        ..Default::default()
    });
    let scene = root.push(json::Scene { extensions: None, extras: Default::default(), name: None, nodes: vec![camera_root] });
    root.scene = Some(scene);

    if bin.is_empty() {
        // glTF forbids a zero-length buffer.
        root.buffers.clear();
    } else {
        root.buffers[0].byte_length = USize64::from(bin.len());
    }
    // The GLB header stores the total length as u32.
    if bin.len() > (u32::MAX as usize) / 2 {
        return Err(IoError::Gltf(format!("{} bytes of mesh data do not fit a .glb", bin.len())));
    }
    let json_text = json::serialize::to_string(&root).map_err(|e| IoError::Gltf(format!("cannot serialise the glTF JSON: {e}")))?;
    let glb = gltf::binary::Glb {
        // `to_vec` computes the length itself.
        header: gltf::binary::Header { magic: *b"glTF", version: 2, length: 0 },
        json: Cow::Owned(json_text.into_bytes()),
        bin: (!bin.is_empty()).then_some(Cow::Owned(bin)),
    };
    glb.to_vec().map_err(|e| IoError::Gltf(format!("cannot write the .glb container: {e}")))
}

/// Writes [`write_glb`]'s bytes to `path` atomically.
pub fn save_glb(path: &Path, meshes: &[GlbMesh<'_>]) -> Result<(), IoError> {
    let bytes = write_glb(meshes)?;
    write_atomic(path, &bytes).map_err(|source| IoError::Write { path: path.to_path_buf(), source })
}

fn validate_color(mesh: &GlbMesh<'_>) -> Result<(), IoError> {
    if mesh.color_rgba.iter().all(|c| c.is_finite() && (0.0..=1.0).contains(c)) {
        Ok(())
    } else {
        Err(IoError::Gltf(format!("mesh {:?}: colour {:?} is not RGBA in [0, 1]", mesh.name, mesh.color_rgba)))
    }
}

fn material(mesh: &GlbMesh<'_>) -> json::Material {
    let opaque = mesh.color_rgba[3] >= 1.0;
    json::Material {
        name: Some(mesh.name.clone()),
        alpha_mode: Valid(if opaque { json::material::AlphaMode::Opaque } else { json::material::AlphaMode::Blend }),
        double_sided: true,
        pbr_metallic_roughness: json::material::PbrMetallicRoughness {
            base_color_factor: json::material::PbrBaseColorFactor(mesh.color_rgba),
            metallic_factor: json::material::StrengthFactor(0.0),
            roughness_factor: json::material::StrengthFactor(0.9),
            ..Default::default()
        },
        ..Default::default()
    }
}

fn bounds(points: &[[f32; 3]]) -> ([f32; 3], [f32; 3]) {
    points.iter().fold(([f32::INFINITY; 3], [f32::NEG_INFINITY; 3]), |(lo, hi), p| {
        (std::array::from_fn(|k| lo[k].min(p[k])), std::array::from_fn(|k| hi[k].max(p[k])))
    })
}

fn bytes_of_vec3(v: &[[f32; 3]]) -> Vec<u8> {
    v.iter().flatten().flat_map(|c| c.to_le_bytes()).collect()
}

/// Appends `bytes` (a multiple of 4 long, so every view stays 4-byte aligned) as a new view.
fn push_view(
    root: &mut json::Root,
    buffer: json::Index<json::Buffer>,
    bin: &mut Vec<u8>,
    bytes: Vec<u8>,
    target: json::buffer::Target,
) -> json::Index<json::buffer::View> {
    let offset = bin.len();
    bin.extend_from_slice(&bytes);
    root.push(json::buffer::View {
        buffer,
        byte_length: USize64::from(bytes.len()),
        byte_offset: Some(USize64::from(offset)),
        byte_stride: None,
        name: None,
        target: Some(Valid(target)),
        extensions: None,
        extras: Default::default(),
    })
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix4, Point3, Vector4};

    use super::*;

    fn tetrahedron(offset: [f64; 3], scale: f64) -> TriMesh {
        let p = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
            .map(|q| Point3::new(offset[0] + scale * q[0], offset[1] + scale * q[1], offset[2] + scale * q[2]));
        TriMesh::new(p.to_vec(), vec![[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]]).unwrap()
    }

    #[test]
    fn round_trip_through_the_gltf_reader() {
        let a = tetrahedron([0.1, -0.2, 0.9], 0.123_456_789);
        let b = tetrahedron([-0.3, 0.05, 1.4], 0.2);
        let empty = TriMesh::new(vec![], vec![]).unwrap();
        let meshes = [
            GlbMesh { name: "mug".into(), mesh_in_camera: &a, color_rgba: [0.9, 0.2, 0.1, 1.0] },
            GlbMesh { name: "nothing".into(), mesh_in_camera: &empty, color_rgba: [0.0, 0.0, 0.0, 1.0] },
            GlbMesh { name: "bowl".into(), mesh_in_camera: &b, color_rgba: [0.1, 0.5, 0.9, 0.5] },
        ];
        let bytes = write_glb(&meshes).unwrap();
        let parsed = gltf::Gltf::from_slice(&bytes).unwrap();
        let (document, buffers, _) = gltf::import_slice(&bytes).unwrap();
        assert_eq!(parsed.document.meshes().count(), 2);

        let scene = document.default_scene().unwrap();
        let roots: Vec<_> = scene.nodes().collect();
        assert_eq!(roots.len(), 1);
        let (translation, rotation, scale) = roots[0].transform().decomposed();
        assert_eq!((translation, rotation, scale), ([0.0; 3], GLTF_FROM_CAMERA, [1.0; 3]));
        let to_world = Matrix4::from_column_slice(&roots[0].transform().matrix().concat());

        let children: Vec<_> = roots[0].children().collect();
        assert_eq!(children.iter().map(|n| n.name().unwrap()).collect::<Vec<_>>(), ["mug", "nothing", "bowl"]);
        assert!(children[1].mesh().is_none());
        for (node, source) in [(&children[0], &meshes[0]), (&children[2], &meshes[2])] {
            let mesh = node.mesh().unwrap();
            let primitive = mesh.primitives().next().unwrap();
            let reader = primitive.reader(|buffer| Some(&buffers[buffer.index()]));
            let positions: Vec<[f32; 3]> = reader.read_positions().unwrap().collect();
            let expected: Vec<[f32; 3]> =
                source.mesh_in_camera.positions().iter().map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
            assert_eq!(positions, expected);
            let indices: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
            assert_eq!(indices, source.mesh_in_camera.triangles().iter().flatten().copied().collect::<Vec<_>>());
            let normals: Vec<[f32; 3]> = reader.read_normals().unwrap().collect();
            for (n, e) in normals.iter().zip(source.mesh_in_camera.vertex_normals()) {
                assert!((0..3).all(|k| (f64::from(n[k]) - e[k]).abs() < 1e-6));
            }
            // POSITION min/max as the spec requires.
            let bb = primitive.bounding_box();
            for k in 0..3 {
                assert_eq!(bb.min[k], expected.iter().map(|p| p[k]).fold(f32::INFINITY, f32::min));
                assert_eq!(bb.max[k], expected.iter().map(|p| p[k]).fold(f32::NEG_INFINITY, f32::max));
            }
            let pbr = primitive.material().pbr_metallic_roughness();
            assert_eq!(pbr.base_color_factor(), source.color_rgba);
            // Camera (x, y, z) is shown at glTF (x, −y, −z): in front of a glTF camera, y up.
            let p = positions[1];
            let world = to_world * Vector4::new(p[0], p[1], p[2], 1.0);
            assert!((world.x - p[0]).abs() < 1e-6 && (world.y + p[1]).abs() < 1e-6 && (world.z + p[2]).abs() < 1e-6);
        }
        assert_eq!(children[2].mesh().unwrap().primitives().next().unwrap().material().alpha_mode(), gltf::material::AlphaMode::Blend);
    }

    #[test]
    fn empty_scene_and_bad_colours() {
        let bytes = write_glb(&[]).unwrap();
        let (document, _, _) = gltf::import_slice(&bytes).unwrap();
        assert_eq!(document.nodes().count(), 1);
        let a = tetrahedron([0.0, 0.0, 1.0], 0.1);
        for color in [[1.5, 0.0, 0.0, 1.0], [f32::NAN, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, -0.1]] {
            let mesh = GlbMesh { name: "x".into(), mesh_in_camera: &a, color_rgba: color };
            assert!(matches!(write_glb(&[mesh]), Err(IoError::Gltf(_))));
        }
    }

    #[test]
    fn save_writes_the_same_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("scene.glb");
        let a = tetrahedron([0.0, 0.0, 1.0], 0.1);
        let meshes = [GlbMesh { name: "can".into(), mesh_in_camera: &a, color_rgba: [0.5; 4] }];
        save_glb(&path, &meshes).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), write_glb(&meshes).unwrap());
    }
}
