//! COCO instance masks and categories: run-length encodings (compressed and not), polygon
//! rasterisation and the COCO class list — what Detectron2 / MMDetection results files hold.
//!
//! # Run-length encoding (RLE)
//!
//! A mask of `h × w` pixels is read **column-major** (down the first column, then the next) as
//! alternating runs of 0s and 1s, starting with 0s (a mask whose first pixel is set starts with a
//! run of length 0). The runs sum to `h·w`. The *compressed* form (`"counts"` a string) writes each
//! run, from the fourth on as the difference to the run two before, as a little-endian base-32
//! varint of 5-bit groups: character = group + 48, bit `0x20` = more groups follow, bit `0x10` of
//! the last group = negative (sign-extended). This is pycocotools' `rleToString`/`rleFrString`.
//!
//! # Polygons
//!
//! [`polygon_runs`] rasterises one polygon (`[x1, y1, x2, y2, …]`, COCO continuous coordinates:
//! `(0, 0)` is the top-left corner of the top-left pixel) exactly as pycocotools' `frPyObjects`
//! (`rleFrPoly`) does, so a mask made here is the one the COCO evaluation sees. The rule, in
//! words: the vertices are rounded to a grid 5× finer than the pixels, the edges are walked on
//! that grid, and a pixel is inside when its centre `(col + ½, row + ½)` lies inside the walked
//! outline (per column, rows between an odd and the next even boundary crossing). So it is the
//! pixel-centre rule up to the ⅕-pixel rounding of the outline; pixels whose centre lies exactly
//! on a left or top edge are outside, on a right or bottom edge inside. An object with several
//! polygons is their union (pycocotools `merge`). Measured against pycocotools 2.0.11:
//! identical on every test polygon (`tests/data/coco/`), tolerance 0 pixels.
//!
//! The functions here work on values, not files; [`crate::io::detections`] names the file and
//! detection in errors.

use crate::dataset::Category;

/// The 80 COCO "thing" classes with their ids in the 1..=90 id space that COCO annotations and
/// Detectron2 / MMDetection results files use (Detectron2's `COCO_CATEGORIES`, `isthing = 1`).
pub const COCO_CLASSES: [(u16, &str); 80] = [
    (1, "person"), (2, "bicycle"), (3, "car"), (4, "motorcycle"), (5, "airplane"), (6, "bus"), (7, "train"),
    (8, "truck"), (9, "boat"), (10, "traffic light"), (11, "fire hydrant"), (13, "stop sign"),
    (14, "parking meter"), (15, "bench"), (16, "bird"), (17, "cat"), (18, "dog"), (19, "horse"), (20, "sheep"),
    (21, "cow"), (22, "elephant"), (23, "bear"), (24, "zebra"), (25, "giraffe"), (27, "backpack"),
    (28, "umbrella"), (31, "handbag"), (32, "tie"), (33, "suitcase"), (34, "frisbee"), (35, "skis"),
    (36, "snowboard"), (37, "sports ball"), (38, "kite"), (39, "baseball bat"), (40, "baseball glove"),
    (41, "skateboard"), (42, "surfboard"), (43, "tennis racket"), (44, "bottle"), (46, "wine glass"),
    (47, "cup"), (48, "fork"), (49, "knife"), (50, "spoon"), (51, "bowl"), (52, "banana"), (53, "apple"),
    (54, "sandwich"), (55, "orange"), (56, "broccoli"), (57, "carrot"), (58, "hot dog"), (59, "pizza"),
    (60, "donut"), (61, "cake"), (62, "chair"), (63, "couch"), (64, "potted plant"), (65, "bed"),
    (67, "dining table"), (70, "toilet"), (72, "tv"), (73, "laptop"), (74, "mouse"), (75, "remote"),
    (76, "keyboard"), (77, "cell phone"), (78, "microwave"), (79, "oven"), (80, "toaster"), (81, "sink"),
    (82, "refrigerator"), (84, "book"), (85, "clock"), (86, "vase"), (87, "scissors"), (88, "teddy bear"),
    (89, "hair drier"), (90, "toothbrush"),
];

/// The name of a COCO class id (see [`COCO_CLASSES`]).
pub fn coco_class_name(id: u16) -> Option<&'static str> {
    COCO_CLASSES.iter().find(|(i, _)| *i == id).map(|(_, n)| *n)
}

/// What a category name means to msos.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum NamedCategory {
    /// One of the six categories (`cup`, COCO's name for mugs and cups, is a mug).
    Ours(Category),
    /// A COCO class that is none of ours (a COCO-trained detector's `person`): not an object msos
    /// estimates.
    OtherCoco,
    /// Neither.
    Unknown,
}

