//! PNG curves of an [`EvalResult`], the figures the NOCS paper popularised: AP against the 3D
//! IoU threshold, against the rotation limit (translation ignored) and against the translation
//! limit (rotation ignored), one line per class plus the mean.
//!
//! Drawn with plotters into an RGB buffer and encoded with `image`. Text needs a TrueType font,
//! loaded at run time: `$MSOS_FONT` if set, else DejaVu Sans / Liberation Sans / any `.ttf` under
//! the system font folders. No font → a clear error, no picture.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{EvalError, EvalResult, MEAN_ROW, ROW_NAMES};
use crate::io::atomic::write_atomic;

/// Size of each picture.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct PlotConfig {
    /// Width and height of one panel in pixels; the combined figure is three panels wide.
    pub panel_size: (u32, u32),
}

impl Default for PlotConfig {
    fn default() -> Self {
        Self { panel_size: (800, 600) }
    }
}

/// The files written.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlotResult {
    pub files: Vec<PathBuf>,
}

/// Line colours of the six classes (the "tab10" palette); the mean is black.
const CLASS_COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

/// One panel: x values, one y series per row (NaN = no point), labels.
struct Panel {
    title: String,
    /// Where the legend goes: where the curves leave room.
    legend: SeriesLabelPosition,
    x_label: &'static str,
    x: Vec<f64>,
    rows: Vec<Vec<f64>>,
}

/// Writes `ap_iou.png`, `ap_rotation.png`, `ap_translation.png` and the three side by side in
/// `ap_curves.png` into `dir` (created if missing).
pub fn write_plots(result: &EvalResult, dir: &Path, config: &PlotConfig) -> Result<PlotResult, EvalError> {
    load_font()?;
    std::fs::create_dir_all(dir).map_err(|source| EvalError::Write { path: dir.to_path_buf(), source })?;
    let panels = panels(result);
    let names = ["ap_iou.png", "ap_rotation.png", "ap_translation.png"];
    let mut files = Vec::new();
    for (panel, name) in panels.iter().zip(names) {
        let path = dir.join(name);
        render(&path, config.panel_size, |area| draw_panel(area, panel, true))?;
        files.push(path);
    }
    let (w, h) = config.panel_size;
    let path = dir.join("ap_curves.png");
    render(&path, (3 * w, h), |area| {
        // One legend for the three panels, in the last one.
        for (k, (cell, panel)) in area.split_evenly((1, 3)).iter().zip(&panels).enumerate() {
            draw_panel(cell, panel, k == 2)?;
        }
        Ok(())
    })?;
    files.push(path);
    Ok(PlotResult { files })
}

fn panels(result: &EvalResult) -> [Panel; 3] {
    let c = &result.config;
    let mode = c.iou_mode.name();
    let (n_deg, n_shift) = (c.degree_thresholds.len(), c.shift_thresholds_cm.len());
    // The sentinels (360°, 100 cm) mean "ignored": the rotation curve uses the ignored-translation
    // column and leaves the 360° point out, and the other way round.
    let ignored = |list: &[f64], sentinel: f64| list.iter().position(|&t| t == sentinel).unwrap_or(list.len().saturating_sub(1));
    let (deg_all, cm_all) = (ignored(&c.degree_thresholds, 360.0), ignored(&c.shift_thresholds_cm, 100.0));
    let deg_idx: Vec<usize> = (0..n_deg).filter(|&d| d != deg_all || n_deg == 1).collect();
    let cm_idx: Vec<usize> = (0..n_shift).filter(|&s| s != cm_all || n_shift == 1).collect();
    let iou = Panel {
        title: format!("AP vs 3D IoU threshold ({mode} IoU)"),
        legend: SeriesLabelPosition::LowerLeft,
        x_label: "3D IoU threshold (%)",
        x: c.iou_thresholds.iter().map(|t| 100.0 * t).collect(),
        rows: result.iou_aps.clone(),
    };
    let rotation = Panel {
        title: format!("AP vs rotation error, any translation ({mode} IoU)"),
        legend: SeriesLabelPosition::LowerRight,
        x_label: "rotation error threshold (degrees)",
        x: deg_idx.iter().map(|&d| c.degree_thresholds[d]).collect(),
        rows: (0..=MEAN_ROW).map(|r| deg_idx.iter().map(|&d| result.pose_ap(r, d, cm_all)).collect()).collect(),
    };
    let translation = Panel {
        title: format!("AP vs translation error, any rotation ({mode} IoU)"),
        legend: SeriesLabelPosition::LowerRight,
        x_label: "translation error threshold (cm)",
        x: cm_idx.iter().map(|&s| c.shift_thresholds_cm[s]).collect(),
        rows: (0..=MEAN_ROW).map(|r| cm_idx.iter().map(|&s| result.pose_ap(r, deg_all, s)).collect()).collect(),
    };
    [iou, rotation, translation]
}

