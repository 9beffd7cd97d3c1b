//! The quantities the MSOS network predicts, defined once for training targets and inference.
//!
//! * **NOCE depth**: the network sees a crop whose side `H_o` is proportional to the object's
//!   image size, so it cannot see depth directly; it predicts `z_noce = Z · τ / f`, from which
//!   `Z = z_noce · f / τ`. `Z` is the camera-frame z of the object centre (its tight-box centre),
//!   in metres; `τ = H_o / P` (see [`super::crop`]); `f` is [`focal_px`], the mean of `fx` and `fy`
//!   (the crop is square, so one focal length serves both axes).
//! * **Normalised radius**: `r_norm = R / Z`, with `R = s / 2` the radius of the object's
//!   bounding sphere in metres (`s` = metric box diagonal, the NOCS scale).
//! * **Crop-relative radius** (what a `msos/2` network predicts): `r_crop = R·f / (Z·H_o)
//!   = r_norm·f / H_o`, the sphere's projected radius over the crop window's side. A crop shows
//!   it whatever the focal length; `r_norm` it does not (the same crop comes from a near object
//!   under a short lens and a far one under a long lens), so `r_norm` is recovered from
//!   `r_crop` with the window's side and `f`.
//! * **Normalised view frame**: the camera's axes, origin at the object centre, lengths divided
//!   by `s`: a point of the NOCS object frame maps by the rotation of `camera_from_object` only.
//!   Voxel targets and predicted meshes live here, on a grid over `[-0.5, 0.5]³`.
//!   Voxel `(x, y, z)` of an `n³` grid is stored at index `(z·n + y)·n + x`.
//! * **Voxel frame** ([`VoxelFrame`]): the axes of the MSOS voxel grid. `msos/1` and `msos/2`
//!   networks predict in the view frame's camera axes. A crop does not show where in the image
//!   it was cut, so the part of such a target that depends on the object's ray (an object off
//!   the image centre by θ is seen turned by θ) cannot be predicted; a `msos/3` network
//!   predicts in the **ray frame**: the view frame turned by the smallest rotation taking the
//!   optical axis to the ray through the crop window's centre
//!   ([`Intrinsics::camera_from_ray`]), in which the object looks as it would straight ahead.
//!   Everything downstream (refinement, lifting, rendering) works in camera axes: a ray-frame
//!   mesh is turned into them right after cubifying ([`VoxelFrame::view_from_voxels`]).

use nalgebra::{Point2, Point3, Rotation3, Similarity3};

use crate::geometry::{GeometryError, Intrinsics, TriMesh};

/// The axes of the MSOS voxel grid (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum VoxelFrame {
    /// The camera's axes (`msos/1`, `msos/2`).
    #[default]
    Camera,
    /// Turned to face the crop window's centre ray (`msos/3`).
    Ray,
}

impl VoxelFrame {
    /// Lower-case name, as `msos crops` records it (`camera`, `ray`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Camera => "camera",
            Self::Ray => "ray",
        }
    }

    /// The rotation from this grid's axes to the view frame's (camera axes) for the crop window
    /// centred at `window_center_px`: the identity for [`VoxelFrame::Camera`].
    pub fn view_from_voxels(self, window_center_px: &Point2<f64>, intrinsics: &Intrinsics) -> Rotation3<f64> {
        match self {
            Self::Camera => Rotation3::identity(),
            Self::Ray => intrinsics.camera_from_ray(window_center_px),
        }
    }

    /// Turns a mesh of the grid's axes into the view frame, in place (nothing to do for
    /// [`VoxelFrame::Camera`]).
    pub fn turn_to_view(self, mesh: &mut TriMesh, window_center_px: &Point2<f64>, intrinsics: &Intrinsics) -> Result<(), GeometryError> {
        if self == Self::Ray {
            let rotation = self.view_from_voxels(window_center_px, intrinsics);
            *mesh = mesh.map_positions(|p| rotation * p)?;
        }
        Ok(())
    }

    /// A view-frame mesh in the grid's axes (where its voxel target is cut).
    pub fn mesh_from_view(self, mesh: &TriMesh, window_center_px: &Point2<f64>, intrinsics: &Intrinsics) -> Result<TriMesh, GeometryError> {
        let rotation = self.view_from_voxels(window_center_px, intrinsics).inverse();
        mesh.map_positions(|p| rotation * p)
    }
}

/// The focal length used by the NOCE depth: `(fx + fy) / 2`, in pixels.
pub fn focal_px(intrinsics: &Intrinsics) -> f64 {
    (intrinsics.fx() + intrinsics.fy()) / 2.0
}

/// `z_noce = Z · τ / f`.
pub fn z_noce(depth_m: f64, tau: f64, focal_px: f64) -> f64 {
    depth_m * tau / focal_px
}

/// `Z = z_noce · f / τ`, in metres.
pub fn depth_from_z_noce(z_noce: f64, tau: f64, focal_px: f64) -> f64 {
    z_noce * focal_px / tau
}

/// `r_norm = R / Z`.
pub fn r_norm(radius_m: f64, depth_m: f64) -> f64 {
    radius_m / depth_m
}

/// `r_crop = r_norm · f / H_o`, with `H_o` the crop window's side in pixels (`τ·P`).
pub fn r_crop(r_norm: f64, focal_px: f64, window_side_px: f64) -> f64 {
    r_norm * focal_px / window_side_px
}

/// `r_norm = r_crop · H_o / f`.
pub fn r_norm_from_r_crop(r_crop: f64, focal_px: f64, window_side_px: f64) -> f64 {
    r_crop * window_side_px / focal_px
}

