//! PNG files of the NOCS layout: 8-bit RGB (colour, coord), 8-bit masks (instance ids) and
//! depth, either uint16 millimetres or CAMERA25's 3×8-bit encoding (`depth = G·256 + R`).
//!
//! Writers encode in memory and go through [`write_atomic`], so a crash never leaves a
//! half-written image; encoding is deterministic, so equal pixels give equal bytes. Readers
//! name the file in every error.

use std::path::Path;

use image::codecs::png::{CompressionType, FilterType, PngEncoder};
use image::{DynamicImage, ExtendedColorType, GrayImage, ImageBuffer, ImageEncoder, Luma, RgbImage};

use super::IoError;
use super::atomic::write_atomic;

/// A single-channel 16-bit image (depth in millimetres).
pub type Depth16Image = ImageBuffer<Luma<u16>, Vec<u16>>;

/// How a depth PNG stored its values.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DepthEncoding {
    /// 16-bit grey, millimetres (REAL275, CAMERA's composed depth, `msos synth`).
    Uint16Mm,
    /// 8-bit RGB(A) with `depth_mm = G·256 + R` (CAMERA25's original object-only depth; the NOCS
    /// code reads it as BGR and computes `c1·256 + c2`).
    Camera3x8,
}

/// Encodes 8-bit RGB pixels as PNG bytes.
pub fn encode_rgb_png(image: &RgbImage) -> Result<Vec<u8>, String> {
    encode(image.as_raw(), image.width(), image.height(), ExtendedColorType::Rgb8)
}

/// Encodes an 8-bit grey image (a mask) as PNG bytes.
pub fn encode_gray_png(image: &GrayImage) -> Result<Vec<u8>, String> {
    encode(image.as_raw(), image.width(), image.height(), ExtendedColorType::L8)
}

/// Encodes a 16-bit grey image (depth in mm) as PNG bytes.
pub fn encode_depth_png(image: &Depth16Image) -> Result<Vec<u8>, String> {
    let bytes: Vec<u8> = image.as_raw().iter().flat_map(|v| v.to_ne_bytes()).collect();
    encode(&bytes, image.width(), image.height(), ExtendedColorType::L16)
}

fn encode(data: &[u8], width: u32, height: u32, color: ExtendedColorType) -> Result<Vec<u8>, String> {
    // `write_image` asserts on the length; check it here so a bad buffer is an error, not a panic.
    let bytes_per_pixel = u64::from(color.bits_per_pixel()).div_ceil(8);
    if u64::from(width) * u64::from(height) * bytes_per_pixel != data.len() as u64 {
        return Err(format!("buffer of {} bytes does not hold a {width}x{height} {color:?} image", data.len()));
    }
    let mut out = Vec::new();
    // Fast deflate: the images are written by the thousand. Measured on a synth frame, the
    // default level takes 15–40× longer for 0 % (noisy colour), 7 % (coord) and 40 % (depth)
    // smaller files.
    let encoder = PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Adaptive);
    encoder.write_image(data, width, height, color).map_err(|e| e.to_string())?;
    Ok(out)
}

fn write_encoded(path: &Path, encoded: Result<Vec<u8>, String>) -> Result<(), IoError> {
    let bytes = encoded.map_err(|message| IoError::Invalid { path: path.to_path_buf(), message })?;
    write_atomic(path, &bytes).map_err(|source| IoError::Write { path: path.to_path_buf(), source })
}

/// Writes an 8-bit RGB PNG atomically.
pub fn write_rgb_png(path: &Path, image: &RgbImage) -> Result<(), IoError> {
    write_encoded(path, encode_rgb_png(image))
}

/// Writes an 8-bit grey PNG (a mask) atomically.
pub fn write_gray_png(path: &Path, image: &GrayImage) -> Result<(), IoError> {
    write_encoded(path, encode_gray_png(image))
}

/// Writes a uint16 depth PNG (millimetres) atomically.
pub fn write_depth_png(path: &Path, image: &Depth16Image) -> Result<(), IoError> {
    write_encoded(path, encode_depth_png(image))
}

fn decode(path: &Path) -> Result<DynamicImage, IoError> {
    let bytes = std::fs::read(path).map_err(|source| IoError::Read { path: path.to_path_buf(), source })?;
    super::decode::decode_image(&bytes, image::ImageFormat::Png, path)
}

fn unsupported(path: &Path, what: &str, image: &DynamicImage) -> IoError {
    IoError::Invalid {
        path: path.to_path_buf(),
        message: format!("{what} PNG has unsupported pixel type {:?}", image.color()),
    }
}

/// Reads an 8-bit colour PNG as RGB (an alpha channel is dropped, grey is expanded). 16-bit
/// colour is refused rather than silently rescaled.
pub fn read_rgb_png(path: &Path) -> Result<RgbImage, IoError> {
    let image = decode(path)?;
    match image {
        DynamicImage::ImageRgb8(rgb) => Ok(rgb),
        DynamicImage::ImageRgba8(_) | DynamicImage::ImageLuma8(_) | DynamicImage::ImageLumaA8(_) => Ok(image.to_rgb8()),
        other => Err(unsupported(path, "colour", &other)),
    }
}