type Area<'a> = DrawingArea<BitMapBackend<'a>, Shift>;
type DrawResult = Result<(), String>;

fn render(path: &Path, (w, h): (u32, u32), draw: impl FnOnce(&Area<'_>) -> DrawResult) -> Result<(), EvalError> {
    let plot_error = |message: String| EvalError::Plot { path: path.to_path_buf(), message };
    let mut buffer = vec![255u8; w as usize * h as usize * 3];
    {
        let area = BitMapBackend::with_buffer(&mut buffer, (w, h)).into_drawing_area();
        area.fill(&WHITE).map_err(|e| plot_error(e.to_string()))?;
        draw(&area).map_err(plot_error)?;
        area.present().map_err(|e| plot_error(e.to_string()))?;
    }
    let image = image::RgbImage::from_raw(w, h, buffer).ok_or_else(|| plot_error("buffer size mismatch".into()))?;
    let mut png = Vec::new();
    image
        .write_to(&mut std::io::Cursor::new(&mut png), image::ImageFormat::Png)
        .map_err(|e| plot_error(format!("PNG encoding failed: {e}")))?;
    write_atomic(path, &png).map_err(|source| EvalError::Write { path: path.to_path_buf(), source })
}

fn draw_panel(area: &Area<'_>, panel: &Panel, legend: bool) -> DrawResult {
    let err = |e: DrawingAreaErrorKind<_>| e.to_string();
    let x_min = panel.x.iter().copied().fold(f64::INFINITY, f64::min);
    let x_max = panel.x.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let x_range = if x_max > x_min { x_min..x_max } else { x_min - 1.0..x_min + 1.0 };
    let (w, _) = area.dim_in_pixel();
    let font = |size: u32| ("sans-serif", (size * w / 800).max(10));
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, font(24))
        .margin(14)
        .x_label_area_size(50 * w / 800)
        .y_label_area_size(60 * w / 800)
        .build_cartesian_2d(x_range, 0.0..101.0)
        .map_err(err)?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label)
        .y_desc("AP (%)")
        .label_style(font(15))
        .axis_desc_style(font(17))
        .x_label_formatter(&|x| format_tick(*x))
        .y_label_formatter(&|y| format_tick(*y))
        .light_line_style(TRANSPARENT)
        .bold_line_style(RGBColor(225, 225, 225))
        .draw()
        .map_err(err)?;
    for (row, values) in panel.rows.iter().enumerate() {
        let (colour, width) = if row == MEAN_ROW { (BLACK, 3) } else { (CLASS_COLOURS[row], 2) };
        let style = ShapeStyle::from(colour).stroke_width(width);
        let undefined = values.iter().all(|v| v.is_nan());
        let label = if undefined { format!("{} (undefined)", ROW_NAMES[row]) } else { ROW_NAMES[row].to_string() };
        // A NaN (undefined AP) breaks the line.
        let mut first = true;
        for run in segments(&panel.x, values) {
            let series = chart.draw_series(LineSeries::new(run, style)).map_err(err)?;
            if first {
                series.label(label.clone()).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
                first = false;
            }
        }
        if first {
            // Nothing to draw: keep the class in the legend, saying why it has no line.
            let series = chart.draw_series(std::iter::empty::<PathElement<(f64, f64)>>()).map_err(err)?;
            series.label(label).legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 24, y)], style));
        }
    }
    if !legend {
        return Ok(());
    }
    chart
        .configure_series_labels()
        .position(panel.legend.clone())
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(160, 160, 160))
        .label_font(font(15))
        .draw()
        .map_err(err)?;
    Ok(())
}

