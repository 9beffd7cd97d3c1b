//! `<stem>.html`, the page to look at one prediction in a browser: the overlay, a 3D view of the
//! scene and the per-object table, in one self-contained file (no network, no sibling file
//! needed).
//!
//! The 3D view is three.js (MIT, its licence in `assets/viewer/LICENSE-three.txt`), its glTF
//! loader and orbit controls, bundled by esbuild into one classic script (`scripts/viewer/`,
//! `npm run build` writes `assets/viewer/three-msos.min.js`) and our `assets/viewer/viewer.js`.
//! What the page embeds:
//!
//! * the record (`<stem>.json`'s text) in a `<script type="application/json" id="msos-record">`;
//! * the scene `.glb` (base64, `id="msos-scene-glb"`), read by three.js's `GLTFLoader`: the page
//!   shows exactly the meshes written beside it;
//! * a reduced JPEG of the photo (the backdrop plane of the 3D view, drawn at its depth through
//!   the intrinsics) and of the overlay (the full-resolution PNG is linked).
//!
//! The 3D view is in the camera frame of the record (OpenCV: x right, y down, z forward), turned
//! for three.js (y up, looking down −z) by `diag(1, −1, −1)`; the camera is drawn at the origin
//! as its frustum. The boxes are each ok object's `RT` applied to its `scales` box. The table is
//! plain HTML (no script needed to read it). When the scene has rendered, the page sets
//! `document.body.dataset.viewer = "ready"` (tests and screenshots wait for it), or `"error"`
//! with the reason in `#view3d`.

use std::fmt::Write as _;

use base64::engine::general_purpose::STANDARD as BASE64;
use base64::Engine as _;

use super::prediction::{ObjectRecord, PredictionFile, StatusRecord};

/// three.js with the glTF loader and orbit controls, as one classic script (global `MSOS_THREE`).
const THREE_BUNDLE: &str = include_str!("../../assets/viewer/three-msos.min.js");
/// The viewer: builds the 3D view from the embedded record, scene and backdrop.
const VIEWER_JS: &str = include_str!("../../assets/viewer/viewer.js");
const STYLE: &str = include_str!("../../assets/viewer/page.css");

/// What one page shows.
#[derive(Debug, Clone, Copy)]
pub struct ScenePage<'a> {
    pub record: &'a PredictionFile,
    /// `<stem>.json`'s text (embedded as is, for the viewer and for whoever saves the page).
    pub record_json: &'a str,
    /// The scene `.glb`.
    pub scene_glb: &'a [u8],
    /// The photo as a JPEG (the 3D view's backdrop); any size, the viewer scales it.
    pub backdrop_jpeg: &'a [u8],
    /// The overlay as a JPEG, for display.
    pub overlay_jpeg: &'a [u8],
}

/// Text for an HTML element or a double-quoted attribute.
pub fn escape_html(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&#39;"),
            c => out.push(c),
        }
    }
    out
}

/// Text for the inside of a `<script>` element: no `</script` (nor `<!--`) can end or upset it.
/// JSON stays JSON (`\u003c` is `<` in a JSON string); JavaScript source stays the same program
/// as long as `<` only occurs in strings, regular expressions and comparisons, where `\x3c` and a
/// space do the same (the bundle is checked by the page test in a real browser).
fn script_text(text: &str, json: bool) -> String {
    if json {
        text.replace('<', "\\u003c")
    } else {
        text.replace("</script", "<\\/script").replace("<!--", "<\\!--")
    }
}

fn fmt_opt(value: Option<f64>, digits: usize) -> String {
    value.map_or_else(|| "—".to_owned(), |v| format!("{v:.digits$}"))
}

