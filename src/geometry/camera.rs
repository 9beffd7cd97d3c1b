//! Pinhole camera intrinsics and the conventions every module of msos shares.
//!
//! # Frames and units (the one place they are written down)
//!
//! * **Camera frame** = OpenCV: x right, y down, z forward (optical axis); metres.
//! * **Pixels** `(u, v)`: u to the right (column), v down (row). **Integer coordinates are pixel
//!   centres**: the centre of the top-left pixel is `(0, 0)` and that pixel covers
//!   `[-0.5, 0.5) × [-0.5, 0.5)`. This is OpenCV's convention and the one the NOCS intrinsics
//!   assume (CAMERA25's `cx = 319.5` is the exact centre of a 640-wide image). Pixel `(col, row)` of
//!   an image is sampled at `u = col, v = row`.
//! * **Projection**: `u = fx·x/z + cx`, `v = fy·y/z + cy`, for `z > 0` only.
//! * **Depth** is the camera-frame `z` of a point (not the ray length), in metres in code
//!   (`depth_m`) and in millimetres in uint16 PNG files (`depth_mm`).
//! * **Object frame** (NOCS): y up, mug handle along +x, centred on the tight box, unit box
//!   diagonal. `camera_from_object` similarities map it into the camera frame; the scale is the
//!   metric box diagonal in metres.

use nalgebra::{Point2, Point3};

use super::GeometryError;

/// Width and height of an image in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ImageSize {
    pub width: u32,
    pub height: u32,
}

impl ImageSize {
    pub const fn new(width: u32, height: u32) -> Self {
        Self { width, height }
    }

    /// Number of pixels.
    pub const fn area(&self) -> usize {
        self.width as usize * self.height as usize
    }
}

/// Pinhole intrinsics in pixels (no distortion), optionally with the image size they belong to.
///
/// Construct with [`Intrinsics::new`], which rejects non-finite values and non-positive focal
/// lengths, so every `Intrinsics` in the program is usable.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct Intrinsics {
    fx: f64,
    fy: f64,
    cx: f64,
    cy: f64,
    size: Option<ImageSize>,
}

impl Intrinsics {
    /// Validated intrinsics: all values finite, `fx, fy > 0`, image size (if any) non-empty.
    pub fn new(fx: f64, fy: f64, cx: f64, cy: f64, size: Option<ImageSize>) -> Result<Self, GeometryError> {
        for (name, value) in [("fx", fx), ("fy", fy), ("cx", cx), ("cy", cy)] {
            if !value.is_finite() {
                return Err(GeometryError::InvalidIntrinsics(format!("{name} is not finite ({value})")));
            }
        }
        if fx <= 0.0 || fy <= 0.0 {
            return Err(GeometryError::InvalidIntrinsics(format!(
                "focal lengths must be positive (fx = {fx}, fy = {fy})"
            )));
        }
        if let Some(s) = size {
            if s.width == 0 || s.height == 0 {
                return Err(GeometryError::InvalidIntrinsics(format!(
                    "image size must be non-empty ({}x{})",
                    s.width, s.height
                )));
            }
            // A principal point more than one image size outside the image is a unit or axis
            // mistake (millimetres for pixels, a K of another camera), never a real camera.
            let (w, h) = (f64::from(s.width), f64::from(s.height));
            if !((-w..=2.0 * w).contains(&cx) && (-h..=2.0 * h).contains(&cy)) {
                return Err(GeometryError::InvalidIntrinsics(format!(
                    "the principal point ({cx}, {cy}) is more than one image size outside the {}x{} image",
                    s.width, s.height
                )));
            }
        }
        Ok(Self { fx, fy, cx, cy, size })
    }

    /// CAMERA25 (synthetic NOCS): fx = fy = 577.5, cx = 319.5, cy = 239.5, 640×480.
    pub fn camera25() -> Self {
        Self { fx: 577.5, fy: 577.5, cx: 319.5, cy: 239.5, size: Some(ImageSize::new(640, 480)) }
    }

    /// REAL275 (real NOCS): fx = 591.0125, fy = 590.16775, cx = 322.525, cy = 244.11084, 640×480.
    pub fn real275() -> Self {
        Self { fx: 591.0125, fy: 590.16775, cx: 322.525, cy: 244.11084, size: Some(ImageSize::new(640, 480)) }
    }

    /// The named presets, as accepted by `--intrinsics NAME`.
    pub fn preset(name: &str) -> Option<Self> {
        match name {
            "camera" => Some(Self::camera25()),
            "real" => Some(Self::real275()),
            _ => None,
        }
    }

