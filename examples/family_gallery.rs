//! One close-up per v2 shape family: a row per category with a column per family
//! (`msos::synth::families`), then rows of clutter kinds (`msos::synth::clutter`), each alone
//! on a plain table in its canonical NOCS orientation (y up, mug handle along +x, camera lens
//! and laptop user along +z), seen from 50° round from +x at 28° elevation; espresso and
//! cappuccino cups stand on their saucer when they come with one. Each cell is captioned with
//! the family or kind and the measure its size range bounds (H height, W width, D diameter,
//! L length) in millimetres. `docs/synth_families.png` shows the sheet.
//!
//! `cargo run --release --example family_gallery -- [OUT.png] [SEED]`

use image::{Rgb, RgbImage};
use msos::geometry::{ImageSize, Intrinsics};
use msos::synth::SynthMesh;
use msos::synth::clutter::{CLUTTER_KINDS, clutter_kind, clutter_size};
use msos::synth::families::{FAMILIES, Measure, family_shape, family_size};
use msos::synth::look::clutter_style;
use msos::synth::material::ObjectStyle;
use msos::synth::render::{RenderConfig, render_frame};
use msos::synth::scene::{Light, Scene, SceneObject, Table};
use msos::synth::texture::{TableStyle, WallStyle};
use nalgebra::{Isometry3, Point3, Rotation3, Similarity3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::SeedableRng;

const COLUMNS: u32 = 6;
const CAPTION_PX: u32 = 11;

/// One thing in a cell: a shape, its metric diagonal, its style and the height its base stands at.
struct Member {
    shape: SynthMesh,
    diagonal_m: f64,
    style: ObjectStyle,
    base_y_m: f64,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args.first().map_or("docs/synth_families.png", String::as_str);
    let seed: u64 = args.get(1).map_or(Ok(11), |s| s.parse())?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (w, h) = (200u32, 150u32);
    let k = Intrinsics::new(240.0, 240.0, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0, Some(ImageSize::new(w, h)))?;
    // No sensor noise: the picture is about shapes, and noise triples the PNG's size.
    let noiseless = RenderConfig { noise_sigma: (0.0, 0.0), ..RenderConfig::default() };

    // Cells: every family, then every clutter kind and a few more draws of the varied ones.
    let mut rows: Vec<Vec<(String, Vec<Member>)>> = Vec::new();
    for (category, families) in FAMILIES {
        let mut row = Vec::new();
        for family in families {
            let s = family_shape(family, &mut rng)?;
            let size = family_size(family).ok_or("family without a size")?;
            let caption = caption(family, size.measure, s.diagonal_m, &s.mesh);
            let mut members = Vec::new();
            let mut base_y_m = 0.0;
            if let Some(saucer) = s.saucer {
                base_y_m = rest_height_m(&saucer.mesh, saucer.diagonal_m, base_radius_m(&s.mesh, s.diagonal_m));
                let style = clutter_style("saucer", &mut rng);
                members.push(Member { shape: saucer.mesh, diagonal_m: saucer.diagonal_m, style, base_y_m: 0.0 });
            }
            let style = ObjectStyle::sample(Some(category), &mut rng);
            members.push(Member { shape: s.mesh, diagonal_m: s.diagonal_m, style, base_y_m });
            row.push((caption, members));
        }
        rows.push(row);
    }
    let extra = ["fruit", "fruit", "plant", "book", "cable"];
    let kinds: Vec<&str> = CLUTTER_KINDS.iter().copied().chain(extra).collect();
    for chunk in kinds.chunks(COLUMNS as usize) {
        let mut row = Vec::new();
        for kind in chunk {
            let c = clutter_kind(kind, &mut rng)?;
            let size = clutter_size(kind).ok_or("kind without a size")?;
            let caption = caption(kind, size.measure, c.diagonal_m, &c.mesh);
            let style = clutter_style(kind, &mut rng);
            row.push((caption, vec![Member { shape: c.mesh, diagonal_m: c.diagonal_m, style, base_y_m: 0.0 }]));
        }
        rows.push(row);
    }

    let cell_h = h + CAPTION_PX;
    let mut sheet =
        RgbImage::from_pixel(COLUMNS * (w + 4) + 4, rows.len() as u32 * (cell_h + 4) + 4, Rgb([255, 255, 255]));
    for (r, row) in rows.into_iter().enumerate() {
        for (c, (caption, members)) in row.into_iter().enumerate() {
            let (x0, y0) = (4 + c as u32 * (w + 4), 4 + r as u32 * (cell_h + 4));
            let frame = render_cell(members, &k, &noiseless, &mut rng)?;
            image::imageops::replace(&mut sheet, &frame, i64::from(x0), i64::from(y0));
            draw_text(&mut sheet, x0 + 2, y0 + h + 2, &caption, Rgb([40, 40, 40]));
        }
    }
    msos::io::png::write_rgb_png(std::path::Path::new(out), &sheet)?;
    println!("wrote {out}");
    Ok(())
}

/// "ESPRESSO CUP H62" and the like.
fn caption(name: &str, measure: Measure, diagonal_m: f64, mesh: &SynthMesh) -> String {
    let letter = match measure {
        Measure::Height => 'H',
        Measure::Width => 'W',
        Measure::Diameter => 'D',
        Measure::Length => 'L',
    };
    format!("{} {letter}{:.0}", name.replace('_', " "), 1000.0 * diagonal_m * measure.of(&mesh.extents))
}

/// The radius of a mesh's lowest ring of vertices, metres.
fn base_radius_m(m: &SynthMesh, diagonal_m: f64) -> f64 {
    let bottom = -m.extents.y / 2.0;
    m.mesh.positions().iter().filter(|p| p.y < bottom + 0.02 * m.extents.y).map(|p| p.x.hypot(p.z)).fold(0.0, f64::max)
        * diagonal_m
}

/// Height above its base of the top of `m` within `radius_m` of its axis, metres.
fn rest_height_m(m: &SynthMesh, diagonal_m: f64, radius_m: f64) -> f64 {
    let top = m
        .mesh
        .positions()
        .iter()
        .filter(|p| p.x.hypot(p.z) * diagonal_m <= radius_m)
        .map(|p| p.y)
        .fold(f64::NEG_INFINITY, f64::max);
    (top + m.extents.y / 2.0) * diagonal_m
}

fn render_cell<R: rand::Rng>(
    members: Vec<Member>,
    k: &Intrinsics,
    config: &RenderConfig,
    rng: &mut R,
) -> Result<RgbImage, Box<dyn std::error::Error>> {
    let mut objects = Vec::new();
    let (mut lo, mut hi) = (Vector3::repeat(f64::INFINITY), Vector3::repeat(f64::NEG_INFINITY));
    for (i, m) in members.into_iter().enumerate() {
        let centre = Vector3::new(0.0, m.base_y_m + m.diagonal_m * m.shape.extents.y / 2.0, 0.0);
        let half = m.shape.extents * (m.diagonal_m / 2.0);
        lo = lo.inf(&(centre - half));
        hi = hi.sup(&(centre + half));
        objects.push(SceneObject {
            instance_id: i as u8 + 1,
            world_from_object: Similarity3::from_parts(
                Translation3::from(centre),
                UnitQuaternion::identity(),
                m.diagonal_m,
            ),
            style: m.style,
            model: "gallery".into(),
            shape: m.shape,
        });
    }
    let centre = Point3::from((lo + hi) / 2.0);
    let radius = (hi - lo).norm() / 2.0;
    let scene = Scene {
        objects,
        table: Table {
            style: TableStyle::Plain { color: [0.78, 0.76, 0.72], seed: 1 },
            half_size_m: (radius * 8.0).max(0.5),
            centre_x_m: 0.0,
            centre_z_m: 0.0,
        },
        wall: WallStyle { top: [0.92, 0.93, 0.95], bottom: [0.7, 0.72, 0.75], stripes: None, seed: 1 },
        light: Light {
            towards_light_in_world: Unit::new_normalize(Vector3::new(0.4, 1.0, 0.6)),
            ambient: 0.4,
            diffuse: 0.65,
            tint: [1.0; 3],
        },
        centre_in_world: centre,
        radius_m: radius,
        look: None,
    };
    // Fit the bounding sphere in the shorter half field of view (0.3125 rad for 150 px at f 240).
    let half_fov = (75.0f64 / 240.0).atan();
    let distance = radius / half_fov.sin() * 1.02;
    let (elevation, azimuth) = (28f64.to_radians(), 50f64.to_radians());
    let eye = centre
        + Vector3::new(elevation.cos() * azimuth.cos(), elevation.sin(), elevation.cos() * azimuth.sin()) * distance;
    let frame = render_frame(&scene, &looking_at(&eye, &centre), k, config, rng)?;
    Ok(frame.color)
}

/// `camera_from_world` for a camera at `eye` looking at `target`, world y up (OpenCV axes).
fn looking_at(eye: &Point3<f64>, target: &Point3<f64>) -> Isometry3<f64> {
    let forward = (target - eye).normalize();
    let right = forward.cross(&Vector3::y()).normalize();
    let down = forward.cross(&right);
    let rotation = Rotation3::from_basis_unchecked(&[right, down, forward]);
    Isometry3::from_parts(Translation3::from(eye.coords), UnitQuaternion::from_rotation_matrix(&rotation)).inverse()
}

/// Draws `text` (upper-cased; letters, digits, space) in a 5×7 bitmap font, 6 px per glyph.
fn draw_text(img: &mut RgbImage, x: u32, y: u32, text: &str, color: Rgb<u8>) {
    for (i, ch) in text.chars().enumerate() {
        let rows = glyph(ch.to_ascii_uppercase());
        for (dy, bits) in rows.iter().enumerate() {
            for dx in 0..5 {
                if bits & (0x10 >> dx) != 0 {
                    let (px, py) = (x + i as u32 * 6 + dx, y + dy as u32);
                    if px < img.width() && py < img.height() {
                        img.put_pixel(px, py, color);
                    }
                }
            }
        }
    }
}

/// A 5×7 glyph, one byte per row (bit 4 = leftmost column).
fn glyph(c: char) -> [u8; 7] {
    match c {
        'A' => [0x0E, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'B' => [0x1E, 0x11, 0x11, 0x1E, 0x11, 0x11, 0x1E],
        'C' => [0x0E, 0x11, 0x10, 0x10, 0x10, 0x11, 0x0E],
        'D' => [0x1E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x1E],
        'E' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x1F],
        'F' => [0x1F, 0x10, 0x10, 0x1E, 0x10, 0x10, 0x10],
        'G' => [0x0E, 0x11, 0x10, 0x17, 0x11, 0x11, 0x0F],
        'H' => [0x11, 0x11, 0x11, 0x1F, 0x11, 0x11, 0x11],
        'I' => [0x0E, 0x04, 0x04, 0x04, 0x04, 0x04, 0x0E],
        'J' => [0x07, 0x02, 0x02, 0x02, 0x02, 0x12, 0x0C],
        'K' => [0x11, 0x12, 0x14, 0x18, 0x14, 0x12, 0x11],
        'L' => [0x10, 0x10, 0x10, 0x10, 0x10, 0x10, 0x1F],
        'M' => [0x11, 0x1B, 0x15, 0x15, 0x11, 0x11, 0x11],
        'N' => [0x11, 0x11, 0x19, 0x15, 0x13, 0x11, 0x11],
        'O' => [0x0E, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'P' => [0x1E, 0x11, 0x11, 0x1E, 0x10, 0x10, 0x10],
        'Q' => [0x0E, 0x11, 0x11, 0x11, 0x15, 0x12, 0x0D],
        'R' => [0x1E, 0x11, 0x11, 0x1E, 0x14, 0x12, 0x11],
        'S' => [0x0F, 0x10, 0x10, 0x0E, 0x01, 0x01, 0x1E],
        'T' => [0x1F, 0x04, 0x04, 0x04, 0x04, 0x04, 0x04],
        'U' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x11, 0x0E],
        'V' => [0x11, 0x11, 0x11, 0x11, 0x11, 0x0A, 0x04],
        'W' => [0x11, 0x11, 0x11, 0x15, 0x15, 0x15, 0x0A],
        'X' => [0x11, 0x11, 0x0A, 0x04, 0x0A, 0x11, 0x11],
        'Y' => [0x11, 0x11, 0x11, 0x0A, 0x04, 0x04, 0x04],
        'Z' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x10, 0x1F],
        '0' => [0x0E, 0x11, 0x13, 0x15, 0x19, 0x11, 0x0E],
        '1' => [0x04, 0x0C, 0x04, 0x04, 0x04, 0x04, 0x0E],
        '2' => [0x0E, 0x11, 0x01, 0x02, 0x04, 0x08, 0x1F],
        '3' => [0x1F, 0x02, 0x04, 0x02, 0x01, 0x11, 0x0E],
        '4' => [0x02, 0x06, 0x0A, 0x12, 0x1F, 0x02, 0x02],
        '5' => [0x1F, 0x10, 0x1E, 0x01, 0x01, 0x11, 0x0E],
        '6' => [0x06, 0x08, 0x10, 0x1E, 0x11, 0x11, 0x0E],
        '7' => [0x1F, 0x01, 0x02, 0x04, 0x08, 0x08, 0x08],
        '8' => [0x0E, 0x11, 0x11, 0x0E, 0x11, 0x11, 0x0E],
        '9' => [0x0E, 0x11, 0x11, 0x0F, 0x01, 0x02, 0x0C],
        _ => [0; 7],
    }
}
