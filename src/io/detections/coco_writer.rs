//! COCO results files as `msos detect` writes them: the array format of [`super`]'s module docs
//! (Detectron2's), one entry per detection, masks as compressed RLE, so that pycocotools'
//! `loadRes` and `msos predict --detections` read them back.

use serde::Serialize;

use crate::dataset::Category;
use crate::io::coco::{encode_counts_string, runs_from_mask};

use super::CategoryIds;

/// One detection to write.
#[derive(Debug, Clone, Copy)]
pub struct CocoResultEntry<'a> {
    pub image_id: &'a str,
    pub category: Category,
    pub score: f32,
    /// `[x_min, y_min, x_max, y_max]`, inclusive pixel box (see the module docs of [`super`]).
    pub bbox: [f64; 4],
    /// Row-major, `width × height`.
    pub mask: &'a [bool],
    pub width: u32,
    pub height: u32,
}

#[derive(Serialize)]
struct Segmentation {
    size: [u32; 2],
    counts: String,
}

#[derive(Serialize)]
struct Entry<'a> {
    image_id: &'a str,
    category_id: u16,
    bbox: [f64; 4],
    score: f32,
    segmentation: Segmentation,
    area: usize,
}

/// The COCO id of a category, `None` for camera and can (COCO has no such class).
pub fn coco_category_id(category: Category) -> Option<u16> {
    match category {
        Category::Bottle => Some(44),
        Category::Bowl => Some(51),
        Category::Laptop => Some(73),
        Category::Mug => Some(47),
        Category::Camera | Category::Can => None,
    }
}

/// The results file's bytes (a JSON array, one entry per line) and the number of detections left
/// out because `ids` is [`CategoryIds::Coco`] and their category has no COCO class.
pub fn coco_results_json(entries: &[CocoResultEntry], ids: CategoryIds) -> (Vec<u8>, usize) {
    let mut lines = Vec::with_capacity(entries.len());
    let mut left_out = 0;
    for e in entries {
        let category_id = match ids {
            CategoryIds::Nocs => u16::from(e.category.class_id()),
            CategoryIds::Coco => match coco_category_id(e.category) {
                Some(id) => id,
                None => {
                    left_out += 1;
                    continue;
                }
            },
        };
        let [x0, y0, x1, y1] = e.bbox;
        let entry = Entry {
            image_id: e.image_id,
            category_id,
            bbox: [x0, y0, x1 - x0 + 1.0, y1 - y0 + 1.0],
            score: e.score,
            segmentation: Segmentation { size: [e.height, e.width], counts: encode_counts_string(&runs_from_mask(e.mask, e.height, e.width)) },
            area: e.mask.iter().filter(|m| **m).count(),
        };
        lines.push(serde_json::to_string(&entry).expect("plain data serialises"));
    }
    let text = if lines.is_empty() { "[]\n".to_owned() } else { format!("[\n{}\n]\n", lines.join(",\n")) };
    (text.into_bytes(), left_out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::detections::{read_detections, DetectionOptions};

    #[test]
    fn written_results_read_back_identically() {
        let (w, h) = (7u32, 5u32);
        let mut mug = vec![false; 35];
        for (x, y) in [(1, 1), (2, 1), (2, 2), (3, 2), (3, 3)] {
            mug[y * 7 + x] = true;
        }
        let mut can = vec![false; 35];
        can[4 * 7 + 6] = true;
        let entries = [
            CocoResultEntry { image_id: "a.png", category: Category::Mug, score: 0.75, bbox: [1.0, 1.0, 3.0, 3.0], mask: &mug, width: w, height: h },
            CocoResultEntry { image_id: "a.png", category: Category::Can, score: 0.5, bbox: [6.0, 4.0, 6.0, 4.0], mask: &can, width: w, height: h },
        ];
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("r.json");
        let (bytes, left_out) = coco_results_json(&entries, CategoryIds::Nocs);
        assert_eq!(left_out, 0);
        std::fs::write(&path, bytes).unwrap();
        let read = read_detections(&path, w, h, &DetectionOptions::default()).unwrap();
        assert_eq!(read.detections.len(), 2);
        for (got, want) in read.detections.iter().zip(&entries) {
            assert_eq!(got.category, want.category);
            assert_eq!(got.score, want.score);
            assert_eq!(got.bbox, want.bbox);
            assert_eq!(got.mask, want.mask);
        }
        // COCO ids: the can has no COCO class and is left out, the mug is COCO's cup.
        let (bytes, left_out) = coco_results_json(&entries, CategoryIds::Coco);
        assert_eq!(left_out, 1);
        std::fs::write(&path, bytes).unwrap();
        let options = DetectionOptions { category_ids: CategoryIds::Coco, ..DetectionOptions::default() };
        let read = read_detections(&path, w, h, &options).unwrap();
        assert_eq!(read.detections.len(), 1);
        assert_eq!(read.detections[0].category, Category::Mug);
        assert_eq!(read.detections[0].mask, mug);
        let (bytes, _) = coco_results_json(&[], CategoryIds::Nocs);
        assert_eq!(bytes, b"[]\n");
    }
}