    /// Names of the presets, for help texts and `msos doctor`.
    pub const PRESET_NAMES: [&'static str; 2] = ["camera", "real"];

    pub fn fx(&self) -> f64 {
        self.fx
    }
    pub fn fy(&self) -> f64 {
        self.fy
    }
    pub fn cx(&self) -> f64 {
        self.cx
    }
    pub fn cy(&self) -> f64 {
        self.cy
    }
    pub fn size(&self) -> Option<ImageSize> {
        self.size
    }

    /// The same intrinsics bound to an image size.
    pub fn with_size(mut self, size: ImageSize) -> Result<Self, GeometryError> {
        self = Self::new(self.fx, self.fy, self.cx, self.cy, Some(size))?;
        Ok(self)
    }

    /// The 3×3 matrix `K`.
    pub fn matrix(&self) -> nalgebra::Matrix3<f64> {
        nalgebra::Matrix3::new(self.fx, 0.0, self.cx, 0.0, self.fy, self.cy, 0.0, 0.0, 1.0)
    }

    /// Projects a camera-frame point to pixel coordinates; `None` when `z ≤ 0` (behind the
    /// camera or on its plane), where the pinhole model has no answer.
    pub fn project(&self, point_in_camera: &Point3<f64>) -> Option<Point2<f64>> {
        let z = point_in_camera.z;
        // `z > 0` is false for NaN too, which must not project either.
        if z.is_nan() || z <= 0.0 {
            return None;
        }
        Some(Point2::new(
            self.fx * point_in_camera.x / z + self.cx,
            self.fy * point_in_camera.y / z + self.cy,
        ))
    }

    /// The camera-frame point at pixel `(u, v)` whose z equals `depth_m`.
    pub fn back_project(&self, pixel: &Point2<f64>, depth_m: f64) -> Point3<f64> {
        Point3::new(
            (pixel.x - self.cx) / self.fx * depth_m,
            (pixel.y - self.cy) / self.fy * depth_m,
            depth_m,
        )
    }

    /// The rotation taking the optical axis (+z) to the ray through `pixel`, the smallest one
    /// (about `z × ray`): camera axes turned by it face an object on that ray as the camera's own
    /// axes face an object on the optical axis.
    pub fn camera_from_ray(&self, pixel: &Point2<f64>) -> nalgebra::Rotation3<f64> {
        let ray = self.back_project(pixel, 1.0).coords;
        // The ray's z is 1, so it is never opposite to +z.
        nalgebra::Rotation3::rotation_between(&nalgebra::Vector3::z(), &ray).expect("a ray in front of the camera")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ray_rotation_turns_the_optical_axis_onto_the_pixels_ray_and_mirrors_with_it() {
        use nalgebra::{Matrix3, Vector3};
        let k = Intrinsics::real275();
        let centre = Point2::new(k.cx(), k.cy());
        assert!((k.camera_from_ray(&centre).into_inner() - Matrix3::identity()).norm() < 1e-12);
        let mirror = Matrix3::from_diagonal(&Vector3::new(-1.0, 1.0, 1.0));
        for (u, v) in [(10.0, 20.0), (600.0, 400.0), (320.0, 30.0), (0.0, 240.0)] {
            let pixel = Point2::new(u, v);
            let r = k.camera_from_ray(&pixel);
            let ray = k.back_project(&pixel, 1.0).coords.normalize();
            assert!((r * Vector3::z() - ray).norm() < 1e-12);
            // The smallest rotation: about z × ray, which it leaves in place.
            let axis = Vector3::z().cross(&ray).normalize();
            assert!((r * axis - axis).norm() < 1e-12);
            // The pixel mirrored about the principal point's column gets the mirrored rotation
            // (what keeps mirror augmentation exact for ray-frame voxels).
            let mirrored = Point2::new(2.0 * k.cx() - u, v);
            assert!((k.camera_from_ray(&mirrored).into_inner() - mirror * r.into_inner() * mirror).norm() < 1e-12);
        }
    }

    #[test]
    fn project_back_project_round_trip() {
        let k = Intrinsics::real275();
        for &(x, y, z) in &[(0.1, -0.2, 0.7), (-0.3, 0.25, 1.9), (0.0, 0.0, 0.05)] {
            let p = Point3::new(x, y, z);
            let uv = k.project(&p).unwrap();
            let q = k.back_project(&uv, z);
            assert!((p - q).norm() < 1e-12, "{p} -> {uv} -> {q}");
        }
    }

    #[test]
    fn principal_point_is_image_centre_for_camera25() {
        // Pixel-centre convention: the optical axis hits the centre of a 640x480 image.
        let k = Intrinsics::camera25();
        let uv = k.project(&Point3::new(0.0, 0.0, 1.0)).unwrap();
        assert_eq!((uv.x, uv.y), (319.5, 239.5));
        assert_eq!((uv.x * 2.0 + 1.0, uv.y * 2.0 + 1.0), (640.0, 480.0));
    }

    #[test]
    fn behind_camera_does_not_project() {
        let k = Intrinsics::camera25();
        assert!(k.project(&Point3::new(0.0, 0.0, 0.0)).is_none());
        assert!(k.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn rejects_bad_values() {
        assert!(Intrinsics::new(0.0, 500.0, 320.0, 240.0, None).is_err());
        assert!(Intrinsics::new(500.0, -1.0, 320.0, 240.0, None).is_err());
        assert!(Intrinsics::new(f64::NAN, 500.0, 320.0, 240.0, None).is_err());
        assert!(Intrinsics::new(500.0, 500.0, f64::INFINITY, 240.0, None).is_err());
        assert!(Intrinsics::new(500.0, 500.0, 320.0, 240.0, Some(ImageSize::new(0, 480))).is_err());
        assert!(Intrinsics::new(500.0, 500.0, 320.0, 240.0, Some(ImageSize::new(640, 480))).is_ok());
    }
}
