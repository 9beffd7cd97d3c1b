//! The refinement network: Mesh R-CNN's graph-conv refinement of the cubified mesh `M_norm`,
//! with image features sampled at the vertices' projections into the crop (vert-align).
//!
//! # Contract `refine/1`
//!
//! | | name | dtype | shape | meaning |
//! |---|---|---|---|---|
//! | in | `crop` | f32 | `[1, 4, P, P]` | the crop of [`crate::pipeline::crop`]: normalised RGB + mask |
//! | in | `verts` | f32 | `[V, 3]` | the cubified mesh's vertices, normalised view frame ([`crate::pipeline::targets`]) |
//! | in | `nbr` | i64 | `[V, K]` | neighbour list padded with `V` ([`crate::pipeline::refine::neighbour_list`]) |
//! | in | `proj` | f32 | `[1, 5]` | [`crate::pipeline::refine::CropProjection::to_array`] |
//! | out | `verts_refined` | f32 | `[V, 3]` | the refined vertices, same frame; the triangles are unchanged |
//!
//! One mesh per run (meshes differ in size). Metadata: `msos.crop_size` = P, `msos.voxel_size`
//! (the grid the coarse meshes come from; must equal the MSOS model's), `msos.crop_margin`,
//! `msos.rgb_mean`, `msos.rgb_std`, `msos.refine_stages`.

use std::path::Path;

use ndarray::{Array2, Array4};
use ort::value::TensorElementType;

use super::{check_preprocessing, Dim, ModelContract, ModelInput, OnnxModel, TensorSpec};
use crate::geometry::TriMesh;
use crate::pipeline::PipelineError;
use crate::pipeline::refine::{mesh_edges, neighbour_list, CropProjection};
use crate::pipeline::runtime::Runtime;

pub const CONTRACT: ModelContract = ModelContract {
    id: "refine/1",
    inputs: &[
        TensorSpec {
            name: "crop",
            element_type: TensorElementType::Float32,
            shape: &[Dim::Fixed(1), Dim::Fixed(4), Dim::Metadata("msos.crop_size"), Dim::Metadata("msos.crop_size")],
        },
        TensorSpec { name: "verts", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("vertices"), Dim::Fixed(3)] },
        TensorSpec { name: "nbr", element_type: TensorElementType::Int64, shape: &[Dim::Dynamic("vertices"), Dim::Dynamic("degree")] },
        TensorSpec { name: "proj", element_type: TensorElementType::Float32, shape: &[Dim::Fixed(1), Dim::Fixed(5)] },
    ],
    outputs: &[TensorSpec { name: "verts_refined", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("vertices"), Dim::Fixed(3)] }],
    required_metadata: &["msos.crop_size", "msos.voxel_size", "msos.crop_margin", "msos.rgb_mean", "msos.rgb_std", "msos.refine_stages"],
};

/// The loaded refinement model.
#[derive(Debug)]
pub struct RefineModel {
    model: OnnxModel,
    crop_size: usize,
    voxel_size: usize,
    stages: usize,
}

impl RefineModel {
    pub fn load(runtime: &Runtime, path: &Path) -> Result<Self, PipelineError> {
        // One session per rayon thread: `predict_image` refines the objects of an image in
        // parallel, and a run of this small graph keeps about one core busy, so with a single
        // session the runs queue on its lock (two sessions: ~20 ms less per 6-object image on
        // 2 cores; the sessions give the same outputs).
        let model = OnnxModel::load_sessions(runtime, path, &CONTRACT, rayon::current_num_threads())?;
        check_preprocessing(&model)?;
        let crop_size = super::metadata_usize(&model, "msos.crop_size")?;
        let voxel_size = super::metadata_usize(&model, "msos.voxel_size")?;
        let stages = super::metadata_usize(&model, "msos.refine_stages")?;
        Ok(Self { model, crop_size, voxel_size, stages })
    }

    pub fn path(&self) -> &Path {
        self.model.path()
    }

    pub fn crop_size(&self) -> usize {
        self.crop_size
    }

    /// Side of the voxel grid the model was trained to refine the cubified meshes of.
    pub fn voxel_size(&self) -> usize {
        self.voxel_size
    }

    /// Refinement stages in the graph (each moves a vertex by at most 0.05 per coordinate).
    pub fn stages(&self) -> usize {
        self.stages
    }

    /// The refined mesh (same triangles, moved vertices) of a cubified mesh in the normalised
    /// view frame, for its `[4, P, P]` crop and crop projection. Fails on a wrong-sized crop, an
    /// empty mesh, or non-finite network output (refused by [`OnnxModel::run`]).
    pub fn refine(&self, crop: &[f32], mesh_in_view: &TriMesh, projection: &CropProjection) -> Result<TriMesh, PipelineError> {
        let invalid = |problem: String| PipelineError::InvalidInput { model: "refine".to_owned(), problem };
        let p = self.crop_size;
        let crop = Array4::from_shape_vec((1, 4, p, p), crop.to_vec()).map_err(|_| invalid(format!("a crop of {} values is not 4x{p}x{p}", crop.len())))?;
        let v = mesh_in_view.positions().len();
        if v == 0 {
            return Err(invalid("the mesh has no vertices".to_owned()));
        }
        let verts: Vec<f32> = mesh_in_view.positions().iter().flat_map(|q| [q.x as f32, q.y as f32, q.z as f32]).collect();
        let nbr = neighbour_list(v, &mesh_edges(mesh_in_view));
        let inputs = vec![
            ModelInput::F32(crop.into_dyn()),
            ModelInput::F32(Array2::from_shape_vec((v, 3), verts).map_err(|err| invalid(err.to_string()))?.into_dyn()),
            ModelInput::I64(Array2::from_shape_vec((v, nbr.max_degree), nbr.indices).map_err(|err| invalid(err.to_string()))?.into_dyn()),
            ModelInput::F32(Array2::from_shape_vec((1, 5), projection.to_array().to_vec()).map_err(|err| invalid(err.to_string()))?.into_dyn()),
        ];
        let output = self.model.run(inputs)?.remove(0);
        let output = output.as_standard_layout();
        let broken = |problem: String| PipelineError::Contract { path: self.model.path().to_path_buf(), problem };
        let flat = output.as_slice().filter(|f| f.len() == 3 * v).ok_or_else(|| broken(format!("verts_refined has shape {:?} for {v} vertices", output.shape())))?;
        let positions = flat.chunks_exact(3).map(|c| nalgebra::Point3::new(f64::from(c[0]), f64::from(c[1]), f64::from(c[2]))).collect();
        TriMesh::new(positions, mesh_in_view.triangles().to_vec()).map_err(|err| PipelineError::Predict(format!("refined mesh: {err}")))
    }
}