fn object_row(object: &ObjectRecord) -> String {
    let status = match object.status {
        StatusRecord::Ok => "ok".to_owned(),
        StatusRecord::Failed => format!(
            "failed at {}: {}",
            object.failed_stage.as_deref().unwrap_or("?"),
            object.reason.as_deref().unwrap_or("no reason recorded")
        ),
    };
    let size = object.size_m.map_or_else(|| "—".to_owned(), |[x, y, z]| format!("{x:.3} × {y:.3} × {z:.3}"));
    let center = object.center_m.map_or_else(|| "—".to_owned(), |[x, y, z]| format!("({x:.3}, {y:.3}, {z:.3})"));
    let rgb_od = match (object.rgb_od.requested, object.rgb_od.applied) {
        (false, _) => "—".to_owned(),
        (true, true) => format!(
            "applied: {} → {} m",
            fmt_opt(object.rgb_od.depth_before_m, 3),
            fmt_opt(object.rgb_od.depth_after_m, 3)
        ),
        (true, false) => format!("not applied: {}", object.rgb_od.reason.as_deref().unwrap_or("no reason recorded")),
    };
    let class = if object.status == StatusRecord::Ok { "ok" } else { "failed" };
    format!(
        "<tr class=\"{class}\"><td>{}</td><td>{}</td><td>{:.2}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>\n",
        object.index,
        escape_html(&object.category),
        object.score,
        escape_html(&status),
        fmt_opt(object.depth_m, 3),
        size,
        center,
        escape_html(&rgb_od),
    )
}

