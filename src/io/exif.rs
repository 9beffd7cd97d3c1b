//! What a photo's EXIF says about its camera: the focal length, as a 35 mm equivalent or in
//! millimetres with the focal plane's resolution. Parsed with kamadak-exif from the raw EXIF
//! block the decoder hands over ([`super::photo::read_photo_file`]); the orientation is applied
//! to the pixels there, by the `image` crate.
//!
//! The focal length in pixels of an image `W × H` (after orientation):
//!
//! * `FocalLengthIn35mmFilm` `f35`: the focal length a full-frame camera (36 × 24 mm, diagonal
//!   43.27 mm) would need for the same field of view across the diagonal, so
//!   `f_px = f35 · hypot(W, H) / hypot(36, 24)`. Phones write it; it survives resizing.
//! * else `FocalLength` `f_mm` with `FocalPlaneXResolution` (pixels per `FocalPlaneResolutionUnit`
//!   of the sensor): `f_px = f_mm · px_per_mm`, scaled by `max(W, H) / max(PixelXDimension,
//!   PixelYDimension)` when those say the image was resized.
//! * else none: the caller guesses, and says so.

/// The camera facts of one photo's EXIF.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ExifCamera {
    /// `FocalLengthIn35mmFilm`, mm (0 = unknown in EXIF, kept as `None`).
    pub focal_35mm: Option<f64>,
    /// `FocalLength`, mm.
    pub focal_mm: Option<f64>,
    /// `FocalPlaneXResolution` in pixels per millimetre of the sensor.
    pub focal_plane_px_per_mm: Option<f64>,
    /// `PixelXDimension`, `PixelYDimension`: the image size the camera wrote.
    pub pixel_dimensions: Option<(u32, u32)>,
}

/// Where a focal length in pixels came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FocalSource {
    /// `FocalLengthIn35mmFilm`.
    Equivalent35mm,
    /// `FocalLength` and the focal plane resolution.
    FocalPlane,
}

impl FocalSource {
    /// The tags, for messages and records.
    pub fn describe(self) -> &'static str {
        match self {
            Self::Equivalent35mm => "EXIF FocalLengthIn35mmFilm",
            Self::FocalPlane => "EXIF FocalLength and FocalPlaneXResolution",
        }
    }
}

/// The diagonal of a 36 × 24 mm frame, mm.
const FULL_FRAME_DIAGONAL_MM: f64 = 43.266_615_305_567_87;

impl ExifCamera {
    /// Reads the tags from a raw EXIF block (TIFF structure, as `image`'s decoders return it);
    /// `Err` when the block is not EXIF at all. Missing, zero or malformed tags are `None`.
    pub fn parse(raw: &[u8]) -> Result<Self, String> {
        let exif = exif::Reader::new().read_raw(raw.to_vec()).map_err(|err| format!("unreadable EXIF: {err}"))?;
        let rational = |tag: exif::Tag| -> Option<f64> {
            let field = exif.get_field(tag, exif::In::PRIMARY)?;
            match &field.value {
                exif::Value::Rational(v) => v.first().map(|r| r.to_f64()),
                exif::Value::SRational(v) => v.first().map(|r| r.to_f64()),
                // Cameras write rationals; some writers (Pillow, editors) write floats.
                exif::Value::Double(v) => v.first().copied(),
                exif::Value::Float(v) => v.first().map(|&f| f64::from(f)),
                _ => field.value.get_uint(0).map(f64::from),
            }
            .filter(|f| f.is_finite() && *f > 0.0)
        };
        let uint = |tag: exif::Tag| exif.get_field(tag, exif::In::PRIMARY).and_then(|f| f.value.get_uint(0)).filter(|&v| v > 0);
        let unit_mm = match uint(exif::Tag::FocalPlaneResolutionUnit).unwrap_or(2) {
            3 => Some(10.0),
            4 => Some(1.0),
            5 => Some(0.001),
            2 => Some(25.4),
            _ => None,
        };
        Ok(Self {
            focal_35mm: uint(exif::Tag::FocalLengthIn35mmFilm).map(f64::from),
            focal_mm: rational(exif::Tag::FocalLength),
            focal_plane_px_per_mm: rational(exif::Tag::FocalPlaneXResolution).zip(unit_mm).map(|(res, mm)| res / mm),
            pixel_dimensions: uint(exif::Tag::PixelXDimension).zip(uint(exif::Tag::PixelYDimension)),
        })
    }

    /// The focal length in pixels of this photo at `width × height` (after orientation), and
    /// which tags gave it (see the module docs); `None` when the tags do not say.
    pub fn focal_px(&self, width: u32, height: u32) -> Option<(f64, FocalSource)> {
        let (w, h) = (f64::from(width), f64::from(height));
        if let Some(f35) = self.focal_35mm {
            return Some((f35 * w.hypot(h) / FULL_FRAME_DIAGONAL_MM, FocalSource::Equivalent35mm));
        }
        let (f_mm, px_per_mm) = (self.focal_mm?, self.focal_plane_px_per_mm?);
        let resized = self.pixel_dimensions.map_or(1.0, |(pw, ph)| w.max(h) / f64::from(pw.max(ph)));
        Some((f_mm * px_per_mm * resized, FocalSource::FocalPlane)).filter(|(f, _)| f.is_finite() && *f > 0.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn focal_lengths_follow_the_35mm_diagonal_and_the_focal_plane() {
        // A 26 mm equivalent (a phone's main camera) on a 4032x3024 photo: ~3025 px.
        let phone = ExifCamera { focal_35mm: Some(26.0), ..ExifCamera::default() };
        let (f, source) = phone.focal_px(4032, 3024).unwrap();
        assert_eq!(source, FocalSource::Equivalent35mm);
        assert!((f - 26.0 * 5040.0 / FULL_FRAME_DIAGONAL_MM).abs() < 1e-9, "{f}");
        // Rotated (portrait) the same photo has the same focal length.
        assert_eq!(phone.focal_px(3024, 4032).unwrap().0, f);
        // 5 mm on a sensor of 800 px/mm, written at 4000x3000, read at half size.
        let plane = ExifCamera { focal_mm: Some(5.0), focal_plane_px_per_mm: Some(800.0), pixel_dimensions: Some((4000, 3000)), ..ExifCamera::default() };
        assert_eq!(plane.focal_px(2000, 1500), Some((2000.0, FocalSource::FocalPlane)));
        assert_eq!(ExifCamera { focal_mm: Some(5.0), ..ExifCamera::default() }.focal_px(640, 480), None);
        assert!(ExifCamera::parse(b"not exif").is_err());
    }
}