/// `R = r_norm · Z`, in metres.
pub fn radius_from_r_norm(r_norm: f64, depth_m: f64) -> f64 {
    r_norm * depth_m
}

/// The rotation from the NOCS object frame to the normalised view frame (the rotation part of
/// `camera_from_object`).
pub fn view_from_object(camera_from_object: &Similarity3<f64>) -> Rotation3<f64> {
    camera_from_object.isometry.rotation.to_rotation_matrix()
}

/// A mesh of the NOCS object frame in the normalised view frame (rotated by
/// [`view_from_object`]): where voxel targets are cut and predicted meshes are compared.
pub fn mesh_in_view(mesh_in_object: &TriMesh, camera_from_object: &Similarity3<f64>) -> Result<TriMesh, GeometryError> {
    let rotation = view_from_object(camera_from_object);
    mesh_in_object.map_positions(|p| rotation * p)
}

/// Places a mesh vertex of the normalised view frame in the camera frame, for an object whose
/// centre is at `center_in_camera` and whose bounding-sphere radius is `radius_m`
/// (the view frame's unit length is the diagonal `s = 2R`).
pub fn camera_from_view_point(point_in_view: &Point3<f64>, center_in_camera: &Point3<f64>, radius_m: f64) -> Point3<f64> {
    center_in_camera + point_in_view.coords * (2.0 * radius_m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_ray_frame_mesh_turns_into_camera_axes_and_back() {
        let k = Intrinsics::real275();
        let mesh = TriMesh::new(
            vec![Point3::new(0.3, 0.0, 0.0), Point3::new(0.0, 0.2, 0.0), Point3::new(0.0, 0.0, -0.1), Point3::new(0.1, 0.1, 0.1)],
            vec![[0, 1, 2], [0, 1, 3]],
        )
        .unwrap();
        let corner = Point2::new(40.0, 30.0);
        let mut same = mesh.clone();
        VoxelFrame::Camera.turn_to_view(&mut same, &corner, &k).unwrap();
        assert_eq!(same, mesh);
        let mut in_view = mesh.clone();
        VoxelFrame::Ray.turn_to_view(&mut in_view, &corner, &k).unwrap();
        let rotation = k.camera_from_ray(&corner);
        for (a, b) in in_view.positions().iter().zip(mesh.positions()) {
            assert!((a - rotation * b).norm() < 1e-12);
        }
        // An object in the top-left corner faces the camera turned: its +z axis points along the ray.
        assert!((in_view.positions()[2] - mesh.positions()[2]).norm() > 1e-3);
        let back = VoxelFrame::Ray.mesh_from_view(&in_view, &corner, &k).unwrap();
        for (a, b) in back.positions().iter().zip(mesh.positions()) {
            assert!((a - b).norm() < 1e-12);
        }
    }

    #[test]
    fn noce_depth_and_radius_round_trip() {
        let k = Intrinsics::real275();
        let f = focal_px(&k);
        assert!((f - (591.0125 + 590.16775) / 2.0).abs() < 1e-12);
        for &(z, tau) in &[(0.45, 0.7), (1.3, 2.25), (0.9, 1.0)] {
            let zn = z_noce(z, tau, f);
            assert!((depth_from_z_noce(zn, tau, f) - z).abs() < 1e-12);
            let r = 0.11;
            assert!((radius_from_r_norm(r_norm(r, z), z) - r).abs() < 1e-12);
            let side = tau * 128.0;
            assert!((r_norm_from_r_crop(r_crop(r_norm(r, z), f, side), f, side) - r_norm(r, z)).abs() < 1e-15);
        }
    }

    #[test]
    fn r_crop_is_what_the_crop_shows_under_any_lens() {
        // A sphere of radius R at depth Z under focal length f: its box is 2·R·f/Z pixels and
        // the window 1.15 times that. r_norm = R/Z changes with the lens for the same crop;
        // r_crop does not: 1 / (2 · 1.15).
        let radius_m = 0.08;
        for &(f, z) in &[(400.0, 0.5), (591.0, 1.1), (1600.0, 3.0)] {
            let side = 1.15 * 2.0 * radius_m * f / z;
            let got = r_crop(r_norm(radius_m, z), f, side);
            assert!((got - 1.0 / 2.3).abs() < 1e-12, "f {f}, Z {z}: r_crop {got}");
        }
    }

    #[test]
    fn noce_is_scale_invariant_for_a_projected_object() {
        // The same object at twice the depth appears half as big: H_o halves, τ halves, and
        // z_noce stays the same — the quantity the network can see in a crop.
        let f = 577.5;
        let (object_m, p) = (0.2, 96.0);
        let tau_at = |z: f64| (f * object_m / z) * 1.15 / p;
        let a = z_noce(0.6, tau_at(0.6), f);
        let b = z_noce(1.2, tau_at(1.2), f);
        assert!((a - b).abs() < 1e-15);
    }

    #[test]
    fn view_frame_uses_rotation_only() {
        let rotation = nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 1.1);
        let pose = Similarity3::from_parts(nalgebra::Translation3::new(0.1, 0.2, 0.9), rotation, 0.25);
        let v = view_from_object(&pose) * Point3::new(0.1, 0.2, -0.3);
        let via_pose = (pose.transform_point(&Point3::new(0.1, 0.2, -0.3)).coords - pose.isometry.translation.vector) / 0.25;
        assert!((v.coords - via_pose).norm() < 1e-12);
        let back = camera_from_view_point(&v, &Point3::new(0.1, 0.2, 0.9), 0.125);
        assert!((back - pose.transform_point(&Point3::new(0.1, 0.2, -0.3))).norm() < 1e-12);
    }
}
