//! The MSOS pipeline: crops, ONNX model wrappers (the only code that touches `ort`), branches, pose.
