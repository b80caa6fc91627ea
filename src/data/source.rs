//! Source captures: a folder of dog BVH files with an optional `labels.tsv`, and the Bandai human
//! layout (`set*/NAME.bvh` + `NAME.json` with content/style indices into `cfg/*_label.txt`).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::error::{Error, Result};

/// One clip to import.
#[derive(Clone, Debug, PartialEq)]
pub struct SourceClip {
    /// Clip name (file stem), unique within its domain.
    pub name: String,
    /// The BVH file.
    pub path: PathBuf,
    /// Coarse label used for stratified splits (dog: the action column; human: the content).
    pub label: String,
    /// Style label (human clips).
    pub style: Option<String>,
    /// Where the label applies, seconds from the clip's start (`None`: everywhere / to the end).
    pub trim: Span,
}

/// Seconds from the clip's start where a label applies: (from, to), open ends as `None`.
pub type Span = (Option<f64>, Option<f64>);

fn bvh_files(dir: &Path) -> Result<Vec<PathBuf>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?;
    let mut out = Vec::new();
    for e in entries {
        let p = e.map_err(|e| Error::io(dir, e))?.path();
        if p.extension().is_some_and(|x| x.eq_ignore_ascii_case("bvh")) {
            out.push(p);
        }
    }
    out.sort();
    Ok(out)
}

fn stem(p: &Path) -> String {
    p.file_stem()
        .unwrap_or_default()
        .to_string_lossy()
        .into_owned()
}

fn trim_time(path: &Path, line: usize, field: &str, text: &str) -> Result<Option<f64>> {
    if text.trim().is_empty() {
        return Ok(None);
    }
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 => Ok(Some(v)),
        _ => Err(Error::parse(
            path,
            line,
            format!("{field} '{text}' is not a time in seconds (expected a number >= 0 or empty)"),
        )),
    }
}

/// The clips of an animal folder: every `.bvh` file, labelled from `labels.tsv` when present
/// (columns `clip label action trim_start_s trim_end_s`). A label naming a missing clip is an
/// error, or with `skip_bad` a warning pushed to `warnings`.
pub fn animal(dir: &Path, skip_bad: bool, warnings: &mut Vec<String>) -> Result<Vec<SourceClip>> {
    if !dir.is_dir() {
        return Err(Error::invalid(dir, "animal data folder not found"));
    }
    let files = bvh_files(dir)?;
    if files.is_empty() {
        return Err(Error::invalid(
            dir,
            "no .bvh files in the animal data folder",
        ));
    }
    let mut labels: BTreeMap<String, (String, Span)> = BTreeMap::new();
    let tsv = dir.join("labels.tsv");
    if tsv.is_file() {
        let text = std::fs::read_to_string(&tsv).map_err(|e| Error::io(&tsv, e))?;
        for (i, line) in text.lines().enumerate().skip(1) {
            if line.trim().is_empty() {
                continue;
            }
            let cols: Vec<&str> = line.split('\t').collect();
            if cols.len() < 3 {
                return Err(Error::parse(
                    &tsv,
                    i + 1,
                    format!(
                        "{} columns (expected clip, label, action, trim_start_s, trim_end_s)",
                        cols.len()
                    ),
                ));
            }
            let start = trim_time(&tsv, i + 1, "trim_start_s", cols.get(3).unwrap_or(&""))?;
            let end = trim_time(&tsv, i + 1, "trim_end_s", cols.get(4).unwrap_or(&""))?;
            if !files.iter().any(|f| stem(f) == cols[0]) {
                let err = Error::parse(
                    &tsv,
                    i + 1,
                    format!(
                        "clip '{}' has no file {}.bvh in {}",
                        cols[0],
                        cols[0],
                        dir.display()
                    ),
                );
                if skip_bad {
                    warnings.push(err.to_string());
                    continue;
                }
                return Err(err);
            }
            labels.insert(
                cols[0].to_string(),
                (cols[2].trim().to_string(), (start, end)),
            );
        }
    }
    Ok(files
        .into_iter()
        .map(|path| {
            let name = stem(&path);
            let (label, trim) = labels
                .get(&name)
                .cloned()
                .unwrap_or_else(|| ("unlabelled".to_string(), (None, None)));
            SourceClip {
                name,
                path,
                label,
                style: None,
                trim,
            }
        })
        .collect())
}

fn label_list(path: &Path) -> Result<Vec<String>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    Ok(text
        .lines()
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            l.trim()
                .split_once('_')
                .map_or(l.trim(), |(_, b)| b)
                .to_string()
        })
        .collect())
}

/// The clips of a Bandai-layout human folder (`set1/`, `set2/`, … and `cfg/`).
pub fn bandai(dir: &Path) -> Result<Vec<SourceClip>> {
    if !dir.is_dir() {
        return Err(Error::invalid(dir, "human data folder not found"));
    }
    let mut sets: Vec<PathBuf> = std::fs::read_dir(dir)
        .map_err(|e| Error::io(dir, e))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir() && stem(p).starts_with("set"))
        .collect();
    sets.sort();
    if sets.is_empty() {
        return Err(Error::invalid(
            dir,
            "no set*/ folders (expected the Bandai layout: set1/, set2/, cfg/)",
        ));
    }
    let mut out = Vec::new();
    for set in sets {
        let id = stem(&set);
        let contents = label_list(&dir.join("cfg").join(format!("{id}_content_label.txt")))?;
        let styles = label_list(&dir.join("cfg").join(format!("{id}_style_label.txt")))?;
        for path in bvh_files(&set)? {
            let json = path.with_extension("json");
            let text = std::fs::read_to_string(&json).map_err(|e| Error::io(&json, e))?;
            let v: serde_json::Value = serde_json::from_str(&text)
                .map_err(|e| Error::parse(&json, e.line(), e.to_string()))?;
            let pick = |key: &str, list: &[String]| -> Result<String> {
                let i = v[key].as_u64().ok_or_else(|| {
                    Error::invalid(&json, format!("'{key}' is missing or not a whole number"))
                })? as usize;
                list.get(i).cloned().ok_or_else(|| {
                    Error::invalid(
                        &json,
                        format!("'{key}' {i} is out of range (0..{})", list.len()),
                    )
                })
            };
            out.push(SourceClip {
                name: stem(&path),
                label: pick("content", &contents)?,
                style: Some(pick("style", &styles)?),
                path,
                trim: (None, None),
            });
        }
    }
    Ok(out)
}
