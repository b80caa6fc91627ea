//! glTF 2.0 binary (.glb) writer, built from `gltf-json` types.
//!
//! Layout: one node per joint (rest translation = offset, no rest rotation), a skin over them with
//! inverse bind matrices of the rest pose, one animation with LINEAR samplers (rotation for every
//! joint, translation for the root and for joints with animated offsets; time `i / fps` s), and a
//! skinned proxy mesh on a node of its own at the scene root. Quaternions are normalised in f64,
//! kept on one hemisphere frame to frame, then stored as f32.

use std::borrow::Cow;
use std::collections::BTreeMap;

use glam::DQuat;
use gltf::json;
use json::validation::{Checked::Valid, USize64};

use crate::error::{Error, Result};
use crate::io::mesh::ProxyMesh;
use crate::io::ExportOptions;
use crate::motion::fk::rest_world;
use crate::motion::skeleton::JointId;
use crate::motion::{Clip, Skeleton};

/// Accumulates the BIN chunk and the accessors that view it, one buffer view per accessor.
struct Bin {
    bytes: Vec<u8>,
    root: json::Root,
    buffer: json::Index<json::Buffer>,
}

impl Bin {
    fn push_accessor(
        &mut self,
        data: &[u8],
        count: usize,
        component: json::accessor::ComponentType,
        type_: json::accessor::Type,
        target: Option<json::buffer::Target>,
        bounds: Option<(json::Value, json::Value)>,
    ) -> json::Index<json::Accessor> {
        while self.bytes.len() % 4 != 0 {
            self.bytes.push(0);
        }
        let view = self.root.push(json::buffer::View {
            buffer: self.buffer,
            byte_length: USize64::from(data.len()),
            byte_offset: Some(USize64::from(self.bytes.len())),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: Default::default(),
        });
        self.bytes.extend_from_slice(data);
        let (min, max) = bounds.unzip();
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64::from(count),
            component_type: Valid(json::accessor::GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(type_),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }

    fn push_f32(
        &mut self,
        values: &[f32],
        type_: json::accessor::Type,
        target: Option<json::buffer::Target>,
        bounds: Option<(json::Value, json::Value)>,
    ) -> json::Index<json::Accessor> {
        let width = type_.multiplicity();
        let bytes: Vec<u8> = values.iter().flat_map(|v| v.to_le_bytes()).collect();
        let count = values.len() / width;
        let f32_type = json::accessor::ComponentType::F32;
        self.push_accessor(&bytes, count, f32_type, type_, target, bounds)
    }
}

/// Per-component min and max of `values` seen as `width`-vectors, as JSON arrays.
fn bounds(values: &[f32], width: usize) -> (json::Value, json::Value) {
    let mut min = vec![f32::INFINITY; width];
    let mut max = vec![f32::NEG_INFINITY; width];
    for chunk in values.chunks(width) {
        for (i, v) in chunk.iter().enumerate() {
            min[i] = min[i].min(*v);
            max[i] = max[i].max(*v);
        }
    }
    (json::Value::from(min), json::Value::from(max))
}

/// The GLB bytes of `clip` on `skeleton`.
pub fn write(skeleton: &Skeleton, clip: &Clip, options: &ExportOptions) -> Result<Vec<u8>> {
    use json::accessor::Type;
    let mut root = json::Root {
        asset: json::Asset {
            generator: Some(format!("omg {}", env!("CARGO_PKG_VERSION"))),
            version: "2.0".into(),
            ..Default::default()
        },
        ..Default::default()
    };
    let buffer = root.push(json::Buffer {
        byte_length: USize64(0),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let mut bin = Bin {
        bytes: Vec::new(),
        root,
        buffer,
    };

    // Joint nodes: node index = joint index.
    for (j, joint) in skeleton.joints().iter().enumerate() {
        let children: Vec<json::Index<json::Node>> = skeleton
            .children(JointId(j))
            .iter()
            .map(|c| json::Index::new(c.0 as u32))
            .collect();
        bin.root.push(json::Node {
            name: Some(joint.name.clone()),
            translation: Some(joint.offset.as_vec3().to_array()),
            children: (!children.is_empty()).then_some(children),
            ..Default::default()
        });
    }
    let joints: Vec<json::Index<json::Node>> = (0..skeleton.len())
        .map(|j| json::Index::new(j as u32))
        .collect();

    // Inverse bind matrices of the rest pose.
    let ibm: Vec<f32> = rest_world(skeleton)
        .iter()
        .flat_map(|t| t.to_matrix().inverse().as_mat4().to_cols_array())
        .collect();
    let ibm = bin.push_f32(&ibm, Type::Mat4, None, None);
    let skin = bin.root.push(json::Skin {
        inverse_bind_matrices: Some(ibm),
        joints,
        name: Some(format!("{}_skin", options.name)),
        skeleton: Some(json::Index::new(0)),
        extensions: None,
        extras: Default::default(),
    });

    animation(&mut bin, skeleton, clip, options);

    let mut scene_nodes = vec![json::Index::new(0)];
    if options.mesh {
        let mesh = mesh(&mut bin, skeleton);
        scene_nodes.push(bin.root.push(json::Node {
            name: Some(format!("{}_proxy", options.name)),
            mesh: Some(mesh),
            skin: Some(skin),
            ..Default::default()
        }));
    }
    let scene = bin.root.push(json::Scene {
        name: Some(options.name.clone()),
        nodes: scene_nodes,
        extensions: None,
        extras: Default::default(),
    });
    bin.root.scene = Some(scene);

    while bin.bytes.len() % 4 != 0 {
        bin.bytes.push(0);
    }
    bin.root.buffers[0].byte_length = USize64::from(bin.bytes.len());
    let json_bytes = json::serialize::to_vec(&bin.root)
        .map_err(|e| Error::Argument(format!("cannot serialise glTF: {e}")))?;
    container(json_bytes, bin.bytes)
}

/// A GLB container of the glTF JSON `json` and the binary chunk `bin` (both padded to 4 bytes,
/// the header's length filled in).
pub fn container(json: Vec<u8>, bin: Vec<u8>) -> Result<Vec<u8>> {
    let glb = gltf::binary::Glb {
        header: gltf::binary::Header {
            magic: *b"glTF",
            version: 2,
            length: 0, // computed by to_vec
        },
        json: Cow::Owned(json),
        bin: Some(Cow::Owned(bin)),
    };
    glb.to_vec()
        .map_err(|e| Error::Argument(format!("cannot write glb: {e:?}")))
}

fn animation(bin: &mut Bin, skeleton: &Skeleton, clip: &Clip, options: &ExportOptions) {
    use json::accessor::Type;
    use json::animation::{Channel, Interpolation, Property, Sampler, Target};
    let frames = clip.frames();
    let times: Vec<f32> = (0..frames)
        .map(|i| (i as f64 / clip.fps()) as f32)
        .collect();
    let time_bounds = (
        json::Value::from(vec![times[0]]),
        json::Value::from(vec![times[frames - 1]]),
    );
    let input = bin.push_f32(&times, Type::Scalar, None, Some(time_bounds));
    let mut samplers = Vec::new();
    let mut channels = Vec::new();
    let mut add = |bin: &mut Bin, node: usize, path: Property, values: Vec<f32>, ty: Type| {
        let output = bin.push_f32(&values, ty, None, None);
        channels.push(Channel {
            sampler: json::Index::new(samplers.len() as u32),
            target: Target {
                node: json::Index::new(node as u32),
                path: Valid(path),
                extensions: None,
                extras: Default::default(),
            },
            extensions: None,
            extras: Default::default(),
        });
        samplers.push(Sampler {
            input,
            interpolation: Valid(Interpolation::Linear),
            output,
            extensions: None,
            extras: Default::default(),
        });
    };
    for j in 0..skeleton.len() {
        let id = JointId(j);
        if clip.has_translation_track(id) {
            let values = (0..frames)
                .flat_map(|f| clip.local_translation(skeleton, f, id).as_vec3().to_array())
                .collect();
            add(bin, j, Property::Translation, values, Type::Vec3);
        }
        let mut previous = DQuat::IDENTITY;
        let mut values = Vec::with_capacity(frames * 4);
        for f in 0..frames {
            let mut q = clip.pose(f)[j].normalize();
            if q.dot(previous) < 0.0 {
                q = -q;
            }
            previous = q;
            values.extend(q.as_quat().normalize().to_array());
        }
        add(bin, j, Property::Rotation, values, Type::Vec4);
    }
    bin.root.push(json::Animation {
        name: Some(options.name.clone()),
        channels,
        samplers,
        extensions: None,
        extras: Default::default(),
    });
}

fn mesh(bin: &mut Bin, skeleton: &Skeleton) -> json::Index<json::Mesh> {
    use json::accessor::{ComponentType, Type};
    use json::buffer::Target;
    use json::mesh::{Mode, Primitive, Semantic};
    let proxy = ProxyMesh::of(skeleton);
    let n = proxy.positions.len();
    let flat = |v: &[[f32; 3]]| v.iter().flatten().copied().collect::<Vec<f32>>();
    let positions = flat(&proxy.positions);
    let pos_bounds = bounds(&positions, 3);
    let array = Some(Target::ArrayBuffer);
    let pos = bin.push_f32(&positions, Type::Vec3, array, Some(pos_bounds));
    let normals = bin.push_f32(&flat(&proxy.normals), Type::Vec3, array, None);
    let joint_bytes: Vec<u8> = proxy
        .joints
        .iter()
        .flat_map(|&j| [j, 0, 0, 0])
        .flat_map(u16::to_le_bytes)
        .collect();
    let joints = bin.push_accessor(&joint_bytes, n, ComponentType::U16, Type::Vec4, array, None);
    let weights: Vec<f32> = (0..n).flat_map(|_| [1.0, 0.0, 0.0, 0.0]).collect();
    let weights = bin.push_f32(&weights, Type::Vec4, array, None);
    let tris = proxy.triangles();
    let index_bytes: Vec<u8> = tris.iter().flat_map(|i| i.to_le_bytes()).collect();
    let elements = Some(Target::ElementArrayBuffer);
    let indices = bin.push_accessor(
        &index_bytes,
        tris.len(),
        ComponentType::U32,
        Type::Scalar,
        elements,
        None,
    );
    let attributes = BTreeMap::from([
        (Valid(Semantic::Positions), pos),
        (Valid(Semantic::Normals), normals),
        (Valid(Semantic::Joints(0)), joints),
        (Valid(Semantic::Weights(0)), weights),
    ]);
    bin.root.push(json::Mesh {
        name: Some("proxy".into()),
        primitives: vec![Primitive {
            attributes,
            indices: Some(indices),
            material: None,
            mode: Valid(Mode::Triangles),
            targets: None,
            extensions: None,
            extras: Default::default(),
        }],
        weights: None,
        extensions: None,
        extras: Default::default(),
    })
}
