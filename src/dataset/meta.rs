//! `_meta.txt`: one line per instance. CAMERA25 (and `msos synth`): `inst_id cls_id synset_id
//! model_id`; REAL275: `inst_id cls_id model_name`. Class 0 marks a distractor.

use std::path::Path;

use super::DatasetError;

/// One line of a meta file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct MetaLine {
    /// The instance's value in the mask (1..=254).
    pub instance_id: u8,
    /// NOCS class id; 0 = distractor.
    pub class_id: u8,
    /// ShapeNet synset (CAMERA style only).
    pub synset: Option<String>,
    /// Model id (CAMERA) or model name (REAL).
    pub model: String,
}

/// Parses a meta file's text; `path` is only for the errors. Blank lines are skipped; a line
/// with other than 3 or 4 fields, a bad number, an instance id of 0 or 255, or a repeated
/// instance id is an error.
pub fn parse_meta(text: &str, path: &Path) -> Result<Vec<MetaLine>, DatasetError> {
    let mut lines: Vec<MetaLine> = Vec::new();
    for (index, raw) in text.lines().enumerate() {
        let line_no = index + 1;
        let err = |message: String| DatasetError::Meta { path: path.to_path_buf(), line: line_no, message };
        let fields: Vec<&str> = raw.split_whitespace().collect();
        if fields.is_empty() {
            continue;
        }
        let number = |s: &str, what: &str| -> Result<u8, DatasetError> {
            s.parse::<u8>().map_err(|_| err(format!("{what} {s:?} is not an integer 0..=255")))
        };
        let (instance_id, class_id) = match fields.len() {
            3 | 4 => (number(fields[0], "instance id")?, number(fields[1], "class id")?),
            n => return Err(err(format!("expected 3 (REAL) or 4 (CAMERA) fields, found {n}"))),
        };
        if instance_id == 0 || instance_id == 255 {
            return Err(err(format!("instance id {instance_id} is reserved (0 and 255 are not instances)")));
        }
        if lines.iter().any(|l| l.instance_id == instance_id) {
            return Err(err(format!("instance id {instance_id} appears twice")));
        }
        let (synset, model) = if fields.len() == 4 {
            (Some(fields[2].to_string()), fields[3].to_string())
        } else {
            (None, fields[2].to_string())
        };
        lines.push(MetaLine { instance_id, class_id, synset, model });
    }
    Ok(lines)
}

/// Formats meta lines, one per line: 4 fields where a synset is known, else 3.
pub fn format_meta(lines: &[MetaLine]) -> String {
    let mut out = String::new();
    for l in lines {
        match &l.synset {
            Some(s) => out.push_str(&format!("{} {} {} {}\n", l.instance_id, l.class_id, s, l.model)),
            None => out.push_str(&format!("{} {} {}\n", l.instance_id, l.class_id, l.model)),
        }
    }
    out
}

/// Reads and parses a meta file.
pub fn read_meta(path: &Path) -> Result<Vec<MetaLine>, DatasetError> {
    let text =
        std::fs::read_to_string(path).map_err(|source| DatasetError::Read { path: path.to_path_buf(), source })?;
    parse_meta(&text, path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_both_formats_and_round_trips() {
        let camera = "1 6 03797390 a1b2c3\n2 0 03211117 d4\n\n";
        let lines = parse_meta(camera, Path::new("m.txt")).unwrap();
        assert_eq!(lines.len(), 2);
        assert_eq!(
            lines[0],
            MetaLine { instance_id: 1, class_id: 6, synset: Some("03797390".into()), model: "a1b2c3".into() }
        );
        assert_eq!(format_meta(&lines), "1 6 03797390 a1b2c3\n2 0 03211117 d4\n");
        let real = parse_meta("1 1 bottle_red_stanford_norm\n3 6 mug_daniel_norm\n", Path::new("r.txt")).unwrap();
        assert_eq!(real[1].synset, None);
        assert_eq!(real[1].model, "mug_daniel_norm");
        assert_eq!(parse_meta(&format_meta(&real), Path::new("r.txt")).unwrap(), real);
    }

    #[test]
    fn errors_name_file_and_line() {
        for (text, needle) in [
            ("1 6 x\n2 6\n", "line 2"),
            ("1 6 x\n1 6 y\n", "twice"),
            ("a 6 x\n", "instance id"),
            ("255 6 x\n", "reserved"),
        ] {
            let err = parse_meta(text, Path::new("scene/0000_meta.txt")).unwrap_err().to_string();
            assert!(err.contains("scene/0000_meta.txt") && err.contains(needle), "{err}");
        }
    }
}
