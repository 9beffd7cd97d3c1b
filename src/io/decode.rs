//! Image decoding with limits: every PNG or JPEG msos reads goes through [`decode_image`]
//! (or [`decode_image_with_exif`]); a file whose format is told by its content is first
//! named by [`photo_format`].
//!
//! A file's header can declare any size, and a few kilobytes of compressed data can expand to
//! gigabytes (a decompression bomb). The decoder is given [`image_limits`]: a side of at most
//! [`MAX_IMAGE_SIDE`] pixels and at most [`MAX_IMAGE_BYTES`] of decoded pixels, checked from the
//! header before any pixel is decoded, so a hostile file costs neither memory nor time. Those
//! limits hold a 100-megapixel 8-bit RGB photo (300 MB), far above phones' 12–50 MP.

use std::io::Cursor;
use std::path::Path;

use image::{DynamicImage, ImageDecoder, ImageFormat, ImageReader, Limits};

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

/// The format of a photo's `bytes` (the content of `path`), told by the content, not the name:
/// PNG or JPEG, else an error that names the file and says whether it was empty, not an image,
/// or an image of another format.
pub fn photo_format(bytes: &[u8], path: &Path) -> Result<ImageFormat, IoError> {
    let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message };
    if bytes.is_empty() {
        return Err(invalid(EMPTY.to_owned()));
    }
    match image::guess_format(bytes) {
        Ok(format @ (ImageFormat::Png | ImageFormat::Jpeg)) => Ok(format),
        Ok(other) => Err(invalid(format!("{other:?} images are not supported (PNG or JPEG)"))),
        Err(_) => Err(invalid("not a PNG or JPEG image".to_owned())),
    }
}

/// What an empty file is called in errors.
const EMPTY: &str = "the file is empty (0 bytes)";

/// Decodes `bytes` (the content of `path`) as `format` within [`image_limits`]; errors name the
/// file and say whether it was empty, over the limits or not decodable.
pub fn decode_image(bytes: &[u8], format: ImageFormat, path: &Path) -> Result<DynamicImage, IoError> {
    decode_image_with_exif(bytes, format, path).map(|(image, _)| image)
}

/// [`decode_image`], and the file's raw EXIF block when it has one (TIFF structure; an
/// unreadable block is `None`, not an error: the pixels are what was asked for).
pub fn decode_image_with_exif(bytes: &[u8], format: ImageFormat, path: &Path) -> Result<(DynamicImage, Option<Vec<u8>>), IoError> {
    let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message };
    if bytes.is_empty() {
        return Err(invalid(EMPTY.to_owned()));
    }
    let name = match format {
        ImageFormat::Png => "PNG",
        ImageFormat::Jpeg => "JPEG",
        _ => "image",
    };
    let too_large = |detail: String| {
        invalid(format!(
            "the {name} is too large to decode ({detail}); msos decodes images of at most {MAX_IMAGE_SIDE} px a side and {} MiB of pixels",
            MAX_IMAGE_BYTES >> 20
        ))
    };
    let error = |err: image::ImageError| match err {
        image::ImageError::Limits(limit) => too_large(limit.to_string()),
        other => invalid(format!("not a readable {name}: {other}")),
    };
    let mut reader = ImageReader::with_format(Cursor::new(bytes), format);
    reader.limits(image_limits());
    // The header is read here, and the side limits checked against it.
    let mut decoder = reader.into_decoder().map_err(error)?;
    let (width, height) = decoder.dimensions();
    if decoder.total_bytes() > MAX_IMAGE_BYTES {
        return Err(too_large(format!("{width}x{height} px would take {} MiB", decoder.total_bytes() >> 20)));
    }
    let exif = decoder.exif_metadata().ok().flatten();
    let image = DynamicImage::from_decoder(decoder).map_err(error)?;
    Ok((image, exif))
}