/// A category name, case and surrounding blanks ignored.
pub fn category_of_name(name: &str) -> NamedCategory {
    let name = name.trim().to_ascii_lowercase();
    if name == "cup" {
        return NamedCategory::Ours(Category::Mug);
    }
    if let Some(category) = Category::ALL.into_iter().find(|c| c.name() == name) {
        return NamedCategory::Ours(category);
    }
    if COCO_CLASSES.iter().any(|(_, n)| *n == name) { NamedCategory::OtherCoco } else { NamedCategory::Unknown }
}

/// Decodes a compressed RLE string (see the module docs) into its runs. Errors: a character
/// outside `'0'..='o'`, a string that ends inside a value, a value beyond 64 bits, a negative or
/// over-long run.
pub fn decode_counts_string(counts: &str) -> Result<Vec<u64>, String> {
    let bytes = counts.as_bytes();
    let mut runs: Vec<u64> = Vec::new();
    let mut p = 0;
    while p < bytes.len() {
        let start = p;
        let (mut value, mut shift, mut more) = (0i64, 0u32, true);
        while more {
            let Some(&byte) = bytes.get(p) else {
                return Err(format!("RLE string ends inside the value that starts at character {start}"));
            };
            if !(48..48 + 64).contains(&byte) {
                return Err(format!("RLE string has {:?} at character {p}; only '0'..='o' occur", char::from(byte)));
            }
            if shift > 60 {
                return Err(format!("RLE string: the value at character {start} is longer than 64 bits"));
            }
            let group = i64::from(byte - 48);
            value |= (group & 0x1f) << shift;
            more = group & 0x20 != 0;
            shift += 5;
            p += 1;
            if !more && group & 0x10 != 0 && shift < 64 {
                value |= -1i64 << shift;
            }
        }
        // From the fourth run on, values are differences to the run two before (pycocotools).
        if runs.len() > 2 {
            let base = i64::try_from(runs[runs.len() - 2]).map_err(|_| "RLE run too long".to_owned())?;
            value = value.checked_add(base).ok_or_else(|| format!("RLE string: run {} overflows", runs.len()))?;
        }
        let run = u64::try_from(value).map_err(|_| format!("RLE string: run {} is negative ({value})", runs.len()))?;
        runs.push(run);
    }
    Ok(runs)
}

/// Encodes runs as a compressed RLE string, as pycocotools does.
pub fn encode_counts_string(runs: &[u64]) -> String {
    let mut out = String::new();
    for (i, &run) in runs.iter().enumerate() {
        // Runs of a real mask are at most h·w < 2^63; saturate rather than wrap for others.
        let mut x = i64::try_from(run).unwrap_or(i64::MAX);
        if i > 2 {
            x -= i64::try_from(runs[i - 2]).unwrap_or(i64::MAX);
        }
        let mut more = true;
        while more {
            let mut group = (x & 0x1f) as u8;
            x >>= 5;
            more = if group & 0x10 != 0 { x != -1 } else { x != 0 };
            if more {
                group |= 0x20;
            }
            out.push(char::from(group + 48));
        }
    }
    out
}

/// The row-major mask (`true` = object) of runs over an `height × width` image, column-major.
/// Errors when the runs do not sum to `height · width`.
pub fn mask_from_runs(runs: &[u64], height: u32, width: u32) -> Result<Vec<bool>, String> {
    let (h, w) = (height as usize, width as usize);
    let area = h * w;
    let total = runs.iter().try_fold(0u64, |acc, &r| acc.checked_add(r));
    if total != Some(area as u64) {
        let shown = total.map_or_else(|| "more than 2^64".to_owned(), |t| t.to_string());
        return Err(format!("the RLE runs sum to {shown} pixels, but a {height}x{width} (h x w) mask has {area}"));
    }
    let mut mask = vec![false; area];
    let mut k = 0usize;
    for (i, &run) in runs.iter().enumerate() {
        let run = run as usize;
        if i % 2 == 1 {
            for column_major in k..k + run {
                let (col, row) = (column_major / h, column_major % h);
                mask[row * w + col] = true;
            }
        }
        k += run;
    }
    Ok(mask)
}

/// The column-major runs of a row-major mask (the first run counts 0s).
pub fn runs_from_mask(mask: &[bool], height: u32, width: u32) -> Vec<u64> {
    let (h, w) = (height as usize, width as usize);
    let mut runs = Vec::new();
    let (mut current, mut length) = (false, 0u64);
    for col in 0..w {
        for row in 0..h {
            let value = mask.get(row * w + col).copied().unwrap_or(false);
            if value != current {
                runs.push(length);
                current = value;
                length = 0;
            }
            length += 1;
        }
    }
    runs.push(length);
    runs
}

