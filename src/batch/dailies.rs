//! The dailies page: `index.html` at a batch's output root, one card per task with its moving
//! thumbnail, prompt as given and as used, species, seed, source motion, frames and links to its
//! files, and filters by job, species and source. One self-contained file (inline style and
//! script, no fonts, no network), so it works from `file://` on any machine; `omg report DIR`
//! rebuilds it from a merged manifest.
//!
//! Opened with `?selftest` the page checks itself once loaded (every thumbnail decoded, every
//! filter shows some cards and hides others, no script error, failed resource load or
//! `console.error`) and writes the result as JSON into `<pre id="selftest">`, for a headless
//! browser to read back.

use std::fmt::Write as _;
use std::path::Path;

use crate::error::{Error, Result};
use crate::generate::Source;
use crate::io::atomic::write_atomic;

use super::manifest::{FileFormat, Manifest, Status, TaskRecord};

/// The page's file name at the output root.
pub const PAGE: &str = "index.html";

/// Writes `out/index.html` for the manifest `out/manifest.json`; returns the page's path.
pub fn write(out: &Path) -> Result<std::path::PathBuf> {
    let manifest_path = out.join("manifest.json");
    let manifest = Manifest::read(&manifest_path)?;
    check_version(&manifest, &manifest_path)?;
    let page = out.join(PAGE);
    write_atomic(&page, html(&manifest, out).as_bytes())?;
    Ok(page)
}

/// An error when `manifest` (read from `path`) was written by a newer omg than this one.
pub fn check_version(manifest: &Manifest, path: &Path) -> Result<()> {
    let parse = |v: &str| -> Vec<u64> { v.split('.').map(|p| p.parse().unwrap_or(0)).collect() };
    let ours = env!("CARGO_PKG_VERSION");
    if parse(&manifest.omg_version) > parse(ours) {
        return Err(Error::invalid(
            path,
            format!(
                "written by omg {}, newer than this omg {ours}: use that version or newer",
                manifest.omg_version
            ),
        ));
    }
    Ok(())
}

/// How a task's source motion is named on its card (and filtered by).
fn source_kind(s: Option<&Source>) -> (&'static str, String) {
    match s {
        Some(Source::Library(p)) => ("human library", format!("{} ({})", p.id, p.caption)),
        Some(Source::AnimalLibrary(p)) => ("animal library", format!("{} ({})", p.id, p.caption)),
        Some(Source::Captured {
            id, start_frame, ..
        }) => ("captured", format!("{id} from frame {start_frame}")),
        Some(Source::File { path }) => ("user file", path.clone()),
        Some(Source::TextOnly { reason }) => ("text-only", reason.clone()),
        None => ("none", String::new()),
    }
}