/// Reads a mask PNG: channel 0 of an 8-bit grey or colour image (the NOCS masks are read so).
pub fn read_mask_png(path: &Path) -> Result<GrayImage, IoError> {
    let image = decode(path)?;
    let (width, height) = (image.width(), image.height());
    let channel0 = |raw: &[u8], channels: usize| -> Vec<u8> { raw.iter().step_by(channels).copied().collect() };
    let values = match &image {
        DynamicImage::ImageLuma8(gray) => return Ok(gray.clone()),
        DynamicImage::ImageLumaA8(img) => channel0(img.as_raw(), 2),
        DynamicImage::ImageRgb8(img) => channel0(img.as_raw(), 3),
        DynamicImage::ImageRgba8(img) => channel0(img.as_raw(), 4),
        other => return Err(unsupported(path, "mask", other)),
    };
    GrayImage::from_raw(width, height, values)
        .ok_or_else(|| IoError::Invalid { path: path.to_path_buf(), message: "mask has an inconsistent size".into() })
}

/// Reads a depth PNG in millimetres, in either encoding (told apart by the pixel type: 16-bit
/// grey is uint16 mm, 8-bit RGB(A) is CAMERA's `G·256 + R`).
pub fn read_depth_png(path: &Path) -> Result<(Depth16Image, DepthEncoding), IoError> {
    let image = decode(path)?;
    let (width, height) = (image.width(), image.height());
    let (values, encoding) = match &image {
        DynamicImage::ImageLuma16(depth) => return Ok((depth.clone(), DepthEncoding::Uint16Mm)),
        DynamicImage::ImageRgb8(img) => (combine_3x8(img.as_raw(), 3), DepthEncoding::Camera3x8),
        DynamicImage::ImageRgba8(img) => (combine_3x8(img.as_raw(), 4), DepthEncoding::Camera3x8),
        other => return Err(unsupported(path, "depth", other)),
    };
    let depth = Depth16Image::from_raw(width, height, values).ok_or_else(|| IoError::Invalid {
        path: path.to_path_buf(),
        message: "depth has an inconsistent size".into(),
    })?;
    Ok((depth, encoding))
}

fn combine_3x8(raw: &[u8], channels: usize) -> Vec<u16> {
    raw.chunks_exact(channels).map(|px| u16::from(px[1]) * 256 + u16::from(px[0])).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rgb_mask_and_depth_round_trip() {
        let dir = tempfile::tempdir().unwrap();
        let rgb = RgbImage::from_fn(7, 5, |x, y| image::Rgb([x as u8 * 30, y as u8 * 40, (x * y) as u8]));
        let mask = GrayImage::from_fn(7, 5, |x, y| image::Luma([if x > y { 255 } else { (x + 1) as u8 }]));
        let depth = Depth16Image::from_fn(7, 5, |x, y| Luma([(x * 9000 + y * 17) as u16]));
        let (pr, pm, pd) = (dir.path().join("c.png"), dir.path().join("m.png"), dir.path().join("d.png"));
        write_rgb_png(&pr, &rgb).unwrap();
        write_gray_png(&pm, &mask).unwrap();
        write_depth_png(&pd, &depth).unwrap();
        assert_eq!(read_rgb_png(&pr).unwrap(), rgb);
        assert_eq!(read_mask_png(&pm).unwrap(), mask);
        let (back, encoding) = read_depth_png(&pd).unwrap();
        assert_eq!(encoding, DepthEncoding::Uint16Mm);
        assert_eq!(back, depth);
        // Same pixels, same bytes.
        assert_eq!(encode_depth_png(&depth).unwrap(), std::fs::read(&pd).unwrap());
    }

    #[test]
    fn camera_3x8_depth_and_rgb_mask_take_the_right_channels() {
        let dir = tempfile::tempdir().unwrap();
        // depth 1234 mm = 4·256 + 210: R = 210, G = 4; B is ignored.
        let rgb = RgbImage::from_fn(3, 2, |x, _| image::Rgb([210, 4, 99 + x as u8]));
        let path = dir.path().join("depth.png");
        write_rgb_png(&path, &rgb).unwrap();
        let (depth, encoding) = read_depth_png(&path).unwrap();
        assert_eq!(encoding, DepthEncoding::Camera3x8);
        assert!(depth.as_raw().iter().all(|&d| d == 1234));
        let mask = read_mask_png(&path).unwrap();
        assert!(mask.as_raw().iter().all(|&m| m == 210));
    }

    #[test]
    fn errors_name_the_file() {
        let dir = tempfile::tempdir().unwrap();
        let missing = dir.path().join("nope.png");
        let err = read_rgb_png(&missing).unwrap_err();
        assert!(matches!(err, IoError::Read { ref path, .. } if path == &missing));
        let junk = dir.path().join("junk.png");
        std::fs::write(&junk, b"not a png").unwrap();
        let err = read_depth_png(&junk).unwrap_err();
        assert!(err.to_string().contains("junk.png"), "{err}");
        // A 16-bit depth is not a mask.
        let depth = Depth16Image::from_fn(2, 2, |_, _| Luma([7]));
        write_depth_png(&junk, &depth).unwrap();
        assert!(read_mask_png(&junk).unwrap_err().to_string().contains("junk.png"));
    }
}
