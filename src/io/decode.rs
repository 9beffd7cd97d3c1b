//! Image decoding with limits: every PNG or JPEG msos reads goes through [`decode_image`].
//!
//! A file's header can declare any size, and a few kilobytes of compressed data can expand to
//! gigabytes (a decompression bomb). The decoder is given [`IMAGE_LIMITS`]: a side of at most
//! [`MAX_IMAGE_SIDE`] pixels and at most [`MAX_IMAGE_BYTES`] of decoded pixels, checked from the
//! header before any pixel is decoded, so a hostile file costs neither memory nor time. Those
//! limits hold a 100-megapixel 8-bit RGB photo (300 MB), far above phones' 12–50 MP.

use std::io::Cursor;
use std::path::Path;

use image::{DynamicImage, ImageFormat, ImageReader, Limits};

use super::IoError;

/// The longest image side msos decodes, in pixels.
pub const MAX_IMAGE_SIDE: u32 = 16_384;

/// The most memory one decoded image may take, in bytes (512 MiB).
pub const MAX_IMAGE_BYTES: u64 = 512 * 1024 * 1024;

/// The decoder limits of [`decode_image`].
pub fn image_limits() -> Limits {
    let mut limits = Limits::default();
    limits.max_image_width = Some(MAX_IMAGE_SIDE);
    limits.max_image_height = Some(MAX_IMAGE_SIDE);
    limits.max_alloc = Some(MAX_IMAGE_BYTES);
    limits
}

/// Decodes `bytes` (the content of `path`) as `format` within [`image_limits`]; errors name the
/// file and say whether it was empty, over the limits or not decodable.
pub fn decode_image(bytes: &[u8], format: ImageFormat, path: &Path) -> Result<DynamicImage, IoError> {
    let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message };
    if bytes.is_empty() {
        return Err(invalid("the file is empty (0 bytes)".to_owned()));
    }
    let mut reader = ImageReader::with_format(Cursor::new(bytes), format);
    reader.limits(image_limits());
    let name = match format {
        ImageFormat::Png => "PNG",
        ImageFormat::Jpeg => "JPEG",
        _ => "image",
    };
    reader.decode().map_err(|err| match err {
        image::ImageError::Limits(limit) => invalid(format!(
            "the {name} is too large to decode ({limit}); msos decodes images of at most {MAX_IMAGE_SIDE} px a side and {} MiB of pixels",
            MAX_IMAGE_BYTES >> 20
        )),
        other => invalid(format!("not a readable {name}: {other}")),
    })
}
