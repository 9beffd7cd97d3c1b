//! How upright a predicted pose stands, for photographs without a ground-truth pose: the angle
//! between the object's predicted up axis (NOCS `+y`, camera frame) and the up direction a person
//! can read off the photo — the elevation at which the object is seen (0°: from the side, 90°:
//! from straight above; a cup's rim ellipse has minor/major axes ≈ sin(elevation)) and the
//! photo's vertical as gravity's (a level camera: no roll).
//!
//! The elevation is taken along the object's own viewing ray, not the optical axis, so an
//! object far from the image centre is judged as it is seen, and a wrong principal point (a
//! photo cropped off-centre) barely matters.

use nalgebra::{Matrix3, Vector3};

/// How far a pose's up axis is from the expected up direction, degrees.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize)]
pub struct UprightError {
    /// Angle between the predicted up axis and the expected up direction.
    pub angle_to_up_deg: f64,
    /// The elevation the prediction implies: the angle of its up axis towards the camera, out of
    /// the plane across the viewing ray (compare with the expected elevation).
    pub elevation_deg: f64,
    /// The predicted up axis's tilt about the viewing ray away from the image's vertical,
    /// positive counter-clockwise as the photo shows it (right of image-up is negative).
    pub roll_deg: f64,
}

/// The expected up direction in the camera frame (x right, y down, z forward) of an object at
/// `centre_m` seen at `elevation_deg`, the photo's vertical being gravity's. `None` when the ray
/// runs along the image's vertical axis (no image-up direction across it) or `centre_m` is zero.
pub fn expected_up(centre_m: &Vector3<f64>, elevation_deg: f64) -> Option<Vector3<f64>> {
    let (ray, across) = ray_frame(centre_m)?;
    Some(up_across(&ray, &across, elevation_deg))
}

/// The up direction at `elevation_deg` out of the plane across `ray`, towards the viewer.
fn up_across(ray: &Vector3<f64>, across: &Vector3<f64>, elevation_deg: f64) -> Vector3<f64> {
    let e = elevation_deg.to_radians();
    -ray * e.sin() + across * e.cos()
}

/// The unit viewing ray and the unit image-up direction across it.
fn ray_frame(centre_m: &Vector3<f64>) -> Option<(Vector3<f64>, Vector3<f64>)> {
    let ray = centre_m.try_normalize(1e-12)?;
    let image_up = Vector3::new(0.0, -1.0, 0.0);
    let across = (image_up - ray * image_up.dot(&ray)).try_normalize(1e-9)?;
    Some((ray, across))
}