/// Tick labels without needless decimals: 10, 2.5.
fn format_tick(value: f64) -> String {
    if (value - value.round()).abs() < 1e-9 { format!("{value:.0}") } else { format!("{value:.1}") }
}

/// Runs of consecutive defined points, in percent.
fn segments(x: &[f64], values: &[f64]) -> Vec<Vec<(f64, f64)>> {
    let mut runs = vec![Vec::new()];
    for (&xi, &v) in x.iter().zip(values) {
        if v.is_nan() {
            if runs.last().is_some_and(|r| !r.is_empty()) {
                runs.push(Vec::new());
            }
        } else if let Some(run) = runs.last_mut() {
            run.push((xi, 100.0 * v));
        }
    }
    runs.retain(|r| !r.is_empty());
    runs
}

/// Registers a system font as plotters' "sans-serif" once per process.
fn load_font() -> Result<(), EvalError> {
    static FONT: OnceLock<Result<(), String>> = OnceLock::new();
    FONT.get_or_init(|| {
        let path = find_font().ok_or_else(|| {
            "no TrueType font found: set MSOS_FONT to a .ttf file or install one (e.g. fonts-dejavu-core)".to_string()
        })?;
        let bytes = std::fs::read(&path).map_err(|e| format!("cannot read font {}: {e}", path.display()))?;
        // plotters keeps fonts for the whole process and wants them 'static; loaded once.
        let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
        plotters::style::register_font("sans-serif", FontStyle::Normal, bytes)
            .map_err(|_| format!("{} is not a usable TrueType font", path.display()))
    })
    .clone()
    .map_err(|message| EvalError::Plot { path: PathBuf::from("(font)"), message })
}

fn find_font() -> Option<PathBuf> {
    if let Some(path) = std::env::var_os("MSOS_FONT") {
        return Some(PathBuf::from(path));
    }
    let known = [
        "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/TTF/DejaVuSans.ttf",
        "/usr/share/fonts/dejavu/DejaVuSans.ttf",
        "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
        "/Library/Fonts/Arial.ttf",
        "/System/Library/Fonts/Supplemental/Arial.ttf",
        "C:\\Windows\\Fonts\\arial.ttf",
    ];
    if let Some(path) = known.iter().map(PathBuf::from).find(|p| p.is_file()) {
        return Some(path);
    }
    ["/usr/share/fonts", "/usr/local/share/fonts"].iter().find_map(|root| find_ttf(Path::new(root), 4))
}

/// The first `.ttf` below `dir` (depth-limited), preferring sans-serif faces.
fn find_ttf(dir: &Path, depth: usize) -> Option<PathBuf> {
    let mut entries: Vec<PathBuf> = std::fs::read_dir(dir).ok()?.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    let is_ttf = |p: &PathBuf| p.extension().is_some_and(|e| e.eq_ignore_ascii_case("ttf"));
    let sans = entries.iter().find(|p| is_ttf(p) && p.to_string_lossy().contains("Sans")).cloned();
    sans.or_else(|| entries.iter().find(|p| is_ttf(p)).cloned()).or_else(|| {
        if depth == 0 {
            return None;
        }
        entries.iter().filter(|p| p.is_dir()).find_map(|p| find_ttf(p, depth - 1))
    })
}
