//! `index.html` of a batch folder, rewritten at the end of every run (with `results.jsonl`): the
//! run's summary, `msos eval`'s table of `results.jsonl` (legacy IoU, the published figures'),
//! its plots (`plots/*.png`, beside the page) and one row per frame with a record, linking the
//! frame's page or overlay when the run wrote them.
//!
//! The page is a view of files in the folder, not a self-contained document (batch folders are
//! big): it links `frames/…` and `plots/…` relatively. Plots need a font ([`crate::eval::plot`]);
//! without one the page says so where the plots would be.

use std::fmt::Write as _;
use std::path::Path;

use super::run::BatchSummary;
use crate::dataset::layout::FrameId;
use crate::eval::plot::{write_plots, PlotConfig};
use crate::eval::record::ImageRecord;
use crate::eval::report::text_table;
use crate::eval::{evaluate, EvalConfig};
use crate::geometry::boxes::IouMode;
use crate::io::atomic::write_atomic;
use crate::io::html::escape_html;
use crate::pipeline::PipelineError;

/// The file name of the page in the batch folder.
pub const INDEX_FILE: &str = "index.html";
/// The plots' folder in the batch folder.
pub const PLOTS_DIR: &str = "plots";

/// What the page says besides the records: how the run went and what was run.
#[derive(Debug, Clone, Copy)]
pub struct IndexInputs<'a> {
    pub summary: &'a BatchSummary,
    /// `batch.json`'s settings as one line (what was run).
    pub settings: &'a str,
    /// The records of `results.jsonl`, in its order.
    pub records: &'a [ImageRecord],
    /// The frame of each record.
    pub frames: &'a [FrameId],
}

/// Evaluates the records, draws the plots into `out/plots/` and writes `out/index.html`.
pub fn write_index(out: &Path, inputs: &IndexInputs<'_>) -> Result<(), PipelineError> {
    let evaluation = if inputs.records.is_empty() {
        Err("no frame has a record yet".to_owned())
    } else {
        evaluate(inputs.records, &EvalConfig::with_mode(IouMode::Legacy)).map_err(|err| err.to_string())
    };
    let plots = match &evaluation {
        Ok(result) => write_plots(result, &out.join(PLOTS_DIR), &PlotConfig::default())
            .map(|p| p.files.iter().filter_map(|f| f.file_name().map(|n| n.to_string_lossy().into_owned())).collect::<Vec<_>>())
            .map_err(|err| err.to_string()),
        Err(reason) => Err(reason.clone()),
    };
    let html = index_html(out, inputs, evaluation.as_ref().map(text_table).map_err(Clone::clone), plots);
    let path = out.join(INDEX_FILE);
    write_atomic(&path, html.as_bytes()).map_err(|err| PipelineError::Batch(format!("cannot write {}: {err}", path.display())))
}

fn index_html(out: &Path, inputs: &IndexInputs<'_>, table: Result<String, String>, plots: Result<Vec<String>, String>) -> String {
    let s = inputs.summary;
    let mut html = String::from(
        "<!doctype html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n<title>msos batch</title>\n<style>\n\
         body { font: 14px/1.4 system-ui, sans-serif; margin: 1em 1.5em 2em; color: #222; }\n\
         pre { background: #f6f6f6; padding: 0.6em; overflow-x: auto; }\n\
         table { border-collapse: collapse; } th, td { border-bottom: 1px solid #ddd; padding: 0.2em 0.7em; text-align: left; }\n\
         th { background: #f0f0f0; } .failed { color: #a00; } img.plot { max-width: 100%; }\n\
         </style>\n</head>\n<body>\n<h1>msos batch</h1>\n",
    );
    let shard = s.summary_shard_text();
    let _ = writeln!(
        html,
        "<p>This run{shard}: {} frames, {} done, {} skipped (already complete), {} failed; {} objects, {} with a pose; {:.1} s, {:.2} images/s. \
         <code>results.jsonl</code> holds {} records.</p>",
        s.frames, s.done, s.skipped, s.failed, s.objects, s.objects_ok, s.seconds, s.images_per_s, s.records
    );
    let _ = writeln!(html, "<p>Settings (<code>batch.json</code>): <code>{}</code></p>", escape_html(inputs.settings));
    if !s.failed_frames.is_empty() {
        html.push_str("<h2>Failed frames</h2>\n<ul>\n");
        for failed in &s.failed_frames {
            let _ = writeln!(html, "<li class=\"failed\">{}: {}</li>", escape_html(&failed.frame), escape_html(&failed.error));
        }
        html.push_str("</ul>\n");
    }
    html.push_str("<h2>Benchmark</h2>\n");
    match table {
        Ok(table) => {
            let _ = writeln!(
                html,
                "<p><code>msos eval results.jsonl --iou legacy</code> (the IoU of the published figures; <code>--iou aabb</code> or \
                 <code>oriented</code> for correct IoUs):</p>\n<pre>{}</pre>",
                escape_html(&table)
            );
        }
        Err(reason) => {
            let _ = writeln!(html, "<p class=\"failed\">not evaluated: {}</p>", escape_html(&reason));
        }
    }
    match plots {
        Ok(files) => {
            for file in files.iter().filter(|f| f.as_str() != "ap_curves.png") {
                let src = format!("{PLOTS_DIR}/{file}");
                let _ = writeln!(html, "<p><img class=\"plot\" src=\"{}\" alt=\"{}\"></p>", escape_html(&src), escape_html(file));
            }
        }
        Err(reason) => {
            let _ = writeln!(html, "<p class=\"failed\">no plots: {}</p>", escape_html(&reason));
        }
    }
    html.push_str("<h2>Frames</h2>\n<table>\n<thead><tr><th>frame</th><th>GT objects</th><th>predictions with a pose</th><th>outputs</th></tr></thead>\n<tbody>\n");
    for (id, record) in inputs.frames.iter().zip(inputs.records) {
        let frame_dir = Path::new("frames").join(&id.scene);
        let links: Vec<String> = [(format!("{}.html", id.frame), "page"), (format!("{}_overlay.png", id.frame), "overlay"), (format!("{}.json", id.frame), "json")]
            .into_iter()
            .filter(|(name, _)| out.join(&frame_dir).join(name).is_file())
            .map(|(name, label)| {
                let href = format!("frames/{}/{name}", id.scene);
                format!("<a href=\"{}\">{label}</a>", escape_html(&href))
            })
            .collect();
        let _ = writeln!(
            html,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            escape_html(&id.to_string()),
            record.ground_truth.len(),
            record.predictions.len(),
            if links.is_empty() { "—".to_owned() } else { links.join(" · ") }
        );
    }
    html.push_str("</tbody>\n</table>\n</body>\n</html>\n");
    html
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_without_records_says_why_there_is_no_table() {
        let dir = tempfile::tempdir().unwrap();
        let summary = BatchSummary::for_tests(3, 0, 3);
        write_index(dir.path(), &IndexInputs { summary: &summary, settings: "{\"split\":\"<val>\"}", records: &[], frames: &[] }).unwrap();
        let html = std::fs::read_to_string(dir.path().join(INDEX_FILE)).unwrap();
        assert!(html.contains("not evaluated: no frame has a record yet"), "{html}");
        assert!(html.contains("no plots: no frame has a record yet"));
        assert!(html.contains("&lt;val&gt;"), "settings are escaped");
        assert!(html.contains("3 frames, 0 done, 0 skipped (already complete), 3 failed"), "{html}");
        assert!(html.contains("<li class=\"failed\">00000/0000: frame 0 failed</li>"), "{html}");
    }
}
