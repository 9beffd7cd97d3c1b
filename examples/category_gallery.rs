//! One close-up per procedural shape: every category (and distractors) in a few random
//! variants, each alone on a table. `docs/synth_categories.png` shows the variation.
//!
//! `cargo run --release --example category_gallery -- [OUT.png] [SEED] [VARIANTS]`

use image::{Rgb, RgbImage};
use msos::dataset::Category;
use msos::geometry::{ImageSize, Intrinsics};
use msos::synth::material::ObjectStyle;
use msos::synth::render::{RenderConfig, render_frame};
use msos::synth::scene::{Light, Scene, SceneObject, Table, ViewConfig, sample_view};
use msos::synth::shape;
use msos::synth::texture::{TableStyle, WallStyle};
use nalgebra::{Point3, Similarity3, Translation3, Unit, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args.first().map_or("docs/synth_categories.png", String::as_str);
    let seed: u64 = args.get(1).map_or(Ok(7), |s| s.parse())?;
    let variants: u32 = args.get(2).map_or(Ok(4), |s| s.parse())?;
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let (w, h) = (200u32, 150u32);
    let k = Intrinsics::new(217.0, 217.0, (w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0, Some(ImageSize::new(w, h)))?;
    // No sensor noise: the picture is about shapes, and noise triples the PNG's size.
    let noiseless = RenderConfig { noise_sigma: (0.0, 0.0), ..RenderConfig::default() };
    let kinds: Vec<Option<Category>> = Category::ALL.iter().copied().map(Some).chain([None]).collect();
    let mut sheet =
        RgbImage::from_pixel(variants * (w + 4) + 4, kinds.len() as u32 * (h + 4) + 4, Rgb([255, 255, 255]));
    for (row, kind) in kinds.iter().enumerate() {
        for col in 0..variants {
            let mesh = shape(*kind, &mut rng)?;
            let diagonal = 0.25;
            let half_height = diagonal * mesh.extents.y / 2.0;
            let object = SceneObject {
                instance_id: 1,
                world_from_object: Similarity3::from_parts(
                    Translation3::new(0.0, half_height, 0.0),
                    UnitQuaternion::from_axis_angle(&Vector3::y_axis(), rng.random_range(-2.0..-1.0)),
                    diagonal,
                ),
                style: ObjectStyle::sample(*kind, &mut rng),
                model: "gallery".into(),
                shape: mesh,
            };
            let scene = Scene {
                objects: vec![object],
                table: Table {
                    style: TableStyle::sample(&mut rng),
                    half_size_m: 1.0,
                    centre_x_m: 0.0,
                    centre_z_m: 0.0,
                },
                wall: WallStyle::sample(&mut rng),
                light: Light {
                    towards_light_in_world: Unit::new_normalize(Vector3::new(0.5, 1.0, 0.3)),
                    ambient: 0.35,
                    diffuse: 0.7,
                    tint: [1.0; 3],
                },
                centre_in_world: Point3::new(0.0, half_height, 0.0),
                look: None,
                radius_m: diagonal / 2.0,
            };
            let view = ViewConfig { elevation_deg: (25.0, 40.0), distance_m: (0.5, 0.5), max_roll_deg: 0.0 };
            let camera_from_world = sample_view(&scene, &k, &view, &mut rng)?;
            let frame = render_frame(&scene, &camera_from_world, &k, &noiseless, &mut rng)?;
            image::imageops::replace(
                &mut sheet,
                &frame.color,
                i64::from(4 + col * (w + 4)),
                (4 + row as u32 * (h + 4)).into(),
            );
        }
    }
    msos::io::png::write_rgb_png(std::path::Path::new(out), &sheet)?;
    println!("wrote {out}");
    Ok(())
}
