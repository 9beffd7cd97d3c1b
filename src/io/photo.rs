//! The input photo of `msos predict`: a PNG or JPEG file read as 8-bit RGB.
//!
//! The format is told by the file's content, not its name. Alpha is dropped and grey is
//! expanded; 16-bit colour is refused rather than silently rescaled (a 16-bit PNG is more
//! likely a depth image given by mistake).

use std::path::Path;

use image::{DynamicImage, RgbImage};

use super::IoError;

/// Reads a PNG or JPEG photo as RGB; errors name the file.
pub fn read_photo(path: &Path) -> Result<RgbImage, IoError> {
    let bytes = std::fs::read(path).map_err(|source| IoError::Read { path: path.to_path_buf(), source })?;
    let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message };
    let format = image::guess_format(&bytes).map_err(|_| invalid("not a PNG or JPEG image".to_owned()))?;
    if !matches!(format, image::ImageFormat::Png | image::ImageFormat::Jpeg) {
        return Err(invalid(format!("{format:?} images are not supported (PNG or JPEG)")));
    }
    let image = image::load_from_memory_with_format(&bytes, format).map_err(|err| invalid(format!("cannot decode the image: {err}")))?;
    match image {
        DynamicImage::ImageRgb8(rgb) => Ok(rgb),
        DynamicImage::ImageRgba8(_) | DynamicImage::ImageLuma8(_) | DynamicImage::ImageLumaA8(_) => Ok(image.to_rgb8()),
        other => Err(invalid(format!("unsupported pixel type {:?} (8-bit colour or grey expected)", other.color()))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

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
