//! One task: its key (what its output depends on), its manifest record, generating it and
//! writing its files and previews.

use std::path::Path;

use crate::error::{Error, Result};
use crate::generate::checkpoint::Checkpoint;
use crate::generate::{self, Embeddings, Motion, Request, Texts};
use crate::io::{self, atomic::write_atomic, ExportOptions};
use crate::motion::{Clip, Skeleton};
use crate::preview;
use crate::rig::character::Character;

use super::jobs::Task;
use super::manifest::{sha256, CheckpointRecord, FileFormat, FileRecord, Status, TaskRecord};
use super::run::VERSION;

/// The record of task `t` before it runs (done, no files yet).
pub(super) fn record(t: &Task, texts: &Texts, ck: &Checkpoint, key: &str) -> TaskRecord {
    TaskRecord {
        index: t.index,
        id: t.id.clone(),
        job: t.job.clone(),
        prompt: t.prompt.clone(),
        prompt_used: texts.animal.clone(),
        human_prompt: texts.human.clone(),
        species: t.species.name.clone(),
        seed: t.seed,
        seconds: t.settings.seconds,
        fps: t.settings.fps,
        frames: t.settings.frames(),
        in_place: t.settings.in_place,
        clean_feet: t.settings.clean_feet,
        checkpoint: CheckpointRecord {
            name: ck.name.clone(),
            sha256: ck.sha256.clone(),
        },
        omg_version: VERSION.to_string(),
        human_motion: None,
        repeats: 0,
        segments: Vec::new(),
        status: Status::Done,
        error: None,
        key: key.to_string(),
        files: Vec::new(),
    }
}

/// The output path of `task`'s file in `format`, relative to the output folder.
pub fn file_path(task: &Task, format: io::Format) -> String {
    format!("{}.{}", task.id, format.extension())
}

/// What a task's output depends on, hashed: its settings and texts, the checkpoint, the
/// motion and rig files, and the generation's [`generate::REVISION`].
pub(super) fn key(
    task: &Task,
    texts: &Texts,
    checkpoint: &str,
    motion_hash: &str,
    rig_hash: Option<&str>,
) -> String {
    key_at(
        generate::REVISION,
        task,
        texts,
        checkpoint,
        motion_hash,
        rig_hash,
    )
}

/// [`key`] for generation `revision`.
fn key_at(
    revision: u32,
    task: &Task,
    texts: &Texts,
    checkpoint: &str,
    motion_hash: &str,
    rig_hash: Option<&str>,
) -> String {
    let formats: Vec<&str> = task
        .settings
        .formats
        .iter()
        .map(|f| f.extension())
        .collect();
    let mut value = serde_json::json!({
        "omg": VERSION, "generation": revision, "checkpoint": checkpoint, "prompt": texts.animal, "human": texts.human,
        "species": task.species.name, "seed": task.seed, "seconds": task.settings.seconds, "fps": task.settings.fps,
        "formats": formats, "in_place": task.settings.in_place, "clean_feet": task.settings.clean_feet,
        "motion": motion_hash,
    });
    // Only when on, so the keys of runs without previews stay what they were.
    if task.settings.previews {
        value["previews"] = serde_json::json!(true);
    }
    if let Some(rig) = rig_hash {
        value["rig"] = serde_json::json!(rig);
    }
    sha256(value.to_string().as_bytes())
}

