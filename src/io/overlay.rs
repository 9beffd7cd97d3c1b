//! The overlay image of `msos predict`: the photo with each detection's mask tinted in its
//! class colour, a filled square of that colour at the box's top-left corner (the class key; no
//! text, so no font is needed), and for every posed object its projected 3D box (12 edges, class
//! colour) and object axes (x red, y green, z blue, from the box centre, each half the largest
//! extent long). Objects without a pose get their 2D box outlined in grey.
//!
//! Lines are drawn with Bresenham's algorithm after clipping to the image (Liang–Barsky), so a
//! box far outside the image costs nothing; an edge with an end behind the camera
//! (`z ≤ 1 cm`) is skipped rather than drawn wrapped around. Lines and keys grow with the image
//! ([`stroke_scale`]: ×1 up to about 1500 px on the longer side, ×4 for a 12 MP photo), so they
//! stay visible when a phone photo is shown reduced.

use image::RgbImage;
use nalgebra::{Point2, Point3, Similarity3, Vector3};

use crate::geometry::boxes::box_corners;
use crate::geometry::Intrinsics;

/// Weight of the class colour in a tinted mask pixel.
const TINT: f32 = 0.45;
/// Side of the class-key square at stroke scale 1, pixels.
const KEY_SIDE: i64 = 9;
/// Longer image side per unit of stroke scale, pixels.
const PIXELS_PER_STROKE: f64 = 1000.0;

/// How much thicker than at 640 × 480 the overlay's lines and keys are drawn: the longer side
/// over [`PIXELS_PER_STROKE`], rounded, at least 1.
pub fn stroke_scale(width: u32, height: u32) -> i64 {
    ((f64::from(width.max(height)) / PIXELS_PER_STROKE).round() as i64).max(1)
}
/// Grey of the outline of an object without a pose.
const GREY: [u8; 3] = [160, 160, 160];

/// The pose of a drawn object.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverlayPose {
    pub camera_from_object: Similarity3<f64>,
    /// Unit-diagonal extents (the metric box is `s · extents`).
    pub extents: Vector3<f64>,
}

/// One detection to draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct OverlayObject<'a> {
    /// Row-major, image size.
    pub mask: &'a [bool],
    pub color: [u8; 3],
    /// `[x_min, y_min, x_max, y_max]`, inclusive pixels.
    pub bbox: [f64; 4],
    pub pose: Option<OverlayPose>,
}

/// Draws the overlay (see the module docs) on a copy of `photo`.
pub fn draw_overlay(photo: &RgbImage, intrinsics: &Intrinsics, objects: &[OverlayObject<'_>]) -> RgbImage {
    let mut image = photo.clone();
    let pixels = image.width() as usize * image.height() as usize;
    for object in objects {
        if object.mask.len() != pixels {
            continue;
        }
        for (pixel, _) in image.pixels_mut().zip(object.mask).filter(|(_, m)| **m) {
            for c in 0..3 {
                pixel[c] = (f32::from(pixel[c]) * (1.0 - TINT) + f32::from(object.color[c]) * TINT).round() as u8;
            }
        }
    }
    for object in objects {
        match &object.pose {
            Some(pose) => draw_pose(&mut image, intrinsics, pose, object.color),
            None => {
                let [x0, y0, x1, y1] = object.bbox;
                let corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)].map(|(x, y)| Point2::new(x, y));
                for i in 0..4 {
                    draw_line(&mut image, corners[i], corners[(i + 1) % 4], GREY);
                }
            }
        }
        draw_key(&mut image, object.bbox, object.color);
    }
    image
}

fn draw_pose(image: &mut RgbImage, intrinsics: &Intrinsics, pose: &OverlayPose, color: [u8; 3]) {
    let to_camera = |p: &Point3<f64>| pose.camera_from_object.transform_point(p);
    let corners = box_corners(&pose.extents).map(|c| to_camera(&c));
    // Corners differing in exactly one sign bit share an edge (see `box_corners`).
    for a in 0..8usize {
        for bit in [1usize, 2, 4] {
            let b = a ^ bit;
            if a < b {
                draw_segment(image, intrinsics, &corners[a], &corners[b], color);
            }
        }
    }
    let half = pose.extents.max() / 2.0;
    let origin = to_camera(&Point3::origin());
    let axes = [(Vector3::x(), [230, 30, 30]), (Vector3::y(), [30, 200, 30]), (Vector3::z(), [40, 80, 240])];
    for (axis, axis_color) in axes {
        draw_segment(image, intrinsics, &origin, &to_camera(&Point3::from(axis * half)), axis_color);
    }
}