/// The page's HTML.
pub fn scene_page_html(page: &ScenePage<'_>) -> String {
    let record = page.record;
    let title = format!("msos: {}", record.image);
    let k = &record.intrinsics;
    let ok = record.objects.iter().filter(|o| o.status == StatusRecord::Ok).count();
    let mut html = String::with_capacity(THREE_BUNDLE.len() + 4 * (page.scene_glb.len() + page.backdrop_jpeg.len() + page.overlay_jpeg.len()) / 3 + 16_384);
    let _ = write!(
        html,
        "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n\
         <meta name=\"generator\" content=\"msos {}\">\n<title>{}</title>\n<style>\n{STYLE}</style>\n</head>\n<body data-viewer=\"loading\">\n",
        env!("CARGO_PKG_VERSION"),
        escape_html(&title)
    );
    let _ = writeln!(html, "<header>\n<h1>{}</h1>", escape_html(&record.image));
    let _ = writeln!(
        html,
        "<p>{} × {} px · f<sub>x</sub> {:.1}, f<sub>y</sub> {:.1}, c<sub>x</sub> {:.1}, c<sub>y</sub> {:.1} px (intrinsics: {}) · detections: {} · depth: {} · NOCS: {} · {} of {} objects with a pose</p>",
        record.image_size[0],
        record.image_size[1],
        k.fx,
        k.fy,
        k.cx,
        k.cy,
        escape_html(&record.intrinsics_source),
        escape_html(&record.detections),
        escape_html(&record.depth_source),
        escape_html(&record.nocs_source),
        ok,
        record.objects.len()
    );
    for warning in &record.warnings {
        let _ = writeln!(html, "<p class=\"warning\">warning: {}</p>", escape_html(warning));
    }
    html.push_str("</header>\n<main>\n<section class=\"views\">\n");
    let _ = writeln!(
        html,
        "<figure><img id=\"overlay\" alt=\"the overlay: masks, projected 3D boxes and object axes\" src=\"data:image/jpeg;base64,{}\">\
         <figcaption>Overlay (full resolution: <a href=\"{}\">{}</a>)</figcaption></figure>",
        BASE64.encode(page.overlay_jpeg),
        escape_html(&record.outputs.overlay_png),
        escape_html(&record.outputs.overlay_png)
    );
    let _ = writeln!(
        html,
        "<figure><div id=\"view3d\" role=\"img\" aria-label=\"3D view of the predicted meshes and boxes in the camera frame\"></div>\
         <figcaption>3D view, metres, camera frame (the camera at the origin; drag to turn, scroll to zoom, right-drag to pan) · \
         <button id=\"from-camera\" type=\"button\">view from the camera</button> · meshes: <a href=\"{}\">{}</a></figcaption></figure>",
        escape_html(&record.outputs.scene_glb),
        escape_html(&record.outputs.scene_glb)
    );
    html.push_str("</section>\n<table>\n<thead><tr><th>#</th><th>category</th><th>score</th><th>status</th><th>depth (m)</th><th>size (m)</th><th>centre (m)</th><th>RGB-OD</th></tr></thead>\n<tbody>\n");
    for object in &record.objects {
        html.push_str(&object_row(object));
    }
    if record.objects.is_empty() {
        html.push_str("<tr><td colspan=\"8\">no objects were detected</td></tr>\n");
    }
    html.push_str("</tbody>\n</table>\n</main>\n");
    let _ = writeln!(html, "<script type=\"application/json\" id=\"msos-record\">{}</script>", script_text(page.record_json, true));
    let _ = writeln!(html, "<script type=\"text/plain\" id=\"msos-scene-glb\">{}</script>", BASE64.encode(page.scene_glb));
    let _ = writeln!(html, "<script type=\"text/plain\" id=\"msos-backdrop\">{}</script>", BASE64.encode(page.backdrop_jpeg));
    let _ = writeln!(html, "<script>\n{}\n</script>", script_text(THREE_BUNDLE, false));
    let _ = writeln!(html, "<script>\n{}\n</script>", script_text(VIEWER_JS, false));
    html.push_str("</body>\n</html>\n");
    html
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::io::prediction::{test_failed_object, test_file, OutputsRecord};

    fn record(objects: Vec<ObjectRecord>) -> PredictionFile {
        PredictionFile {
            image: "a <b>&\"c\".png".into(),
            intrinsics_source: "file".into(),
            warnings: vec!["focal length guessed </script>".into()],
            outputs: OutputsRecord {
                json: "a.json".into(),
                scene_glb: "a_scene.glb".into(),
                depth_png: "a_depth.png".into(),
                overlay_png: "a_overlay.png".into(),
                object_glbs: vec![],
                html: None,
            },
            ..test_file(objects)
        }
    }

    fn failed_object() -> ObjectRecord {
        ObjectRecord { mask_area_px: 10, depth_m: Some(0.8), ..test_failed_object("pose", "RANSAC found < 3 inliers </script><b>") }
    }

    #[test]
    fn text_from_the_record_cannot_end_a_script_or_inject_markup() {
        let file = record(vec![failed_object()]);
        let json = serde_json::to_string(&file).unwrap();
        let html = scene_page_html(&ScenePage { record: &file, record_json: &json, scene_glb: b"glTF", backdrop_jpeg: b"\xff\xd8", overlay_jpeg: b"\xff\xd8" });
        // Every `</script` in the page closes one of the page's own five script elements.
        assert_eq!(html.matches("</script").count(), 5);
        assert_eq!(html.matches("<script").count(), 5);
        assert!(!html.contains("<b>&"), "the image path is escaped");
        assert!(html.contains("failed at pose: RANSAC found &lt; 3 inliers &lt;/script&gt;&lt;b&gt;"));
        assert!(html.contains("<p class=\"warning\">warning: focal length guessed &lt;/script&gt;</p>"));
        // The embedded record is the record.
        let start = html.find("id=\"msos-record\">").unwrap() + "id=\"msos-record\">".len();
        let end = start + html[start..].find("</script>").unwrap();
        let back: PredictionFile = serde_json::from_str(&html[start..end]).unwrap();
        assert_eq!(back, file);
        // The glb reads back from its base64.
        let start = html.find("id=\"msos-scene-glb\">").unwrap() + "id=\"msos-scene-glb\">".len();
        let end = start + html[start..].find("</script>").unwrap();
        assert_eq!(BASE64.decode(&html[start..end]).unwrap(), b"glTF");
    }

    #[test]
    fn the_bundle_and_viewer_survive_script_escaping() {
        // The escaping must leave the vendored script and the viewer as they are (no `</script`
        // or `<!--` in them); if a three.js update brings one, this says so.
        assert_eq!(script_text(THREE_BUNDLE, false), THREE_BUNDLE);
        assert_eq!(script_text(VIEWER_JS, false), VIEWER_JS);
        assert!(THREE_BUNDLE.contains("GLTFLoader") || THREE_BUNDLE.contains("glTF"), "the bundle has the glTF loader");
    }

    #[test]
    fn an_empty_scene_says_so() {
        let file = record(vec![]);
        let html = scene_page_html(&ScenePage { record: &file, record_json: "{}", scene_glb: b"", backdrop_jpeg: b"", overlay_jpeg: b"" });
        assert!(html.contains("no objects were detected"));
        assert!(html.contains("0 of 0 objects with a pose"));
    }
}
