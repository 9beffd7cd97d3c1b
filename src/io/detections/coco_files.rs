//! The COCO detection formats: results arrays (Detectron2, MMDetection) and annotation files
//! (the module docs of [`super`] describe both, the category ids and how the image is chosen).

use super::*;

/// An image id as COCO files write it (an integer, or a string in some tools).
#[derive(Debug, Clone, Deserialize)]
#[serde(untagged)]
enum ImageId {
    Int(i64),
    Text(String),
}

impl ImageId {
    fn key(&self) -> String {
        match self {
            Self::Int(id) => id.to_string(),
            Self::Text(id) => id.clone(),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct CocoEntry {
    #[serde(default)]
    image_id: Option<ImageId>,
    #[serde(default)]
    category_id: Option<i64>,
    #[serde(default)]
    category: Option<String>,
    #[serde(default)]
    bbox: Option<[f64; 4]>,
    #[serde(default)]
    score: Option<f64>,
    #[serde(default)]
    segmentation: Option<Value>,
    #[serde(default)]
    file_name: Option<String>,
    // Written by COCO tools; accepted, not used.
    #[serde(default, rename = "id")]
    _id: Option<IgnoredAny>,
    #[serde(default, rename = "area")]
    _area: Option<IgnoredAny>,
    #[serde(default, rename = "iscrowd")]
    _iscrowd: Option<IgnoredAny>,
}

#[derive(Deserialize)]
struct CocoAnnotationFile {
    #[serde(default)]
    images: Vec<CocoImage>,
    annotations: Vec<Value>,
    #[serde(default)]
    categories: Option<Vec<CocoCategory>>,
}

#[derive(Deserialize)]
struct CocoImage {
    id: ImageId,
    #[serde(default)]
    file_name: Option<String>,
    #[serde(default)]
    width: Option<u32>,
    #[serde(default)]
    height: Option<u32>,
}

#[derive(Deserialize)]
struct CocoCategory {
    id: i64,
    name: String,
}

/// How the `category_id`s of a file are resolved.
enum IdTable {
    Mode(CategoryIds),
    /// The file's own `categories`: id → name.
    Names(HashMap<i64, String>),
}

fn parse_entries(values: Vec<Value>, path: &Path) -> Result<Vec<CocoEntry>, IoError> {
    values
        .into_iter()
        .enumerate()
        .map(|(index, value)| {
            serde_json::from_value::<CocoEntry>(value).map_err(|err| IoError::Invalid {
                path: path.to_path_buf(),
                message: format!(
                    "detection {index}: {err} (a COCO detection has image_id, category_id or category, bbox [x, y, w, h], score, segmentation)"
                ),
            })
        })
        .collect()
}


pub(super) fn read_coco_results(value: Value, path: &Path, image: ImageSpec, options: &DetectionOptions) -> Result<DetectionsRead, IoError> {
    let Value::Array(values) = value else {
        return Err(IoError::Invalid { path: path.to_path_buf(), message: "COCO results must be a JSON array".into() });
    };
    let entries = parse_entries(values, path)?;
    if let Some(index) = entries.iter().position(|e| e.image_id.is_none())
        && entries.iter().any(|e| e.image_id.is_some())
    {
        return Err(IoError::Invalid { path: path.to_path_buf(), message: format!("detection {index} has no image_id, but others do") });
    }
    let mut ids = ImageNames::default();
    for entry in &entries {
        if let Some(id) = &entry.image_id {
            ids.add(id.key(), entry.file_name.clone());
        }
    }
    let selected = ids.select(path, options)?;
    let table = IdTable::Mode(options.category_ids);
    let mut read = DetectionsRead { format: DetectionsFormat::CocoResults, image_id: selected.clone(), detections: Vec::new(), skipped: Vec::new() };
    for (index, entry) in entries.into_iter().enumerate() {
        if selected.is_some() && entry.image_id.as_ref().map(ImageId::key) != selected {
            continue;
        }
        add_entry(&mut read, index, entry, &table, path, image)?;
    }
    Ok(read)
}

pub(super) fn read_coco_annotations(value: Value, path: &Path, image: ImageSpec, options: &DetectionOptions) -> Result<DetectionsRead, IoError> {
    let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message };
    let file: CocoAnnotationFile = serde_json::from_value(value).map_err(|err| {
        invalid(format!("not a COCO annotation file ({err}); expected {{\"images\": [{{\"id\", \"file_name\"}}], \"annotations\": [...], \"categories\": [{{\"id\", \"name\"}}]}}"))
    })?;
    let entries = parse_entries(file.annotations, path)?;
    let mut ids = ImageNames::default();
    for listed in &file.images {
        ids.add(listed.id.key(), listed.file_name.clone());
    }
    for (index, entry) in entries.iter().enumerate() {
        match &entry.image_id {
            Some(id) => ids.add(id.key(), entry.file_name.clone()),
            None => return Err(invalid(format!("detection {index} has no image_id"))),
        }
    }
    let selected = ids.select(path, options)?;
    if let Some(listed) = file.images.iter().find(|i| Some(i.id.key()) == selected)
        && let (Some(w), Some(h)) = (listed.width, listed.height)
        && (w, h) != (image.width, image.height)
    {
        return Err(invalid(format!("image {} is {w}x{h} in the file but the image is {}x{}", listed.id.key(), image.width, image.height)));
    }
    let table = match file.categories {
        Some(categories) => IdTable::Names(categories.into_iter().map(|c| (c.id, c.name)).collect()),
        None => IdTable::Mode(options.category_ids),
    };
    let mut read = DetectionsRead { format: DetectionsFormat::CocoAnnotations, image_id: selected.clone(), detections: Vec::new(), skipped: Vec::new() };
    for (index, entry) in entries.into_iter().enumerate() {
        if entry.image_id.as_ref().map(ImageId::key) != selected {
            continue;
        }
        add_entry(&mut read, index, entry, &table, path, image)?;
    }
    Ok(read)
}

/// The distinct image ids of a COCO file, in file order, each with the names it goes by (the
/// id itself and any file names given for it).
#[derive(Default)]
struct ImageNames {
    ids: Vec<(String, Vec<String>)>,
}

impl ImageNames {
    fn add(&mut self, id: String, file_name: Option<String>) {
        let position = match self.ids.iter().position(|(k, _)| *k == id) {
            Some(position) => position,
            None => {
                self.ids.push((id.clone(), vec![id]));
                self.ids.len() - 1
            }
        };
        if let Some(name) = file_name {
            self.ids[position].1.push(name);
        }
    }

    fn listed(&self) -> String {
        const SHOWN: usize = 10;
        let mut text: Vec<String> = self.ids.iter().take(SHOWN).map(|(k, _)| k.clone()).collect();
        if self.ids.len() > SHOWN {
            text.push(format!("… ({} in all)", self.ids.len()));
        }
        text.join(", ")
    }

    /// The image to read (see the module docs, *Which image*); `None` when the file names none.
    fn select(&self, path: &Path, options: &DetectionOptions) -> Result<Option<String>, IoError> {
        let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message };
        if let Some(wanted) = &options.image_id {
            if self.ids.iter().any(|(k, _)| k == wanted) {
                return Ok(Some(wanted.clone()));
            }
            return Err(invalid(format!("no image with image_id {wanted:?} (image ids in the file: {})", self.listed())));
        }
        match self.ids.as_slice() {
            [] => return Ok(None),
            [(only, _)] => return Ok(Some(only.clone())),
            _ => {}
        }
        let file = options.image_file_name.as_deref().unwrap_or("");
        let named: Vec<&String> =
            self.ids.iter().filter(|(_, names)| !file.is_empty() && names.iter().any(|n| same_image_name(n, file))).map(|(k, _)| k).collect();
        match named.as_slice() {
            [one] => Ok(Some((*one).clone())),
            [] => Err(invalid(format!(
                "holds detections of {} images (image ids {}) and none is named like the image {file:?}; choose one with --image-id",
                self.ids.len(),
                self.listed()
            ))),
            many => Err(invalid(format!(
                "several images are named like {file:?} (image ids {}); choose one with --image-id",
                many.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
            ))),
        }
    }
}

/// Whether a name in a COCO file (a `file_name` or a string image id) names the image file:
/// the same file name, or the same stem (`color` for `color.png`).
fn same_image_name(name: &str, image_file: &str) -> bool {
    let (name, image_file) = (Path::new(name), Path::new(image_file));
    let stem = |p: &Path| p.file_stem().map(|s| s.to_os_string());
    name.file_name().is_some() && (name.file_name() == image_file.file_name() || stem(name) == stem(image_file))
}

/// A category as resolved: what it means, how the file wrote it, and its name (for skips).
struct Resolved {
    named: NamedCategory,
    label: CategoryLabel,
    class: String,
}

fn resolve_id(id: i64, table: &IdTable) -> Result<Resolved, String> {
    match table {
        IdTable::Mode(CategoryIds::Nocs) => {
            let category = u8::try_from(id).ok().and_then(Category::from_class_id).ok_or_else(|| {
                format!("category_id {id} is not a NOCS class id (1 bottle, 2 bowl, 3 camera, 4 can, 5 laptop, 6 mug); for COCO's ids use --category-ids coco")
            })?;
            Ok(Resolved { named: NamedCategory::Ours(category), label: CategoryLabel::Id(category.class_id()), class: category.name().into() })
        }
        IdTable::Mode(CategoryIds::Coco) => {
            let coco = u16::try_from(id).ok().and_then(|i| coco_class_name(i).map(|n| (i, n)));
            let (id, name) = coco.ok_or_else(|| format!("category_id {id} is not a COCO class id (44 bottle, 47 cup, 51 bowl, 73 laptop, …)"))?;
            Ok(Resolved { named: category_of_name(name), label: CategoryLabel::CocoId(id), class: name.into() })
        }
        IdTable::Names(names) => {
            let name = names.get(&id).ok_or_else(|| format!("category_id {id} is not in the file's categories"))?;
            Ok(Resolved { named: category_of_name(name), label: CategoryLabel::Name(name.clone()), class: name.clone() })
        }
    }
}

fn add_entry(read: &mut DetectionsRead, index: usize, entry: CocoEntry, table: &IdTable, path: &Path, image: ImageSpec) -> Result<(), IoError> {
    let invalid = |message: String| IoError::Invalid { path: path.to_path_buf(), message: format!("detection {index}: {message}") };
    let resolved = match (entry.category_id, &entry.category) {
        (Some(_), Some(_)) => return Err(invalid("has both category_id and category; give one".into())),
        (None, None) => return Err(invalid("has no category_id or category".into())),
        (Some(id), None) => resolve_id(id, table).map_err(invalid)?,
        (None, Some(name)) => Resolved { named: category_of_name(name), label: CategoryLabel::Name(name.clone()), class: name.clone() },
    };
    let category = match resolved.named {
        NamedCategory::Ours(category) => category,
        NamedCategory::OtherCoco => {
            read.skipped.push(SkippedDetection { index, class: resolved.class });
            return Ok(());
        }
        NamedCategory::Unknown => {
            return Err(invalid(format!(
                "unknown category {} (bottle, bowl, camera, can, laptop, mug, cup, or another COCO class name)",
                resolved.label
            )));
        }
    };
    let score = entry.score.unwrap_or(1.0);
    if !(score.is_finite() && (0.0..=1.0).contains(&score)) {
        return Err(invalid(format!("score {score} is not a confidence in [0, 1]")));
    }
    let Some(segmentation) = &entry.segmentation else {
        return Err(invalid("has no segmentation (msos needs each object's mask: RLE or polygons)".into()));
    };
    let mask = decode_segmentation(segmentation, image).map_err(invalid)?;
    let bbox = match entry.bbox {
        Some(bbox) => inclusive_box(bbox, image).map_err(invalid)?,
        None => tight_box(&mask, image.width).ok_or_else(|| invalid("segmentation covers no pixel".into()))?,
    };
    if !mask.iter().any(|&m| m) {
        return Err(invalid("segmentation covers no pixel (empty mask)".into()));
    }
    read.detections.push(DetectionInput { category, label: resolved.label, score: score as f32, bbox, mask, mask_path: path.to_path_buf() });
    Ok(())
}

/// COCO `[x, y, w, h]` (corner-origin continuous coordinates) → our inclusive pixel box
/// `[x, y, x + w − 1, y + h − 1]` (see the module docs).
fn inclusive_box(bbox: [f64; 4], image: ImageSpec) -> Result<[f64; 4], String> {
    let [x, y, w, h] = bbox;
    if !bbox.iter().all(|v| v.is_finite()) || w <= 0.0 || h <= 0.0 {
        return Err(format!("bbox {bbox:?} is not [x, y, w, h] with w, h > 0"));
    }
    let (width, height) = (f64::from(image.width), f64::from(image.height));
    if x + w <= 0.0 || y + h <= 0.0 || x >= width || y >= height {
        return Err(format!("bbox [x, y, w, h] = {bbox:?} lies outside the {}x{} image", image.width, image.height));
    }
    Ok([x, y, x + w - 1.0, y + h - 1.0])
}

/// The tight inclusive box of a row-major mask.
fn tight_box(mask: &[bool], width: u32) -> Option<[f64; 4]> {
    let w = width as usize;
    let mut bounds: Option<[usize; 4]> = None;
    for (k, _) in mask.iter().enumerate().filter(|(_, m)| **m) {
        let (col, row) = (k % w, k / w);
        bounds = Some(match bounds {
            None => [col, row, col, row],
            Some([x0, y0, x1, y1]) => [x0.min(col), y0.min(row), x1.max(col), y1.max(row)],
        });
    }
    bounds.map(|b| b.map(|v| v as f64))
}

/// A COCO `segmentation` (RLE of either kind, or polygons) → the row-major mask.
fn decode_segmentation(segmentation: &Value, image: ImageSpec) -> Result<Vec<bool>, String> {
    let (width, height) = (image.width, image.height);
    match segmentation {
        Value::Object(rle) => {
            if let Some(key) = rle.keys().find(|k| *k != "size" && *k != "counts") {
                return Err(format!("RLE segmentation has an unknown key {key:?} (expected \"size\" and \"counts\")"));
            }
            let size = rle.get("size").ok_or("RLE segmentation has no \"size\": [h, w]")?;
            let size: [u64; 2] = serde_json::from_value(size.clone()).map_err(|_| format!("RLE \"size\" {size} is not [h, w]"))?;
            if size != [u64::from(height), u64::from(width)] {
                return Err(format!(
                    "segmentation size [h, w] = [{}, {}] but the image is {width}x{height} (h = {height}, w = {width})",
                    size[0], size[1]
                ));
            }
            let runs = match rle.get("counts") {
                Some(Value::String(text)) => decode_counts_string(text).map_err(|err| format!("bad RLE: {err}"))?,
                Some(Value::Array(items)) => items
                    .iter()
                    .enumerate()
                    .map(|(i, v)| v.as_u64().ok_or_else(|| format!("uncompressed RLE count {i} ({v}) is not a non-negative integer")))
                    .collect::<Result<_, _>>()?,
                Some(other) => return Err(format!("RLE \"counts\" {other} is neither a string (compressed) nor a list of integers")),
                None => return Err("RLE segmentation has no \"counts\"".into()),
            };
            mask_from_runs(&runs, height, width).map_err(|err| format!("bad RLE: {err}"))
        }
        Value::Array(polygons) => {
            if polygons.is_empty() {
                return Err("empty segmentation (no polygon)".into());
            }
            let mut mask = vec![false; width as usize * height as usize];
            for (p, polygon) in polygons.iter().enumerate() {
                let Some(items) = polygon.as_array() else {
                    return Err("polygons must be a list of lists [[x1, y1, x2, y2, …], …]".into());
                };
                let xy: Vec<f64> = items
                    .iter()
                    .map(|v| v.as_f64().filter(|f| f.is_finite()).ok_or_else(|| format!("polygon {p}: {v} is not a number")))
                    .collect::<Result<_, _>>()?;
                let runs = polygon_runs(&xy, height, width).map_err(|problem| format!("polygon {p}: {problem}"))?;
                let part = mask_from_runs(&runs, height, width)?;
                for (m, q) in mask.iter_mut().zip(part) {
                    *m |= q;
                }
            }
            Ok(mask)
        }
        other => Err(format!("segmentation {} is neither RLE {{\"size\", \"counts\"}} nor polygons [[x1, y1, …], …]", short(other))),
    }
}

fn short(value: &Value) -> String {
    let text = value.to_string();
    if text.chars().count() > 40 { format!("{}…", text.chars().take(40).collect::<String>()) } else { text }
}

