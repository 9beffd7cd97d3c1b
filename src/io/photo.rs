//! The input photo of `msos predict` and `msos detect`: a PNG or JPEG file read as upright 8-bit
//! RGB (its EXIF orientation applied), with what its EXIF says about the camera
//! ([`super::exif`]).
//!
//! The format is told by the file's content, not its name. Decoding is bounded
//! ([`super::decode`]: a decompression bomb or a huge declared size is refused from its header).
//! Alpha is dropped, grey and palette images are expanded, 16-bit colour is rounded to 8 bits;
//! 16-bit grey is refused (it is far more likely a depth image given by mistake than a photo).

use std::path::Path;

use image::metadata::Orientation;
use image::{DynamicImage, RgbImage};

use super::exif::ExifCamera;
use super::IoError;

/// Whether a folder's file counts as a photo: a `.jpg`, `.jpeg` or `.png` name, any case (the
/// folders of photos msos reads: the synth photo bank, `check-models --negatives`). The file's
/// format is still told by its content when it is read.
pub fn is_photo_file_name(path: &Path) -> bool {
    path.extension().and_then(|e| e.to_str()).is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "jpg" | "jpeg" | "png"))
}

/// A photo as msos reads it: upright RGB pixels and what its EXIF says about the camera.
#[derive(Debug, Clone)]
pub struct Photo {
    /// Upright: the EXIF orientation is applied (a phone photo taken in portrait is portrait).
    pub rgb: RgbImage,
    /// The EXIF orientation tag that was applied (1 = none, or no tag).
    pub orientation: u8,
    /// The EXIF camera facts, when the file has a readable EXIF block.
    pub exif: Option<ExifCamera>,
}

/// Reads a PNG or JPEG photo as upright RGB with its EXIF camera facts; errors name the file.
pub fn read_photo_file(path: &Path) -> Result<Photo, IoError> {
    let bytes = std::fs::read(path).map_err(|source| IoError::Read { path: path.to_path_buf(), source })?;
    let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message };
    let format = super::decode::photo_format(&bytes, path)?;
    let (mut image, raw_exif) = super::decode::decode_image_with_exif(&bytes, format, path)?;
    let orientation = raw_exif.as_deref().and_then(Orientation::from_exif_chunk).unwrap_or(Orientation::NoTransforms);
    image.apply_orientation(orientation);
    let rgb = match image {
        DynamicImage::ImageRgb8(rgb) => rgb,
        DynamicImage::ImageRgba8(_)
        | DynamicImage::ImageLuma8(_)
        | DynamicImage::ImageLumaA8(_)
        | DynamicImage::ImageRgb16(_)
        | DynamicImage::ImageRgba16(_) => image.to_rgb8(),
        DynamicImage::ImageLuma16(_) | DynamicImage::ImageLumaA16(_) => {
            return Err(invalid("a 16-bit grey image: a depth map? A colour (or 8-bit grey) photo is expected".to_owned()));
        }
        other => return Err(invalid(format!("unsupported pixel type {:?} (8- or 16-bit colour, or 8-bit grey expected)", other.color()))),
    };
    Ok(Photo { rgb, orientation: orientation.to_exif(), exif: raw_exif.as_deref().and_then(|raw| ExifCamera::parse(raw).ok()) })
}

/// Reads a PNG or JPEG photo as upright RGB ([`read_photo_file`] without the EXIF facts).
pub fn read_photo(path: &Path) -> Result<RgbImage, IoError> {
    read_photo_file(path).map(|photo| photo.rgb)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn photo_files_are_told_by_their_extension_in_any_case() {
        for name in ["a.jpg", "b.JPEG", "c.Png", "dir/d.jpeg"] {
            assert!(is_photo_file_name(Path::new(name)), "{name}");
        }
        for name in ["a.txt", "jpg", "b.jpg.json", "c", ".png.bak"] {
            assert!(!is_photo_file_name(Path::new(name)), "{name}");
        }
    }

    #[test]
    fn reads_png_and_jpeg_and_names_bad_files() {
        let dir = tempfile::tempdir().unwrap();
        let rgb = RgbImage::from_fn(6, 4, |x, y| image::Rgb([x as u8 * 40, y as u8 * 60, 7]));
        let png = dir.path().join("a.png");
        rgb.save_with_format(&png, image::ImageFormat::Png).unwrap();
        assert_eq!(read_photo(&png).unwrap(), rgb);
        // A JPEG under a .png name is still read (content decides).
        let jpeg = dir.path().join("b.png");
        rgb.save_with_format(&jpeg, image::ImageFormat::Jpeg).unwrap();
        assert_eq!(read_photo(&jpeg).unwrap().dimensions(), (6, 4));

        let junk = dir.path().join("junk.png");
        std::fs::write(&junk, b"\x89PNG\r\n\x1a\nbroken").unwrap();
        assert!(read_photo(&junk).unwrap_err().to_string().contains("junk.png"));
        let text = dir.path().join("t.png");
        std::fs::write(&text, b"hello").unwrap();
        assert!(read_photo(&text).unwrap_err().to_string().contains("not a PNG or JPEG"));
        let missing = dir.path().join("missing.png");
        assert!(matches!(read_photo(&missing), Err(IoError::Read { .. })));
    }
}