/// The [`UprightError`] of a pose: `rotation` maps object axes to camera axes (its second column
/// is the object's up axis), `centre_m` is the object's centre in the camera frame. `None` as for
/// [`expected_up`], or for a rotation with a zero up column.
pub fn upright_error(rotation: &Matrix3<f64>, centre_m: &Vector3<f64>, expected_elevation_deg: f64) -> Option<UprightError> {
    let (ray, across) = ray_frame(centre_m)?;
    let up = up_across(&ray, &across, expected_elevation_deg);
    let y = rotation.column(1).into_owned().try_normalize(1e-12)?;
    let angle_to_up_deg = y.dot(&up).clamp(-1.0, 1.0).acos().to_degrees();
    let elevation_deg = (-y.dot(&ray)).clamp(-1.0, 1.0).asin().to_degrees();
    // Seen from the camera, counter-clockwise in the photo turns image-up towards image-left:
    // the rotation about -ray (towards the viewer) from `across`.
    let across_y = y - ray * y.dot(&ray);
    let roll_deg = (-ray).dot(&across.cross(&across_y)).atan2(across.dot(&across_y)).to_degrees();
    Some(UprightError { angle_to_up_deg, elevation_deg, roll_deg })
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Rotation3, Unit};
    use rand::{Rng, SeedableRng};

    /// A rotation whose up column is `up` (the other columns any right-handed completion).
    fn with_up(up: Vector3<f64>) -> Matrix3<f64> {
        let y = up.normalize();
        let helper = if y.x.abs() < 0.9 { Vector3::x() } else { Vector3::z() };
        let z = helper.cross(&y).normalize();
        let x = y.cross(&z);
        Matrix3::from_columns(&[x, y, z])
    }

    #[test]
    fn a_level_camera_sees_an_upright_object_on_its_axis_with_image_up_as_up() {
        let up = expected_up(&Vector3::new(0.0, 0.0, 1.0), 0.0).unwrap();
        assert!((up - Vector3::new(0.0, -1.0, 0.0)).norm() < 1e-12);
        let top_down = expected_up(&Vector3::new(0.0, 0.0, 1.0), 90.0).unwrap();
        assert!((top_down - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-12);
        // An object straight above the camera has no image-up across its ray.
        assert!(expected_up(&Vector3::new(0.0, -1.0, 0.0), 10.0).is_none());
        assert!(expected_up(&Vector3::zeros(), 10.0).is_none());
    }

    /// Seeded random objects: an up axis built with a known elevation and roll about its own ray
    /// gives them back, and the angle to up is the rotation between the two.
    #[test]
    fn known_elevations_and_rolls_are_recovered_along_each_objects_ray() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(7);
        for _ in 0..200 {
            let centre = Vector3::new(rng.random_range(-0.4..0.4), rng.random_range(-0.4..0.4), rng.random_range(0.3..2.0));
            let (elevation, roll) = (rng.random_range(-30.0..80.0), rng.random_range(-60.0..60.0));
            let up = expected_up(&centre, elevation).unwrap();
            // Counter-clockwise in the photo: about the axis towards the viewer.
            let towards_viewer = Unit::new_normalize(-centre);
            let y = Rotation3::from_axis_angle(&towards_viewer, f64::to_radians(roll)) * up;
            let e = upright_error(&with_up(y), &centre, elevation).unwrap();
            assert!((e.elevation_deg - elevation).abs() < 1e-9, "{e:?} vs {elevation}");
            assert!((e.roll_deg - roll).abs() < 1e-9, "{e:?} vs {roll}");
            let expected_angle = f64::acos(f64::to_radians(elevation).cos().powi(2) * f64::to_radians(roll).cos() + f64::to_radians(elevation).sin().powi(2)).to_degrees();
            assert!((e.angle_to_up_deg - expected_angle).abs() < 1e-6, "{e:?} vs {expected_angle}");
            // Tilted towards the camera by t: the elevation grows by t, the angle is t.
            let t = rng.random_range(1.0..20.0);
            let away = Unit::new_normalize(up.cross(&-centre));
            let tilted = Rotation3::from_axis_angle(&away, f64::to_radians(t)) * up;
            let e = upright_error(&with_up(tilted), &centre, elevation).unwrap();
            assert!((e.angle_to_up_deg - t).abs() < 1e-9, "{e:?} vs {t}");
            // Past straight above the camera's side of the object, the axis leans away and the
            // roll turns half round; short of it, the tilt changes the elevation only.
            if elevation + t < 85.0 {
                assert!((e.elevation_deg - (elevation + t)).abs() < 1e-9, "{e:?} vs {elevation} + {t}");
                assert!(e.roll_deg.abs() < 1e-9, "{e:?}");
            }
        }
    }

    #[test]
    fn a_roll_to_the_right_in_the_photo_is_negative() {
        // On the axis, level: up axis leaning to image-right (+x) by 10°.
        let y = Vector3::new(f64::to_radians(10.0).sin(), -f64::to_radians(10.0).cos(), 0.0);
        let e = upright_error(&with_up(y), &Vector3::new(0.0, 0.0, 1.0), 0.0).unwrap();
        assert!((e.roll_deg + 10.0).abs() < 1e-9, "{e:?}");
        assert!((e.angle_to_up_deg - 10.0).abs() < 1e-9);
    }
}