/// The runs of one polygon `[x1, y1, x2, y2, …]` over an `height × width` image, bit for bit
/// those of pycocotools' `rleFrPoly` (see the module docs for the rule). Fails on fewer than 3
/// points, an odd count, a non-finite number, or a vertex more than four image sizes outside the
/// image (x outside `[−4w, 5w]`, y outside `[−4h, 5h]`): the outline is walked point by point on
/// a 5× grid, so a far vertex would make that walk huge for no pixel.
pub fn polygon_runs(xy: &[f64], height: u32, width: u32) -> Result<Vec<u64>, String> {
    const SCALE: f64 = 5.0;
    if xy.len() < 6 || !xy.len().is_multiple_of(2) {
        return Err(format!("{} numbers; a polygon is at least 3 points [x1, y1, x2, y2, x3, y3, …]", xy.len()));
    }
    let (wf, hf) = (f64::from(width), f64::from(height));
    if let Some(k) = (0..xy.len() / 2).find(|&k| !(-4.0 * wf..=5.0 * wf).contains(&xy[2 * k]) || !(-4.0 * hf..=5.0 * hf).contains(&xy[2 * k + 1])) {
        return Err(format!("vertex ({}, {}) lies more than four image sizes outside the {width}x{height} image (or is not finite)", xy[2 * k], xy[2 * k + 1]));
    }
    let (h, w) = (i64::from(height), i64::from(width));
    let k = xy.len() / 2;
    // Vertices on the 5× grid; `as i64` truncates toward zero like C's `(int)` cast.
    let mut x: Vec<i64> = (0..k).map(|j| (SCALE * xy[2 * j] + 0.5) as i64).collect();
    let mut y: Vec<i64> = (0..k).map(|j| (SCALE * xy[2 * j + 1] + 0.5) as i64).collect();
    x.push(x[0]);
    y.push(y[0]);
    // Every grid point along the outline, each edge walked along its longer axis.
    let (mut u, mut v): (Vec<i64>, Vec<i64>) = (Vec::new(), Vec::new());
    for j in 0..k {
        let (mut xs, mut xe, mut ys, mut ye) = (x[j], x[j + 1], y[j], y[j + 1]);
        let (dx, dy) = ((xe - xs).abs(), (ys - ye).abs());
        let flip = (dx >= dy && xs > xe) || (dx < dy && ys > ye);
        if flip {
            std::mem::swap(&mut xs, &mut xe);
            std::mem::swap(&mut ys, &mut ye);
        }
        if dx >= dy {
            // dx = dy = 0 (a repeated vertex): pycocotools divides 0 by 0 here; the one point it
            // makes lies between points of the same column and never becomes a crossing.
            let s = if dx == 0 { 0.0 } else { (ye - ys) as f64 / dx as f64 };
            for d in 0..=dx {
                let t = if flip { dx - d } else { d };
                u.push(t + xs);
                v.push((ys as f64 + s * t as f64 + 0.5) as i64);
            }
        } else {
            let s = (xe - xs) as f64 / dy as f64;
            for d in 0..=dy {
                let t = if flip { dy - d } else { d };
                v.push(t + ys);
                u.push((xs as f64 + s * t as f64 + 0.5) as i64);
            }
        }
    }
    // Where the outline crosses a pixel-centre column: the first row below the crossing.
    let mut boundaries: Vec<i64> = Vec::new();
    for j in 1..u.len() {
        if u[j] == u[j - 1] {
            continue;
        }
        let xd = (if u[j] < u[j - 1] { u[j] } else { u[j] - 1 }) as f64;
        let xd = (xd + 0.5) / SCALE - 0.5;
        if xd.floor() != xd || xd < 0.0 || xd > (w - 1) as f64 {
            continue;
        }
        let yd = (if v[j] < v[j - 1] { v[j] } else { v[j - 1] }) as f64;
        let yd = ((yd + 0.5) / SCALE - 0.5).clamp(0.0, h as f64).ceil();
        boundaries.push(xd as i64 * h + yd as i64);
    }
    boundaries.push(h * w);
    boundaries.sort_unstable();
    // Boundaries → run lengths; two boundaries at one place cancel (their runs merge).
    let mut previous = 0;
    for b in boundaries.iter_mut() {
        let at = *b;
        *b -= previous;
        previous = at;
    }
    let mut runs: Vec<u64> = vec![boundaries[0] as u64];
    let mut j = 1;
    while j < boundaries.len() {
        if boundaries[j] > 0 {
            runs.push(boundaries[j] as u64);
            j += 1;
        } else {
            j += 1;
            if j < boundaries.len() {
                if let Some(last) = runs.last_mut() {
                    *last += boundaries[j] as u64;
                }
                j += 1;
            }
        }
    }
    Ok(runs)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coco_ids_of_our_classes_and_names() {
        assert_eq!(COCO_CLASSES.len(), 80);
        assert_eq!(coco_class_name(44), Some("bottle"));
        assert_eq!(coco_class_name(47), Some("cup"));
        assert_eq!(coco_class_name(51), Some("bowl"));
        assert_eq!(coco_class_name(73), Some("laptop"));
        assert_eq!(coco_class_name(63), Some("couch"));
        assert_eq!(coco_class_name(12), None);
        assert_eq!(category_of_name(" Cup "), NamedCategory::Ours(Category::Mug));
        assert_eq!(category_of_name("laptop"), NamedCategory::Ours(Category::Laptop));
        assert_eq!(category_of_name("camera"), NamedCategory::Ours(Category::Camera));
        assert_eq!(category_of_name("person"), NamedCategory::OtherCoco);
        assert_eq!(category_of_name("teapot"), NamedCategory::Unknown);
    }

    #[test]
    fn runs_round_trip_through_masks_and_strings() {
        // 3x4 (h x w) mask, row-major; column-major it reads 0,1,1 | 0,0,0 | 1,1,1 | 1,0,0.
        let mask = [false, false, true, true, true, false, true, false, true, false, true, false];
        let runs = runs_from_mask(&mask, 3, 4);
        assert_eq!(runs, vec![1, 2, 3, 4, 2]);
        assert_eq!(mask_from_runs(&runs, 3, 4).unwrap(), mask.to_vec());
        let text = encode_counts_string(&runs);
        assert_eq!(decode_counts_string(&text).unwrap(), runs);
        // A mask starting with a set pixel starts with a 0-run; big runs and negative deltas.
        for runs in [vec![0, 12], vec![0, 5, 300_000, 7, 2], vec![1_000_000, 3, 20, 1, 0, 9]] {
            assert_eq!(decode_counts_string(&encode_counts_string(&runs)).unwrap(), runs);
        }
        assert!(mask_from_runs(&[1, 2], 3, 4).unwrap_err().contains("sum to 3"));
    }

    #[test]
    fn malformed_strings_are_errors_not_panics() {
        assert!(decode_counts_string("a b").unwrap_err().contains("' '"));
        assert!(decode_counts_string("1~").unwrap_err().contains("'~'"));
        // 'P' = 32 + 48: "more groups follow", then the string ends.
        assert!(decode_counts_string("P").unwrap_err().contains("ends inside"));
        assert!(decode_counts_string(&"P".repeat(20)).unwrap_err().contains("64 bits"));
        // 'O' = 31 + 48: a single group with the sign bit: -1.
        assert!(decode_counts_string("O").unwrap_err().contains("negative"));
        assert_eq!(decode_counts_string("").unwrap(), Vec::<u64>::new());
    }

    #[test]
    fn polygon_square_covers_the_pixels_whose_centres_it_holds() {
        // The square [2.5, 7.5]²: pixel centres c + ½ in (2.5, 7.5] → columns and rows 3..=7.
        let runs = polygon_runs(&[2.5, 2.5, 7.5, 2.5, 7.5, 7.5, 2.5, 7.5], 10, 10).unwrap();
        let mask = mask_from_runs(&runs, 10, 10).unwrap();
        let expected: Vec<bool> = (0..100).map(|k| (3..=7).contains(&(k % 10)) && (3..=7).contains(&(k / 10))).collect();
        assert_eq!(mask, expected);
        // Degenerate outlines: repeated points, a line; no panic, no pixel.
        assert_eq!(polygon_runs(&[3.0, 3.0, 3.0, 3.0, 3.0, 3.0], 10, 10).unwrap(), vec![100]);
        assert_eq!(polygon_runs(&[0.0, 0.0, 10.0, 0.0, 20.0, 0.0], 10, 30).unwrap(), vec![300]);
        // Beyond the image: clipped.
        assert_eq!(polygon_runs(&[-10.0, -10.0, 700.0, -10.0, 700.0, 500.0, -10.0, 500.0], 480, 640).unwrap(), vec![0, 307_200]);
    }
}
