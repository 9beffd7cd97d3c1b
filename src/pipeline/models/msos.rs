//! The MSOS network: voxel occupancy of the object in the normalised view frame, and the NOCE
//! depth and radius (see [`crate::pipeline::targets`]).
//!
//! # Contract `msos/3`
//!
//! As `msos/2`, with the voxel grid in the **ray frame** ([`VoxelFrame::Ray`]): the view frame
//! turned to face the ray through the crop window's centre. The wrapper's callers turn its
//! cubified mesh into camera axes ([`MsosModel::voxel_frame`]).
//!
//! # Contract `msos/2`
//!
//! | | name | dtype | shape | meaning |
//! |---|---|---|---|---|
//! | in | `crop` | f32 | `[batch, 4, P, P]` | the crop of [`crate::pipeline::crop`]: normalised RGB + mask |
//! | out | `voxel_logits` | f32 | `[batch, V, V, V]` | occupancy logits, grid over `[-0.5, 0.5]³` of the normalised view frame, index `[z][y][x]` |
//! | out | `z_noce` | f32 | `[batch]` | `Z · τ / f` (`Z` metres) |
//! | out | `r_crop` | f32 | `[batch]` | `R · f / (Z · H_o)`: the bounding sphere's projected radius over the crop window's side `H_o` (pixels) |
//!
//! # Contract `msos/1` (still read)
//!
//! As `msos/2`, with `r_norm` (`R / Z`) in place of `r_crop`. A crop does not show `r_norm` (the
//! same crop comes from a near object under a short lens and a far one under a long lens); it
//! shows `r_crop`, which the wrapper turns into `r_norm` with the crop's window and focal length.
//!
//! Metadata of both: `msos.crop_size` = P, `msos.voxel_size` = V, `msos.crop_margin`,
//! `msos.rgb_mean`, `msos.rgb_std` (must equal the constants of [`crate::pipeline::crop`], so the
//! export was trained on exactly the crops this binary cuts).

use std::path::Path;

use ort::value::TensorElementType;

use super::{check_preprocessing, CropInput, Dim, ModelContract, OnnxModel, TensorSpec};
use crate::pipeline::PipelineError;
use crate::pipeline::runtime::Runtime;
use crate::pipeline::targets::{r_norm_from_r_crop, VoxelFrame};

const CROP: TensorSpec = TensorSpec {
    name: "crop",
    element_type: TensorElementType::Float32,
    shape: &[Dim::Dynamic("batch"), Dim::Fixed(4), Dim::Metadata("msos.crop_size"), Dim::Metadata("msos.crop_size")],
};
const VOXEL_LOGITS: TensorSpec = TensorSpec {
    name: "voxel_logits",
    element_type: TensorElementType::Float32,
    shape: &[Dim::Dynamic("batch"), Dim::Metadata("msos.voxel_size"), Dim::Metadata("msos.voxel_size"), Dim::Metadata("msos.voxel_size")],
};
const Z_NOCE: TensorSpec = TensorSpec { name: "z_noce", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("batch")] };
const METADATA: &[&str] = &["msos.crop_size", "msos.voxel_size", "msos.crop_margin", "msos.rgb_mean", "msos.rgb_std"];

const R_CROP: TensorSpec = TensorSpec { name: "r_crop", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("batch")] };

/// `msos/3`: as `msos/2`, voxels in the ray frame.
pub const CONTRACT_V3: ModelContract = ModelContract { id: "msos/3", inputs: &[CROP], outputs: &[VOXEL_LOGITS, Z_NOCE, R_CROP], required_metadata: METADATA };

/// `msos/2`: voxels (camera axes), depth and the crop-relative radius.
pub const CONTRACT: ModelContract = ModelContract { id: "msos/2", inputs: &[CROP], outputs: &[VOXEL_LOGITS, Z_NOCE, R_CROP], required_metadata: METADATA };

/// `msos/1`: voxels, depth and `r_norm`.
pub const CONTRACT_V1: ModelContract = ModelContract {
    id: "msos/1",
    inputs: &[CROP],
    outputs: &[VOXEL_LOGITS, Z_NOCE, TensorSpec { name: "r_norm", element_type: TensorElementType::Float32, shape: &[Dim::Dynamic("batch")] }],
    required_metadata: METADATA,
};

/// What the MSOS network says about one crop.
#[derive(Debug, Clone, PartialEq)]
pub struct MsosOutput {
    /// `V³` logits, index `(z·V + y)·V + x`.
    pub voxel_logits: Vec<f32>,
    pub z_noce: f64,
    /// `R / Z` (a `msos/2` model's `r_crop` converted with the crop's window and focal length).
    pub r_norm: f64,
}

/// The crop mirrored left to right (`[C, P, P]` flattened, each row reversed).
pub fn mirror_crop(input: &[f32], crop_size: usize) -> Vec<f32> {
    input.chunks_exact(crop_size).flat_map(|row| row.iter().rev().copied()).collect()
}