/// A camera-frame segment, projected; skipped when an end is behind `z = 1 cm`.
fn draw_segment(image: &mut RgbImage, intrinsics: &Intrinsics, a: &Point3<f64>, b: &Point3<f64>, color: [u8; 3]) {
    if a.z <= 0.01 || b.z <= 0.01 {
        return;
    }
    if let (Some(pa), Some(pb)) = (intrinsics.project(a), intrinsics.project(b)) {
        draw_line(image, pa, pb, color);
    }
}

/// The class key: a filled square with a black rim at the box's top-left corner, kept inside
/// the image.
fn draw_key(image: &mut RgbImage, bbox: [f64; 4], color: [u8; 3]) {
    let (w, h) = (i64::from(image.width()), i64::from(image.height()));
    let scale = stroke_scale(image.width(), image.height());
    let side = KEY_SIDE * scale;
    if w < side || h < side || !bbox.iter().all(|v| v.is_finite()) {
        return;
    }
    let x0 = (bbox[0].round() as i64).clamp(0, w - side);
    let y0 = (bbox[1].round() as i64).clamp(0, h - side);
    for dy in 0..side {
        for dx in 0..side {
            let rim = dx < scale || dy < scale || dx >= side - scale || dy >= side - scale;
            image.put_pixel((x0 + dx) as u32, (y0 + dy) as u32, image::Rgb(if rim { [0, 0, 0] } else { color }));
        }
    }
}

/// Draws a line between image points (pixel-centre coordinates), clipped to the image: 2 pixels
/// wide (each point and its right and lower neighbours), or a square brush `2·k` pixels wide at
/// [`stroke_scale`] `k > 1`.
pub fn draw_line(image: &mut RgbImage, a: Point2<f64>, b: Point2<f64>, color: [u8; 3]) {
    let (w, h) = (image.width(), image.height());
    let scale = stroke_scale(w, h);
    if w == 0 || h == 0 {
        return;
    }
    let Some((a, b)) = clip_segment(a, b, f64::from(w) - 1.0, f64::from(h) - 1.0) else { return };
    let (mut x, mut y) = (a.x.round() as i64, a.y.round() as i64);
    let (x1, y1) = (b.x.round() as i64, b.y.round() as i64);
    let (dx, dy) = ((x1 - x).abs(), -(y1 - y).abs());
    let (sx, sy) = (if x < x1 { 1 } else { -1 }, if y < y1 { 1 } else { -1 });
    let mut err = dx + dy;
    let mut put = |px: i64, py: i64| {
        if px >= 0 && py >= 0 && px < i64::from(w) && py < i64::from(h) {
            image.put_pixel(px as u32, py as u32, image::Rgb(color));
        }
    };
    let mut plot = |x: i64, y: i64| {
        if scale == 1 {
            for (px, py) in [(x, y), (x + 1, y), (x, y + 1)] {
                put(px, py);
            }
        } else {
            for py in y + 1 - scale..=y + scale {
                for px in x + 1 - scale..=x + scale {
                    put(px, py);
                }
            }
        }
    };
    loop {
        plot(x, y);
        if x == x1 && y == y1 {
            break;
        }
        let e2 = 2 * err;
        if e2 >= dy {
            err += dy;
            x += sx;
        }
        if e2 <= dx {
            err += dx;
            y += sy;
        }
    }
}

/// Liang–Barsky clipping of segment `a → b` to `[0, x_max] × [0, y_max]`; `None` when it misses
/// (or is not finite).
fn clip_segment(a: Point2<f64>, b: Point2<f64>, x_max: f64, y_max: f64) -> Option<(Point2<f64>, Point2<f64>)> {
    if ![a.x, a.y, b.x, b.y].iter().all(|v| v.is_finite()) {
        return None;
    }
    let d = b - a;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-d.x, a.x), (d.x, x_max - a.x), (-d.y, a.y), (d.y, y_max - a.y)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let t = q / p;
            if p < 0.0 {
                t0 = t0.max(t);
            } else {
                t1 = t1.min(t);
            }
        }
    }
    (t0 <= t1).then(|| (a + d * t0, a + d * t1))
}

