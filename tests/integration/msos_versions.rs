//! The three MSOS contracts through the wrapper, on the tiny models of `tests/data/onnx/` whose
//! outputs are known in closed form (`scripts/make_test_model.py`): a `msos/2` model's `r_crop`
//! becomes `r_norm` with the crop's window and focal length, and so does a `msos/3` model's,
//! whose voxels are in the ray frame; a `msos/1` model still works as before; any other version
//! is refused by name; and a models folder may hold networks of different crop sizes.

use msos::dataset::Category;
use msos::pipeline::models::msos::MsosModel;
use msos::pipeline::models::CropInput;
use msos::pipeline::predict::{Networks, ShippedNetworks};
use msos::pipeline::targets::VoxelFrame;

use super::common::{data_path, runtime, shipped_models_dir};

const P: usize = 16;

fn tiny(version: u32) -> std::path::PathBuf {
    data_path(&["onnx", &format!("tiny_msos_v{version}.onnx")])
}

/// Two crops whose values have means 0.5 and -1.0.
fn crops() -> [Vec<f32>; 2] {
    [vec![0.5; 4 * P * P], vec![-1.0; 4 * P * P]]
}

#[test]
fn a_msos_2_model_gives_r_norm_from_r_crop() {
    let model = MsosModel::load(runtime(), &tiny(2)).unwrap();
    assert_eq!((model.contract_id(), model.crop_size(), model.voxel_size()), ("msos/2", P, 4));
    let [a, b] = crops();
    let inputs = [
        CropInput { input: &a, category: Category::Bottle, focal_px: 600.0, window_side_px: 120.0 },
        CropInput { input: &b, category: Category::Mug, focal_px: 1500.0, window_side_px: 45.0 },
    ];
    let out = model.predict(&inputs).unwrap();
    for (o, (mean, input)) in out.iter().zip([(0.5f32, &inputs[0]), (-1.0, &inputs[1])]) {
        assert!(o.voxel_logits.len() == 64 && o.voxel_logits.iter().all(|&l| l == mean));
        assert!((o.z_noce - f64::from(0.002 + 0.001 * mean)).abs() < 1e-9);
        // r_norm = r_crop · H_o / f.
        let r_crop = f64::from(0.4f32 + 0.1 * mean);
        let want = r_crop * input.window_side_px / input.focal_px;
        assert!((o.r_norm - want).abs() < 1e-7 * want, "r_norm {} want {want}", o.r_norm);
    }
}

#[test]
fn a_msos_3_model_reads_as_msos_2_with_its_voxels_in_the_ray_frame() {
    let (v3, v2) = (MsosModel::load(runtime(), &tiny(3)).unwrap(), MsosModel::load(runtime(), &tiny(2)).unwrap());
    assert_eq!((v3.contract_id(), v3.voxel_frame()), ("msos/3", VoxelFrame::Ray));
    assert_eq!((v2.voxel_frame(), MsosModel::load(runtime(), &tiny(1)).unwrap().voxel_frame()), (VoxelFrame::Camera, VoxelFrame::Camera));
    let [a, b] = crops();
    let inputs = [
        CropInput { input: &a, category: Category::Bottle, focal_px: 600.0, window_side_px: 120.0 },
        CropInput { input: &b, category: Category::Mug, focal_px: 1500.0, window_side_px: 45.0 },
    ];
    assert_eq!(v3.predict(&inputs).unwrap(), v2.predict(&inputs).unwrap());
}

#[test]
fn a_msos_1_model_still_works_and_takes_r_norm_as_it_is() {
    let model = MsosModel::load(runtime(), &tiny(1)).unwrap();
    assert_eq!(model.contract_id(), "msos/1");
    let [a, _] = crops();
    let out = model.predict(&[CropInput { input: &a, category: Category::Can, focal_px: 600.0, window_side_px: 120.0 }]).unwrap();
    assert!((out[0].r_norm - f64::from(0.4f32 + 0.05)).abs() < 1e-7);
}

#[test]
fn another_msos_version_is_refused_naming_the_versions_this_msos_reads() {
    let err = MsosModel::load(runtime(), &tiny(0)).unwrap_err().to_string();
    for part in ["tiny_msos_v0.onnx", "msos/0", "msos/3 or msos/2 or msos/1"] {
        assert!(err.contains(part), "{err}");
    }
}

#[test]
fn a_models_folder_holds_networks_of_different_crop_sizes_and_needs_each() {
    // The tiny msos/2 model takes 16 px crops, the shipped NOCS model its own size.
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(tiny(2), dir.path().join("msos.onnx")).unwrap();
    let err = ShippedNetworks::load(runtime(), dir.path(), false).unwrap_err().to_string();
    assert!(err.contains("nocs.onnx"), "{err}");
    std::fs::copy(shipped_models_dir().join("nocs.onnx"), dir.path().join("nocs.onnx")).unwrap();
    let networks = ShippedNetworks::load(runtime(), dir.path(), false).unwrap();
    assert_eq!(networks.crop_size(), P);
    assert_eq!(networks.nocs_crop_size(), networks.nocs.crop_size());
    assert_ne!(networks.nocs_crop_size(), P);
}
