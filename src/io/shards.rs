//! Training shards: named little-endian tensors in one `.safetensors` file, the format the Python
//! `safetensors` package loads (`scripts/train.py`). Written atomically.

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use safetensors::tensor::{Dtype, TensorView};

use super::IoError;
use super::atomic::write_atomic;

/// One tensor's element type, shape and raw little-endian bytes.
#[derive(Debug, Clone, PartialEq)]
struct Entry {
    dtype: Dtype,
    shape: Vec<usize>,
    bytes: Vec<u8>,
}

/// Tensors accumulated for one shard, keyed by name (written in name order).
#[derive(Debug, Default, Clone, PartialEq)]
pub struct Shard {
    tensors: BTreeMap<String, Entry>,
    metadata: HashMap<String, String>,
}

impl Shard {
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a float32 tensor; `data.len()` must equal the product of `shape`.
    pub fn add_f32(&mut self, name: &str, shape: &[usize], data: &[f32]) -> Result<(), IoError> {
        self.add(name, Dtype::F32, shape, data.len(), data.iter().flat_map(|v| v.to_le_bytes()).collect())
    }

    /// Adds a float16 tensor (IEEE binary16, each value rounded to nearest from `data`); `data.len()`
    /// must equal the product of `shape`.
    pub fn add_f16(&mut self, name: &str, shape: &[usize], data: &[f32]) -> Result<(), IoError> {
        self.add(name, Dtype::F16, shape, data.len(), data.iter().flat_map(|v| half::f16::from_f32(*v).to_le_bytes()).collect())
    }

    pub fn add_u8(&mut self, name: &str, shape: &[usize], data: &[u8]) -> Result<(), IoError> {
        self.add(name, Dtype::U8, shape, data.len(), data.to_vec())
    }

    pub fn add_i32(&mut self, name: &str, shape: &[usize], data: &[i32]) -> Result<(), IoError> {
        self.add(name, Dtype::I32, shape, data.len(), data.iter().flat_map(|v| v.to_le_bytes()).collect())
    }

    pub fn add_i64(&mut self, name: &str, shape: &[usize], data: &[i64]) -> Result<(), IoError> {
        self.add(name, Dtype::I64, shape, data.len(), data.iter().flat_map(|v| v.to_le_bytes()).collect())
    }

    /// A string entry in the file's `__metadata__`.
    pub fn set_metadata(&mut self, key: &str, value: impl Into<String>) {
        self.metadata.insert(key.to_owned(), value.into());
    }

    fn add(&mut self, name: &str, dtype: Dtype, shape: &[usize], len: usize, bytes: Vec<u8>) -> Result<(), IoError> {
        let expected: usize = shape.iter().product();
        if expected != len {
            return Err(IoError::Invalid {
                path: name.into(),
                message: format!("tensor `{name}` has {len} values but shape {shape:?} needs {expected}"),
            });
        }
        self.tensors.insert(name.to_owned(), Entry { dtype, shape: shape.to_vec(), bytes });
        Ok(())
    }

    /// Serialises and writes the shard atomically.
    pub fn write(&self, path: &Path) -> Result<(), IoError> {
        let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message };
        let views = self
            .tensors
            .iter()
            .map(|(name, e)| {
                TensorView::new(e.dtype, e.shape.clone(), &e.bytes)
                    .map(|view| (name.as_str(), view))
                    .map_err(|err| invalid(format!("tensor `{name}`: {err}")))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let metadata = (!self.metadata.is_empty()).then(|| self.metadata.clone());
        let bytes = safetensors::serialize(views, metadata).map_err(|err| invalid(err.to_string()))?;
        write_atomic(path, &bytes).map_err(|source| IoError::Write { path: path.to_path_buf(), source })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn written_shard_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("crops_0000.safetensors");
        let mut shard = Shard::new();
        shard.add_f32("z_noce", &[3], &[0.5, -1.25, 3.0]).unwrap();
        shard.add_u8("voxels", &[2, 2], &[0, 1, 1, 0]).unwrap();
        shard.add_i64("class_id", &[1], &[6]).unwrap();
        shard.set_metadata("crop_size", "96");
        shard.write(&path).unwrap();

        let bytes = std::fs::read(&path).unwrap();
        let read = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        let z = read.tensor("z_noce").unwrap();
        assert_eq!(z.dtype(), Dtype::F32);
        assert_eq!(z.shape(), &[3]);
        let values: Vec<f32> = z.data().chunks(4).map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]])).collect();
        assert_eq!(values, vec![0.5, -1.25, 3.0]);
        assert_eq!(read.tensor("voxels").unwrap().data(), &[0, 1, 1, 0]);
        assert_eq!(read.tensor("class_id").unwrap().data(), &6i64.to_le_bytes());
        let (_, header) = safetensors::SafeTensors::read_metadata(&bytes).unwrap();
        assert_eq!(header.metadata().as_ref().unwrap().get("crop_size").map(String::as_str), Some("96"));
    }

    #[test]
    fn float16_tensor_reads_back_rounded_to_nearest() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("crops_0000.safetensors");
        // 1 + 2^-11 lies halfway between 1 and the next binary16 value (1 + 2^-10): ties go to
        // even, so to 1; 2.64 (about the largest normalised RGB value) is off by less than 2^-10.
        let values = [0.0_f32, 1.0, -2.5, 1.0 + 2f32.powi(-11), 2.64];
        let mut shard = Shard::new();
        shard.add_f16("input", &[5], &values).unwrap();
        shard.write(&path).unwrap();

        let bytes = std::fs::read(&path).unwrap();
        let read = safetensors::SafeTensors::deserialize(&bytes).unwrap();
        let input = read.tensor("input").unwrap();
        assert_eq!(input.dtype(), Dtype::F16);
        let got: Vec<f32> = input.data().chunks(2).map(|c| half::f16::from_le_bytes([c[0], c[1]]).to_f32()).collect();
        assert_eq!(&got[..4], &[0.0, 1.0, -2.5, 1.0]);
        assert!((got[4] - 2.64).abs() < 2f32.powi(-10), "{}", got[4]);
    }

    #[test]
    fn shape_mismatch_is_an_error() {
        let mut shard = Shard::new();
        let err = shard.add_f32("x", &[2, 2], &[1.0; 3]).unwrap_err().to_string();
        assert!(err.contains("has 3 values but shape [2, 2] needs 4"), "{err}");
    }
}