#[cfg(test)]
mod tests {
    use nalgebra::{Translation3, UnitQuaternion};

    use super::*;

    fn count(image: &RgbImage, color: [u8; 3]) -> usize {
        image.pixels().filter(|p| p.0 == color).count()
    }

    #[test]
    fn lines_are_clipped_and_connect_their_ends() {
        let mut image = RgbImage::new(20, 10);
        draw_line(&mut image, Point2::new(2.0, 3.0), Point2::new(12.0, 3.0), [255, 0, 0]);
        // 11 pixels on row 3, doubled to the right and below: 12 on row 3, 11 on row 4.
        assert_eq!(count(&image, [255, 0, 0]), 23);
        assert_eq!(image.get_pixel(2, 3).0, [255, 0, 0]);
        assert_eq!(image.get_pixel(12, 3).0, [255, 0, 0]);
        // A line from far outside to far outside across the image draws only inside pixels.
        let mut image = RgbImage::new(20, 10);
        draw_line(&mut image, Point2::new(-1e9, 5.0), Point2::new(1e9, 5.0), [0, 255, 0]);
        assert_eq!(count(&image, [0, 255, 0]), 40);
        // Lines that miss the image, or are not finite, draw nothing.
        let mut image = RgbImage::new(20, 10);
        draw_line(&mut image, Point2::new(-5.0, -5.0), Point2::new(-1.0, 30.0), [0, 0, 255]);
        draw_line(&mut image, Point2::new(f64::NAN, 1.0), Point2::new(3.0, 3.0), [0, 0, 255]);
        assert_eq!(count(&image, [0, 0, 255]), 0);
    }

    #[test]
    fn strokes_grow_with_the_image() {
        assert_eq!((stroke_scale(640, 480), stroke_scale(1920, 1080), stroke_scale(4032, 3024)), (1, 2, 4));
        let mut image = RgbImage::new(4032, 3024);
        draw_line(&mut image, Point2::new(100.0, 100.0), Point2::new(200.0, 100.0), [255, 0, 0]);
        // 101 points, each an 8 × 8 square: 108 columns by 8 rows.
        assert_eq!(count(&image, [255, 0, 0]), 108 * 8);
        let mut image = RgbImage::new(4032, 3024);
        draw_key(&mut image, [10.0, 10.0, 50.0, 50.0], [0, 0, 255]);
        assert_eq!(count(&image, [0, 0, 255]), 28 * 28, "36 px square, 4 px black rim");
    }

    #[test]
    fn masks_are_tinted_and_posed_boxes_drawn_inside_their_projection() {
        let k = Intrinsics::new(100.0, 100.0, 31.5, 31.5, None).unwrap();
        let photo = RgbImage::from_pixel(64, 64, image::Rgb([100, 100, 100]));
        let mut mask = vec![false; 64 * 64];
        mask[40 * 64 + 5] = true;
        let pose = OverlayPose {
            camera_from_object: Similarity3::from_parts(Translation3::new(0.0, 0.0, 1.0), UnitQuaternion::identity(), 0.2),
            extents: Vector3::new(1.0, 1.0, 1.0) / 3f64.sqrt(),
        };
        let objects = [OverlayObject { mask: &mask, color: [200, 0, 0], bbox: [20.0, 20.0, 40.0, 40.0], pose: Some(pose) }];
        let out = draw_overlay(&photo, &k, &objects);
        let tinted = [(100.0 * 0.55 + 200.0 * 0.45f32).round() as u8, 55, 55];
        assert_eq!(out.get_pixel(5, 40).0, tinted);
        // The box's front face (z = 1 − 0.058) projects to about ±6.1 px around the centre.
        assert_eq!(out.get_pixel(31, 38).0, [200, 0, 0], "bottom edge of the front face");
        assert_eq!(out.get_pixel(5, 5).0, [100, 100, 100], "far from the box nothing changes");
        // The x axis runs right from the centre in red.
        assert_eq!(out.get_pixel(34, 32).0, [230, 30, 30]);
        // The class key sits at the box's top-left corner.
        assert_eq!(out.get_pixel(24, 24).0, [200, 0, 0]);
    }
}
