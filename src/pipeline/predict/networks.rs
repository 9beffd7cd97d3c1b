//! Which networks the pipeline runs ([`Networks`]: the shipped ONNX models, or exact answers in
//! tests), and the one place a command loads ONNX Runtime and its models ([`LoadedModels`]),
//! every contract checked and the models checked against each other.

use std::path::Path;

use super::PredictConfig;
use crate::geometry::TriMesh;
use crate::pipeline::models::detector::DetectorModel;
use crate::pipeline::models::msos::{MsosModel, MsosOutput};
use crate::pipeline::models::CropInput;
use crate::pipeline::models::nocs::NocsModel;
use crate::pipeline::models::refine::RefineModel;
use crate::pipeline::refine::CropProjection;
use crate::pipeline::runtime::{Runtime, RuntimeConfig};
use crate::pipeline::PipelineError;

/// The two per-crop networks, as the pipeline needs them. [`ShippedNetworks`] runs the ONNX
/// models; tests substitute exact answers. `Sync`: the per-object stages run in parallel and
/// call [`Networks::refine`] from several threads.
pub trait Networks: Sync {
    /// Side `P` of the crops the MSOS network takes.
    fn crop_size(&self) -> usize;
    /// Side of the crops [`Networks::nocs`] takes. Each network may take its own size: the
    /// pipeline cuts every crop from the same window (centre and side), so only the resampling
    /// differs.
    fn nocs_crop_size(&self) -> usize {
        self.crop_size()
    }
    /// Side of the crops [`Networks::refine`] takes (as [`Networks::nocs_crop_size`]).
    fn refine_crop_size(&self) -> usize {
        self.crop_size()
    }
    /// Side `V` of the MSOS voxel grid.
    fn voxel_size(&self) -> usize;
    /// MSOS outputs, one per crop.
    fn msos(&self, crops: &[CropInput<'_>]) -> Result<Vec<MsosOutput>, PipelineError>;
    /// NOCS colours `[3, P, P]` of each crop (of [`Networks::nocs_crop_size`]) for its category.
    fn nocs(&self, crops: &[CropInput<'_>]) -> Result<Vec<Vec<f32>>, PipelineError>;
    /// Whether [`Networks::refine`] can run (the pipeline refuses to run with
    /// [`PredictConfig::refine_mesh`] when it cannot, rather than skip the stage silently).
    fn has_refinement(&self) -> bool {
        false
    }
    /// The graph-conv refinement of a cubified mesh `M_norm` for its crop `[4, P, P]`
    /// ([`crate::pipeline::models::refine`]).
    fn refine(&self, crop: &[f32], mesh_in_view: &TriMesh, projection: &CropProjection) -> Result<TriMesh, PipelineError> {
        let _ = (crop, mesh_in_view, projection);
        Err(PipelineError::Predict("these networks have no refinement model".to_owned()))
    }
}

/// `msos.onnx`, `nocs.onnx` and (unless left out) `refine.onnx` of a models folder.
#[derive(Debug)]
pub struct ShippedNetworks {
    pub msos: MsosModel,
    pub nocs: NocsModel,
    pub refine: Option<RefineModel>,
}

impl ShippedNetworks {
    /// Loads `DIR/msos.onnx`, `DIR/nocs.onnx` and, with `with_refinement`, `DIR/refine.onnx`,
    /// and checks that the refinement refines the MSOS model's voxel grid. Their crop sizes may
    /// differ ([`Networks::nocs_crop_size`]). The MSOS model (most of the loading time: its
    /// graph is the largest) loads beside the other two; an error is the first in that order
    /// (msos, nocs, refine), as if they had loaded one after the other.
    pub fn load(runtime: &Runtime, dir: &Path, with_refinement: bool) -> Result<Self, PipelineError> {
        let (msos, rest) = rayon::join(
            || MsosModel::load(runtime, &dir.join("msos.onnx")),
            || -> Result<_, PipelineError> {
                let nocs = NocsModel::load(runtime, &dir.join("nocs.onnx"))?;
                let refine = if with_refinement { Some(RefineModel::load(runtime, &dir.join("refine.onnx"))?) } else { None };
                Ok((nocs, refine))
            },
        );
        let msos = msos?;
        let (nocs, refine) = rest?;
        if let Some(refine) = &refine
            && refine.voxel_size() != msos.voxel_size()
        {
            return Err(PipelineError::Contract {
                path: dir.join("refine.onnx"),
                problem: format!("refines {}³ cubified meshes but msos.onnx predicts {}³ voxels", refine.voxel_size(), msos.voxel_size()),
            });
        }
        Ok(Self { msos, nocs, refine })
    }
}

/// What a command needs loaded: ONNX Runtime (found by `runtime`) and, from the models folder
/// `dir`, the shipped networks, with `refine.onnx` when `refine`; and the detector `detector`
/// names ([`DetectorChoice`]).
#[derive(Debug, Clone, Copy)]
pub struct ModelsRequest<'a> {
    pub runtime: &'a RuntimeConfig,
    pub dir: &'a Path,
    pub refine: bool,
    pub detector: DetectorChoice<'a>,
}

/// Which detector a run loads.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DetectorChoice<'a> {
    /// None: the detections come from elsewhere.
    None,
    /// The models folder's `detector.onnx`.
    Folder,
    /// This file (e.g. `models/detector1/detector.onnx`), whichever models folder the networks
    /// come from.
    File(&'a Path),
}

impl<'a> DetectorChoice<'a> {
    /// `File(path)` when a file is given, else `Folder`; `None` when `wanted` is false.
    pub fn new(wanted: bool, file: Option<&'a Path>) -> Self {
        match (wanted, file) {
            (false, _) => Self::None,
            (true, Some(path)) => Self::File(path),
            (true, None) => Self::Folder,
        }
    }
}

/// ONNX Runtime and the models of a run, loaded once: the one place `msos predict`,
/// `msos batch` and `msos check-models` load them.
#[derive(Debug)]
pub struct LoadedModels {
    pub runtime: &'static Runtime,
    pub networks: ShippedNetworks,
    pub detector: Option<DetectorModel>,
}

impl LoadedModels {
    /// Loads the runtime, then the networks and, beside them, the detector if asked for;
    /// every contract is checked and errors name the file (the networks' first, as if loaded
    /// one after the other). Loading side by side took a whole `msos predict` process with the
    /// shipped detector from 292–301 to 256–275 ms on 2 cores (README, Speed).
    pub fn load(request: &ModelsRequest<'_>) -> Result<Self, PipelineError> {
        let runtime = Runtime::global(request.runtime)?;
        let (networks, detector) = rayon::join(
            || ShippedNetworks::load(runtime, request.dir, request.refine),
            || match request.detector {
                DetectorChoice::None => Ok(None),
                DetectorChoice::Folder => DetectorModel::load(runtime, &request.dir.join("detector.onnx")).map(Some),
                DetectorChoice::File(path) => DetectorModel::load(runtime, path).map(Some),
            },
        );
        let networks = networks?;
        let detector = detector?;
        Ok(Self { runtime, networks, detector })
    }

    /// The prediction settings for these networks ([`ShippedNetworks::predict_config`]).
    pub fn predict_config(&self, seed: u64) -> PredictConfig {
        self.networks.predict_config(seed)
    }
}

impl ShippedNetworks {
    /// The prediction settings for these networks: their crop size and voxel frame, the mesh
    /// refinement when `refine.onnx` was loaded, the RANSAC draws seeded by `seed`.
    pub fn predict_config(&self, seed: u64) -> PredictConfig {
        PredictConfig { refine_mesh: self.refine.is_some(), voxel_frame: self.msos.voxel_frame(), ..PredictConfig::new(self.msos.crop_size(), seed) }
    }
}

impl Networks for ShippedNetworks {
    fn crop_size(&self) -> usize {
        self.msos.crop_size()
    }
    fn nocs_crop_size(&self) -> usize {
        self.nocs.crop_size()
    }
    fn refine_crop_size(&self) -> usize {
        self.refine.as_ref().map_or(self.msos.crop_size(), RefineModel::crop_size)
    }
    fn voxel_size(&self) -> usize {
        self.msos.voxel_size()
    }
    fn msos(&self, crops: &[CropInput<'_>]) -> Result<Vec<MsosOutput>, PipelineError> {
        self.msos.predict(crops)
    }
    fn nocs(&self, crops: &[CropInput<'_>]) -> Result<Vec<Vec<f32>>, PipelineError> {
        self.nocs.predict(crops)
    }
    fn has_refinement(&self) -> bool {
        self.refine.is_some()
    }
    fn refine(&self, crop: &[f32], mesh_in_view: &TriMesh, projection: &CropProjection) -> Result<TriMesh, PipelineError> {
        match &self.refine {
            Some(refine) => refine.refine(crop, mesh_in_view, projection),
            None => Err(PipelineError::Predict("refine.onnx was not loaded".to_owned())),
        }
    }
}