/// Mirror test-time augmentation: the MSOS outputs of each crop averaged with those of its mirror
/// image, in one run of `run` over the crops and their mirrors (a batch of twice as many).
///
/// The mirrored crop is the crop of the scene mirrored in the camera's `x` (the network does not
/// see where the window is), so its voxels are the object's with `x` negated, and its `Z` and
/// `R` are the object's: the voxel logits are averaged with the mirror's reversed along `x`, and
/// `z_noce` and `r_norm` are geometric means (the network regresses their logarithms).
/// `voxel_size` is `V` of the `V³` grid; `crop_size` the side `P` of the `[4, P, P]` crops.
pub fn mirror_averaged(
    crops: &[CropInput<'_>],
    crop_size: usize,
    voxel_size: usize,
    run: impl FnOnce(&[CropInput<'_>]) -> Result<Vec<MsosOutput>, PipelineError>,
) -> Result<Vec<MsosOutput>, PipelineError> {
    let mirrored: Vec<Vec<f32>> = crops.iter().map(|c| mirror_crop(c.input, crop_size)).collect();
    let both: Vec<CropInput<'_>> =
        crops.iter().copied().chain(crops.iter().zip(&mirrored).map(|(c, m)| CropInput { input: m, ..*c })).collect();
    let outputs = run(&both)?;
    let n = crops.len();
    if outputs.len() != 2 * n {
        return Err(PipelineError::Predict(format!("the MSOS network returned {} outputs for {} crops", outputs.len(), 2 * n)));
    }
    let (plain, mirror) = outputs.split_at(n);
    let v = voxel_size;
    plain
        .iter()
        .zip(mirror)
        .map(|(a, b)| {
            if let Some(bad) = [a, b].into_iter().find(|o| o.voxel_logits.len() != v.pow(3)) {
                return Err(PipelineError::Predict(format!("the MSOS network returned {} voxel logits, a {v}³ grid has {}", bad.voxel_logits.len(), v.pow(3))));
            }
            let back = mirror_crop(&b.voxel_logits, v);
            Ok(MsosOutput {
                voxel_logits: a.voxel_logits.iter().zip(&back).map(|(x, y)| (x + y) / 2.0).collect(),
                z_noce: (a.z_noce * b.z_noce).sqrt(),
                r_norm: (a.r_norm * b.r_norm).sqrt(),
            })
        })
        .collect()
}

/// The loaded MSOS model.
#[derive(Debug)]
pub struct MsosModel {
    model: OnnxModel,
    crop_size: usize,
    voxel_size: usize,
}

impl MsosModel {
    /// Loads a `msos/3`, `msos/2` or `msos/1` model (by its `msos.contract`); any other version is
    /// refused with the versions this msos reads.
    pub fn load(runtime: &Runtime, path: &Path) -> Result<Self, PipelineError> {
        let model = OnnxModel::load_one_of(runtime, path, &[&CONTRACT_V3, &CONTRACT, &CONTRACT_V1])?;
        check_preprocessing(&model)?;
        let crop_size = super::metadata_usize(&model, "msos.crop_size")?;
        let voxel_size = super::metadata_usize(&model, "msos.voxel_size")?;
        Ok(Self { model, crop_size, voxel_size })
    }

    /// Side `P` of the crops the model takes.
    pub fn crop_size(&self) -> usize {
        self.crop_size
    }

    /// Side `V` of the voxel grid it predicts.
    pub fn voxel_size(&self) -> usize {
        self.voxel_size
    }

    /// Whether the model predicts `r_crop` (`msos/3`, `msos/2`) rather than `r_norm` (`msos/1`).
    fn predicts_r_crop(&self) -> bool {
        self.model.contract_id() != CONTRACT_V1.id
    }

    /// The axes of the voxels it predicts: the ray frame for `msos/3`, camera axes before.
    pub fn voxel_frame(&self) -> VoxelFrame {
        if self.model.contract_id() == CONTRACT_V3.id { VoxelFrame::Ray } else { VoxelFrame::Camera }
    }

    /// The contract it was checked against (`msos/3`, `msos/2` or `msos/1`).
    pub fn contract_id(&self) -> &'static str {
        self.model.contract_id()
    }

    /// Runs a batch of crops.
    pub fn predict(&self, crops: &[CropInput<'_>]) -> Result<Vec<MsosOutput>, PipelineError> {
        let inputs: Vec<&[f32]> = crops.iter().map(|c| c.input).collect();
        let input = super::stack_crops(&inputs, self.crop_size, "msos")?;
        let outputs = self.model.run_f32(vec![input.into_dyn()])?;
        let broken = |problem: String| PipelineError::Contract { path: self.model.path().to_path_buf(), problem };
        let [voxels, z, r] = <[ndarray::ArrayD<f32>; 3]>::try_from(outputs).map_err(|_| broken("expected 3 outputs".to_owned()))?;
        let n = crops.len();
        let v3 = self.voxel_size.pow(3);
        let voxels = voxels.as_standard_layout();
        let voxels = voxels
            .as_slice()
            .filter(|f| f.len() == n * v3)
            .ok_or_else(|| broken(format!("voxel_logits has shape {:?} for a batch of {n}", voxels.shape())))?;
        let radius = if self.predicts_r_crop() { "r_crop" } else { "r_norm" };
        if z.len() != n || r.len() != n {
            return Err(broken(format!("z_noce / {radius} have {} / {} values for a batch of {n}", z.len(), r.len())));
        }
        Ok(crops
            .iter()
            .enumerate()
            .map(|(i, crop)| {
                let r = f64::from(r[[i]]);
                MsosOutput {
                    voxel_logits: voxels[i * v3..(i + 1) * v3].to_vec(),
                    z_noce: f64::from(z[[i]]),
                    r_norm: if self.predicts_r_crop() { r_norm_from_r_crop(r, crop.focal_px, crop.window_side_px) } else { r },
                }
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dataset::Category;

    const P: usize = 4;
    const V: usize = 4;

    /// A fake network: voxel `(z, y, x)` is the crop's channel-0 pixel `(y, x)` plus `w·x`,
    /// `z_noce` and `r_norm` grow with the crop's left half. `w = 0` makes it mirror-equivariant.
    fn fake(crops: &[CropInput<'_>], w: f32) -> Vec<MsosOutput> {
        crops
            .iter()
            .map(|c| {
                let voxel_logits = (0..V.pow(3)).map(|i| c.input[i % (V * V)] + w * (i % V) as f32).collect();
                let left: f32 = (0..P * P).filter(|i| i % P < P / 2).map(|i| c.input[i]).sum();
                MsosOutput { voxel_logits, z_noce: f64::from(2.0 + left), r_norm: f64::from(1.0 + left) }
            })
            .collect()
    }

    fn crop(seed: u32) -> Vec<f32> {
        (0..4 * P * P).map(|i| ((i as u32 * 7 + seed * 13) % 11) as f32 / 11.0).collect()
    }

    #[test]
    fn mirroring_reverses_rows_and_twice_is_the_identity() {
        let c = crop(1);
        let m = mirror_crop(&c, P);
        for ch in 0..4 {
            for row in 0..P {
                for col in 0..P {
                    assert_eq!(m[(ch * P + row) * P + col], c[(ch * P + row) * P + P - 1 - col]);
                }
            }
        }
        assert_eq!(mirror_crop(&m, P), c);
    }

    #[test]
    fn averaging_is_the_mean_with_the_mirrored_answer_in_one_run() {
        let (a, b) = (crop(1), crop(2));
        let inputs = [a.as_slice(), b.as_slice()].map(|input| CropInput { input, category: Category::Mug, focal_px: 500.0, window_side_px: 80.0 });
        let mut batches = Vec::new();
        let got = mirror_averaged(&inputs, P, V, |c| {
            batches.push(c.len());
            Ok(fake(c, 0.5))
        })
        .unwrap();
        assert_eq!(batches, vec![4]);
        for (input, out) in inputs.iter().zip(&got) {
            let plain = &fake(std::slice::from_ref(input), 0.5)[0];
            let m = mirror_crop(input.input, P);
            let mirrored = &fake(&[CropInput { input: &m, ..*input }], 0.5)[0];
            let back = mirror_crop(&mirrored.voxel_logits, V);
            for ((got, a), b) in out.voxel_logits.iter().zip(&plain.voxel_logits).zip(&back) {
                assert!((got - (a + b) / 2.0).abs() < 1e-6);
            }
            assert_eq!(out.voxel_logits.len(), V.pow(3));
            assert!((out.z_noce - (plain.z_noce * mirrored.z_noce).sqrt()).abs() < 1e-12);
            assert!((out.r_norm - (plain.r_norm * mirrored.r_norm).sqrt()).abs() < 1e-12);
        }
        // For a network whose voxels are mirror-equivariant, the voxels are its plain answer.
        let equivariant = mirror_averaged(&inputs, P, V, |c| Ok(fake(c, 0.0))).unwrap();
        assert_eq!(equivariant[0].voxel_logits, fake(&inputs[..1], 0.0)[0].voxel_logits);
        // A network that answers for fewer crops than it was given is an error, not a guess.
        assert!(mirror_averaged(&inputs, P, V, |c| Ok(fake(&c[..3], 0.0))).is_err());
        // So is a wrong-sized grid for a mirror crop, and the error gives that grid's size.
        let short_mirror = mirror_averaged(&inputs, P, V, |c| {
            let mut out = fake(c, 0.0);
            out[3].voxel_logits.truncate(5);
            Ok(out)
        });
        let message = short_mirror.unwrap_err().to_string();
        assert!(message.contains("returned 5 voxel logits"), "{message}");
    }
}