/// Generates task `t` from `motion` and its `texts` (each in `embeddings`), and writes
/// its files into `out`, filling `record`.
pub(super) fn run(
    t: &Task,
    motion: Motion,
    ck: &Checkpoint,
    character: Option<&Character>,
    (texts, embeddings): (&Texts, &Embeddings),
    out: &Path,
    record: &mut TaskRecord,
) -> Result<()> {
    let req = Request {
        prompt: t.prompt.clone(),
        species: t.species.clone(),
        seed: t.seed,
        seconds: t.settings.seconds,
        fps: t.settings.fps,
        in_place: t.settings.in_place,
        clean_feet: t.settings.clean_feet,
        motion,
    };
    let g = generate::generate_texts(ck, &req, texts, embeddings)?;
    record.human_motion = Some(g.source);
    record.repeats = g.repeats;
    record.segments = g.segments;
    let stem = t.id.rsplit('/').next().unwrap_or(&t.id);
    let options = ExportOptions {
        name: format!("{}_{}", t.species.name, stem.replace('-', "_")),
        ..ExportOptions::default()
    };
    let moved = match character {
        Some(ch) => Some(ch.retarget(&g.skeleton, &g.clip, Path::new(&t.id))?.0),
        None => None,
    };
    for &format in &t.settings.formats {
        let bytes = match (character, &moved) {
            (Some(ch), Some(m)) => match format {
                io::Format::Glb => ch.glb(
                    m,
                    &t.prompt,
                    serde_json::json!({"omg": {"prompt": t.prompt, "species": t.species.name,
                        "seed": t.seed, "version": VERSION, "contacts": ch.contacts(m)}}),
                )?,
                io::Format::Bvh => ch.bvh(m, &options.name)?.into_bytes(),
                io::Format::Usda => ch
                    .usda(m, &options.name, &out.join(file_path(t, format)))?
                    .into_bytes(),
            },
            _ => io::encode(format, &g.skeleton, &g.clip, &options)?,
        };
        let rel = file_path(t, format);
        let path = out.join(&rel);
        if !path.starts_with(out) {
            return Err(Error::Argument(format!(
                "output path {rel} leaves the output folder"
            )));
        }
        write_atomic(&path, &bytes)?;
        record.files.push(FileRecord {
            format: format.into(),
            path: rel,
            sha256: sha256(&bytes),
            bytes: bytes.len() as u64,
        });
    }
    if t.settings.previews {
        for (ext, bytes) in previews(&g.skeleton, &g.clip, &t.prompt)? {
            let rel = format!("{}.{}", t.id, ext.extension());
            write_atomic(&out.join(&rel), &bytes)?;
            record.files.push(FileRecord {
                format: ext,
                path: rel,
                sha256: sha256(&bytes),
                bytes: bytes.len() as u64,
            });
        }
    }
    Ok(())
}

/// Width and height of a batch task's moving thumbnail, pixels.
pub const THUMBNAIL: (usize, usize) = (240, 180);

/// Frame rate of a batch task's moving thumbnail.
pub const THUMBNAIL_FPS: f64 = 15.0;

/// A task's previews: a 6-frame contact sheet (`png`) and a moving thumbnail (`gif`,
/// [`THUMBNAIL`] at [`THUMBNAIL_FPS`]), captioned with the prompt.
fn previews(skeleton: &Skeleton, clip: &Clip, prompt: &str) -> Result<[(FileFormat, Vec<u8>); 2]> {
    let sheet = preview::sheet(
        skeleton,
        clip,
        &preview::SheetOptions {
            frames: 6,
            columns: 6,
            cell: (160, 240),
            caption: Some(prompt.to_string()),
            ..preview::SheetOptions::default()
        },
    )?;
    let frames = preview::animation(
        skeleton,
        clip,
        &preview::AnimationOptions {
            fps: THUMBNAIL_FPS,
            size: THUMBNAIL,
            caption: Some(prompt.to_string()),
            ..preview::AnimationOptions::default()
        },
    )?;
    Ok([
        (FileFormat::Png, preview::encode::png(&sheet)?),
        (
            FileFormat::Gif,
            preview::encode::gif(&frames, THUMBNAIL_FPS)?,
        ),
    ])
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::batch::settings::Layer;

    #[test]
    fn the_resume_key_changes_with_the_generation_revision_and_nothing_else_does() {
        let registry = crate::species::builtin().expect("species");
        let file = crate::batch::jobs::parse(
            "[[job]]\nname = \"j\"\nspecies = [\"dog\"]\nprompts = [\"a dog sits\"]\n",
            Path::new("jobs.toml"),
            &registry,
            &Layer::default(),
        )
        .expect("job file");
        let t = &file.tasks[0];
        let texts = generate::texts(&t.prompt, &t.species, &registry);
        let at = |r| key_at(r, t, &texts, "ck", "library", None);
        assert_eq!(
            at(generate::REVISION),
            key(t, &texts, "ck", "library", None)
        );
        assert_eq!(at(3), at(3));
        assert_ne!(at(generate::REVISION), at(generate::REVISION + 1));
    }
}
