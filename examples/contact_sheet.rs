//! Renders a few synthetic frames and lays out, per row at half resolution, a v1 frame's colour,
//! then a v2 frame's colour, NOCS coord, mask and depth: `docs/synth_contact_sheet.png`, the
//! picture of what `msos synth` makes (v2 beside v1).
//!
//! `cargo run --release --example contact_sheet -- [OUT.png] [SEED] [ROWS] [PHOTOS_DIR]`
//! (the shipped sheet: `docs/synth_contact_sheet.png 2021 4 work/photos`, the bank of
//! `scripts/photo_bank/build.sh`).

use image::{Rgb, RgbImage};
use msos::geometry::Intrinsics;
use msos::synth::generate::{SynthConfig, SynthStyle, make_frame, make_scene};
use msos::synth::photos::{PhotoBank, PhotoBankConfig};
use msos::synth::render::{MASK_BACKGROUND, RenderedFrame};

const PALETTE: [[u8; 3]; 8] = [
    [230, 25, 75],
    [60, 180, 75],
    [255, 225, 25],
    [0, 130, 200],
    [245, 130, 48],
    [145, 30, 180],
    [70, 240, 240],
    [240, 50, 230],
];

/// 2×2 box downsampling of a per-pixel colour function.
fn half(width: u32, height: u32, pixel: impl Fn(u32, u32) -> [u8; 3]) -> RgbImage {
    RgbImage::from_fn(width / 2, height / 2, |x, y| {
        let mut acc = [0u32; 3];
        for (dx, dy) in [(0, 0), (1, 0), (0, 1), (1, 1)] {
            let p = pixel(2 * x + dx, 2 * y + dy);
            for c in 0..3 {
                acc[c] += u32::from(p[c]);
            }
        }
        Rgb(acc.map(|v| ((v + 2) / 4) as u8))
    })
}

fn panels(frame: &RenderedFrame) -> [RgbImage; 4] {
    let (w, h) = frame.color.dimensions();
    let color = half(w, h, |x, y| frame.color.get_pixel(x, y).0);
    let coord = half(w, h, |x, y| frame.coord.get_pixel(x, y).0);
    let mask = half(w, h, |x, y| match frame.mask.get_pixel(x, y).0[0] {
        MASK_BACKGROUND => [20, 20, 20],
        id => PALETTE[(id as usize - 1) % PALETTE.len()],
    });
    // Colour range: the objects' depths plus a margin, so they stand out from the table.
    let object_depths: Vec<u16> = frame
        .depth_mm
        .as_raw()
        .iter()
        .zip(frame.mask.as_raw())
        .filter(|&(&d, &m)| d > 0 && m != MASK_BACKGROUND)
        .map(|(&d, _)| d)
        .collect();
    let lo = f32::from(object_depths.iter().copied().min().unwrap_or(0));
    let hi = f32::from(object_depths.iter().copied().max().unwrap_or(1));
    let (lo, hi) = (lo - 0.15 * (hi - lo) - 20.0, hi + 0.15 * (hi - lo) + 20.0);
    let depth = half(w, h, |x, y| {
        let d = frame.depth_mm.get_pixel(x, y).0[0];
        if d == 0 {
            return [0, 0, 0];
        }
        let t = ((f32::from(d) - lo) / (hi - lo)).clamp(0.0, 1.0);
        // Near = warm, far = cool.
        [(255.0 * (1.0 - t)) as u8, (200.0 * (1.0 - (2.0 * t - 1.0).abs())) as u8 + 40, (255.0 * t) as u8]
    });
    [color, coord, mask, depth]
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args.first().map_or("docs/synth_contact_sheet.png", String::as_str);
    let seed: u64 = args.get(1).map_or(Ok(2021), |s| s.parse())?;
    let rows: u32 = args.get(2).map_or(Ok(4), |s| s.parse())?;
    let photos = match args.get(3) {
        Some(dir) => Some(std::sync::Arc::new(PhotoBank::load(std::path::Path::new(dir), &PhotoBankConfig::default())?)),
        None => None,
    };
    let v1 = SynthConfig::new(rows, 1, seed, "val", Intrinsics::camera25()).with_style(SynthStyle::V1);
    let config = SynthConfig { photos, ..SynthConfig::new(rows, 1, seed, "val", Intrinsics::real275()) };
    let (w, h) = (320, 240);
    let mut sheet = RgbImage::from_pixel(5 * w + 6 * 4, rows * h + (rows + 1) * 4, Rgb([255, 255, 255]));
    for row in 0..rows {
        let old = make_frame(&v1, &make_scene(&v1, row)?, row, 0)?;
        let scene = make_scene(&config, row)?;
        let frame = make_frame(&config, &scene, row, 0)?;
        let [v1_color, ..] = panels(&old);
        let row_panels = std::iter::once(v1_color).chain(panels(&frame));
        for (col, panel) in row_panels.enumerate() {
            image::imageops::replace(
                &mut sheet,
                &panel,
                i64::from(4 + col as u32 * (w + 4)),
                i64::from(4 + row * (h + 4)),
            );
        }
        let names: Vec<String> = frame
            .instances
            .iter()
            .map(|i| format!("{}:{}", i.instance_id, i.model.splitn(4, '_').nth(3).unwrap_or("?")))
            .collect();
        println!("row {row}: {}", names.join(" "));
    }
    msos::io::png::write_rgb_png(std::path::Path::new(out), &sheet)?;
    println!("wrote {out}");
    Ok(())
}