/// `text` safe inside HTML text and double-quoted attributes.
fn esc(text: &str) -> String {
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

/// A relative `/`-separated path as a URL path (each segment percent-encoded as needed).
fn href(path: &str) -> String {
    let mut out = String::new();
    for b in path.bytes() {
        match b {
            b'A'..=b'Z' | b'a'..=b'z' | b'0'..=b'9' | b'-' | b'_' | b'.' | b'/' | b'~' => {
                out.push(b as char)
            }
            b => {
                let _ = write!(out, "%{b:02X}");
            }
        }
    }
    out
}

/// One task's card.
fn card(t: &TaskRecord, root: &Path) -> String {
    let (kind, detail) = source_kind(t.human_motion.as_ref());
    let mut s = String::new();
    let _ = write!(
        s,
        "<div class=\"card\" data-job=\"{}\" data-species=\"{}\" data-source=\"{}\">",
        esc(&t.job),
        esc(&t.species),
        esc(kind)
    );
    let missing: Vec<&str> = t
        .files
        .iter()
        .filter(|f| !root.join(&f.path).is_file())
        .map(|f| f.path.as_str())
        .collect();
    match t.files.iter().find(|f| f.format == FileFormat::Gif) {
        _ if t.status == Status::Failed => {
            let error = t.error.as_deref().unwrap_or("failed");
            let _ = write!(s, "<div class=\"none\">failed: {}</div>", esc(error));
        }
        Some(g) if !missing.contains(&g.path.as_str()) => {
            let _ = write!(
                s,
                "<img class=\"thumb\" src=\"{}\" alt=\"{}\" width=\"240\" height=\"180\">",
                href(&g.path),
                esc(&t.prompt)
            );
        }
        Some(g) => {
            let _ = write!(s, "<div class=\"none\">missing {}</div>", esc(&g.path));
        }
        None => s.push_str("<div class=\"none\">no preview (run with --previews)</div>"),
    }
    let _ = write!(s, "<p class=\"prompt\">{}</p>", esc(&t.prompt));
    if t.prompt_used != t.prompt {
        let _ = write!(s, "<p class=\"used\">as used: {}</p>", esc(&t.prompt_used));
    }
    let _ = write!(
        s,
        "<p class=\"meta\">{} · seed {} · {} frames at {} fps · job {}</p>",
        esc(&t.species),
        t.seed,
        t.frames,
        t.fps,
        esc(&t.job)
    );
    let _ = write!(
        s,
        "<p class=\"source\"><b>{}</b> {}</p>",
        esc(kind),
        esc(&detail)
    );
    s.push_str("<p class=\"links\">");
    for f in &t.files {
        if missing.contains(&f.path.as_str()) {
            let _ = write!(
                s,
                "<span class=\"gone\">{} missing</span> ",
                f.format.extension()
            );
        } else {
            let _ = write!(
                s,
                "<a href=\"{}\">{}</a> ",
                href(&f.path),
                f.format.extension()
            );
        }
    }
    s.push_str("</p></div>\n");
    s
}

/// The options of one filter: every distinct value, sorted.
fn options(name: &str, label: &str, values: Vec<&str>) -> String {
    let mut values = values;
    values.sort_unstable();
    values.dedup();
    let mut s = format!("<label>{label} <select id=\"{name}\"><option value=\"\">all</option>");
    for v in values {
        let _ = write!(s, "<option value=\"{0}\">{0}</option>", esc(v));
    }
    s.push_str("</select></label>");
    s
}

const STYLE: &str = "body{font-family:sans-serif;margin:16px;background:#f4f4f0;color:#222}\
h1{font-size:20px}.filters{margin:8px 0 16px}.filters label{margin-right:16px}\
.grid{display:flex;flex-wrap:wrap;gap:12px}.card{width:256px;background:#fff;border:1px solid #ccc;\
padding:8px;font-size:12px}.card p{margin:4px 0}.prompt{font-weight:bold;font-size:13px}\
.thumb{display:block;width:240px;height:180px}.none{width:240px;height:180px;background:#eee;\
display:flex;align-items:center;justify-content:center;text-align:center;color:#a00}\
.gone{color:#a00}";

const SCRIPT: &str = r#"
var errors = [];
window.addEventListener('error', function (e) { errors.push(String(e.message || e.type)); }, true);
var consoleError = console.error;
console.error = function () {
  errors.push(Array.prototype.join.call(arguments, ' '));
  consoleError.apply(console, arguments);
};
function apply() {
  var want = {};
  ['job', 'species', 'source'].forEach(function (k) { want[k] = document.getElementById(k).value; });
  var shown = 0;
  document.querySelectorAll('.card').forEach(function (c) {
    var ok = ['job', 'species', 'source'].every(function (k) { return !want[k] || c.dataset[k] === want[k]; });
    c.style.display = ok ? '' : 'none';
    if (ok) shown++;
  });
  document.getElementById('count').textContent = shown + ' of ' + document.querySelectorAll('.card').length + ' tasks';
  return shown;
}
['job', 'species', 'source'].forEach(function (k) { document.getElementById(k).addEventListener('change', apply); });
apply();
window.addEventListener('load', function () {
  if (location.search.indexOf('selftest') < 0) return;
  var imgs = Array.prototype.slice.call(document.querySelectorAll('img.thumb'));
  var broken = imgs.filter(function (i) { return !(i.complete && i.naturalWidth > 0); }).map(function (i) { return i.getAttribute('src'); });
  var filters = [];
  ['job', 'species', 'source'].forEach(function (k) {
    var sel = document.getElementById(k);
    for (var i = 1; i < sel.options.length; i++) {
      sel.selectedIndex = i;
      filters.push({ filter: k, value: sel.options[i].value, shown: apply() });
    }
    sel.selectedIndex = 0;
  });
  var all = apply();
  document.getElementById('selftest').textContent = JSON.stringify({
    cards: document.querySelectorAll('.card').length, shown: all, images: imgs.length,
    broken: broken, filters: filters, errors: errors });
});
"#;

/// The page for `manifest`, whose files lie under `root`.
pub fn html(manifest: &Manifest, root: &Path) -> String {
    let tasks = &manifest.tasks;
    let failed = tasks.iter().filter(|t| t.status == Status::Failed).count();
    let mut s = String::new();
    s.push_str("<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">");
    let _ = write!(s, "<title>omg dailies: {}</title>", esc(&manifest.job_file));
    let _ = writeln!(s, "<style>{STYLE}</style></head><body>");
    let _ = writeln!(
        s,
        "<h1>omg dailies: {}</h1><p>{} tasks, {failed} failed · omg {}</p>",
        esc(&manifest.job_file),
        tasks.len(),
        esc(&manifest.omg_version)
    );
    s.push_str("<div class=\"filters\">");
    s.push_str(&options(
        "job",
        "job",
        tasks.iter().map(|t| t.job.as_str()).collect(),
    ));
    s.push_str(&options(
        "species",
        "species",
        tasks.iter().map(|t| t.species.as_str()).collect(),
    ));
    s.push_str(&options(
        "source",
        "source",
        tasks
            .iter()
            .map(|t| source_kind(t.human_motion.as_ref()).0)
            .collect(),
    ));
    s.push_str(" <span id=\"count\"></span></div>\n<div class=\"grid\">\n");
    for t in tasks {
        s.push_str(&card(t, root));
    }
    s.push_str("</div>\n<pre id=\"selftest\"></pre>\n");
    let _ = writeln!(s, "<script>{SCRIPT}</script>\n</body></html>");
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn text_and_paths_are_escaped() {
        assert_eq!(esc("a <b> & \"c\""), "a &lt;b&gt; &amp; &quot;c&quot;");
        assert_eq!(href("job/dog/a b-s0.gif"), "job/dog/a%20b-s0.gif");
    }
}
