//! Composed prompts through the real binary and the shipped checkpoint (issue 37): sequences
//! play their segments in order, changes of posture start in the posture before and end in
//! the new one, joins do not pop, the manifest lists the segments, and a bad explicit timeline
//! is refused with the job file's line. Needs the text model (skipped with a reason otherwise).

use std::path::Path;

use omg::batch::manifest::Manifest;
use omg::data::canonical;
use omg::io::bvh::BvhFile;
use omg::motion::fk;
use omg::species::shoulder_height;

use super::util::{generate_bvh, have_text_model, omg, scratch, text};

/// Per frame (hips ÷ standing height, chest ÷ shoulder height) on the species' own skeleton.
fn heights(species: &str, file: &BvhFile) -> Vec<(f64, f64)> {
    let skeleton = omg::species::find(species).unwrap().skeleton().unwrap();
    let h = canonical::standing_height(&skeleton);
    let s = shoulder_height(&skeleton);
    let chest = skeleton.roles().unwrap().primal[6].0;
    let p = fk::positions(&file.skeleton, &file.clip);
    let j = file.skeleton.len();
    (0..file.clip.frames())
        .map(|f| (p[f * j].y / h, p[f * j + chest].y / s))
        .collect()
}

fn manifest(dir: &Path) -> Manifest {
    Manifest::read(&dir.join("manifest.json")).unwrap()
}

#[test]
fn changes_of_posture_start_in_the_posture_before() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    for species in ["fox", "dog", "horse"] {
        for (prompt, starts_low, ends_low) in [
            ("sits down", false, true),
            ("lies down", false, true),
            ("stands up", true, false),
        ] {
            let prompt = format!("a {species} {prompt}");
            let out = dir.path().join(species).join(prompt.replace(' ', "-"));
            let args = ["--species", species, "--formats", "bvh", "--seed", "1"];
            let file = generate_bvh(&[&[prompt.as_str()], &args[..]].concat(), &out);
            let hh = heights(species, &file);
            let (first, last) = (hh[0].0, hh[hh.len() - 1].0);
            // Standing hips are near 1 standing height, seated or lying ones under 0.5.
            let low = |v: f64| v < 0.55;
            assert_eq!(
                low(first),
                starts_low,
                "{prompt}: hips {first:.2} at the start"
            );
            assert_eq!(low(last), ends_low, "{prompt}: hips {last:.2} at the end");
            let m = manifest(&out);
            let parts = &m.tasks[0].segments;
            assert!(
                parts.iter().any(|p| p.step == "change"),
                "{prompt}: {parts:?}"
            );
        }
    }
}

#[test]
fn a_sequence_plays_its_segments_in_order_and_joins_without_a_pop() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let prompt = "a dog walks forward, then sits down";
    for seed in ["0", "3"] {
        let out = dir.path().join(seed);
        let args = ["--species", "dog", "--formats", "bvh", "--seed", seed];
        let file = generate_bvh(&[&[prompt], &args[..]].concat(), &out);
        let m = manifest(&out);
        let t = &m.tasks[0];
        assert_eq!(t.segments.len(), 2, "{:?}", t.segments);
        // The segments tile the clip in order.
        let mut next = 0;
        for p in &t.segments {
            assert_eq!(p.start_frame, next, "{:?}", t.segments);
            next += p.frames;
        }
        assert_eq!(next, t.frames);
        assert_eq!(t.segments[0].step, "action");
        assert_eq!(t.segments[1].step, "change");
        // The first half walks (the root travels), the end is seated.
        let root = file.clip.root_translation();
        let half = t.segments[1].start_frame;
        let walked = (root[half] - root[0]).with_y(0.0).length();
        let h = canonical::standing_height(&omg::species::find("dog").unwrap().skeleton().unwrap());
        assert!(walked > 0.5 * h, "walked {walked:.2} m in the first half");
        let hh = heights("dog", &file);
        assert!(
            hh[0].0 > 0.75 && hh[hh.len() - 1].0 < 0.55,
            "{:?}",
            (hh[0], hh[hh.len() - 1])
        );
        // No joint jumps at the join more than the fastest frame of the walk before it.
        let p = fk::positions(&file.skeleton, &file.clip);
        let j = file.skeleton.len();
        let step = |f: usize| {
            (0..j)
                .map(|k| (p[(f + 1) * j + k] - p[f * j + k]).length())
                .fold(0.0, f64::max)
        };
        let walking = (1..half - 2).map(step).fold(0.0, f64::max);
        let join = (half - 2..half + 2).map(step).fold(0.0, f64::max);
        assert!(
            join <= 1.5 * walking,
            "join step {join:.3} m, walking {walking:.3} m"
        );
    }
}

#[test]
fn an_explicit_timeline_keeps_its_times_and_a_bad_one_names_its_line() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let out = dir.path().join("t");
    let args = ["--species", "dog", "--formats", "bvh", "--seconds", "5"];
    let prompt = "a dog walks # 0 # 2; turns left # 2 # 3.5; sits down # 3.5 # 5";
    generate_bvh(&[&[prompt], &args[..]].concat(), &out);
    let t = &manifest(&out).tasks[0];
    let starts: Vec<usize> = t.segments.iter().map(|p| p.start_frame).collect();
    assert_eq!(starts, [0, 60, 105], "{:?}", t.segments);
    assert_eq!(t.segments[1].text, "a dog turns left");
    let jobs = dir.path().join("jobs.toml");
    std::fs::write(
        &jobs,
        "[[job]]\nname = \"t\"\nspecies = [\"dog\"]\nprompts = [\n  \"a dog walks # 0 # 2; sits # 1 # 3\",\n]\n",
    )
    .unwrap();
    let r = omg(&[
        "batch",
        jobs.to_str().unwrap(),
        "--out",
        dir.path().join("b").to_str().unwrap(),
    ]);
    assert!(!r.status.success());
    let said = text(&r);
    assert!(
        said.contains("jobs.toml:5") && said.contains("overlapping"),
        "{said}"
    );
}

#[test]
fn a_long_clip_is_takes_of_the_action_that_never_repeat() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let out = dir.path().join("long");
    let args = ["--species", "dog", "--formats", "bvh", "--seconds", "90"];
    let file = generate_bvh(&[&["a dog walks forward"], &args[..]].concat(), &out);
    assert_eq!(file.clip.frames(), 2700);
    let t = &manifest(&out).tasks[0];
    assert!(t.segments.len() >= 90 / 8, "{} takes", t.segments.len());
    assert!(t.segments.iter().all(|p| p.step == "action"));
    // No two takes play the same source the same way.
    let plays: Vec<String> = t
        .segments
        .iter()
        .map(|p| serde_json::to_string(&p.source).unwrap())
        .collect();
    for (i, a) in plays.iter().enumerate() {
        assert!(!plays[..i].contains(a), "take {i} repeats: {a}");
    }
    // It keeps walking: every take's span travels.
    let root = file.clip.root_translation();
    for p in &t.segments {
        let (a, b) = (p.start_frame, p.start_frame + p.frames - 1);
        assert!((root[b] - root[a]).with_y(0.0).length() > 1.0, "{p:?}");
    }
}

#[test]
fn a_job_file_timeline_table_keeps_its_times_and_a_bad_segment_names_its_line() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let jobs = dir.path().join("jobs.toml");
    std::fs::write(
        &jobs,
        "[defaults]\nseconds = 5\nformats = [\"bvh\"]\n\n[[job]]\nname = \"shot\"\n\
         species = [\"dog\"]\ntimeline = [\n  { text = \"a dog walks forward\", seconds = 2 },\n  \
         { text = \"sits down\", start = 2, end = 5 },\n]\n",
    )
    .unwrap();
    let out = dir.path().join("b");
    let r = omg(&[
        "batch",
        jobs.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(r.status.success(), "{}", text(&r));
    let t = &manifest(&out).tasks[0];
    let parts: Vec<(&str, usize, &str)> = t
        .segments
        .iter()
        .map(|p| (p.text.as_str(), p.start_frame, p.step.as_str()))
        .collect();
    assert_eq!(
        parts,
        [
            ("a dog walks forward", 0, "action"),
            ("a dog sits down", 60, "change")
        ]
    );
    // A segment with a start and no end is refused at its line, and nothing is written.
    std::fs::write(
        &jobs,
        "[[job]]\nname = \"shot\"\nspecies = [\"dog\"]\ntimeline = [\n  \
         { text = \"a dog walks\", seconds = 2 },\n  { text = \"sits down\", start = 2 },\n]\n",
    )
    .unwrap();
    let bad = dir.path().join("bad");
    let r = omg(&[
        "batch",
        jobs.to_str().unwrap(),
        "--out",
        bad.to_str().unwrap(),
    ]);
    assert!(!r.status.success());
    let said = text(&r);
    assert!(
        said.contains("jobs.toml:6") && said.contains("start and end"),
        "{said}"
    );
    assert!(!bad.join("manifest.json").exists());
}

/// Degrees the root's direction of travel turns over half-second steps of `file` (left
/// positive), and its end's distance from its start ÷ its farthest reach.
fn path_turn(file: &BvhFile) -> (f64, f64) {
    let root = file.clip.root_translation();
    let step = (file.clip.fps() / 2.0).round() as usize;
    let flat = |v: glam::DVec3| v.with_y(0.0);
    let mut turn = 0.0;
    let dirs: Vec<glam::DVec3> = root
        .windows(step + 1)
        .step_by(step)
        .map(|w| flat(w[step] - w[0]))
        .collect();
    for w in dirs.windows(2) {
        turn += w[0].cross(w[1]).y.atan2(w[0].dot(w[1]));
    }
    let reach = root
        .iter()
        .map(|p| flat(*p - root[0]).length())
        .fold(0.0, f64::max);
    let back = flat(root[root.len() - 1] - root[0]).length();
    (turn.to_degrees(), back / reach)
}

#[test]
fn in_a_circle_runs_round_and_comes_back_to_the_same_side_each_seed_says() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    let mut sides = Vec::new();
    for (species, prompt, seed) in [
        ("dog", "a dog runs in a circle", "0"),
        ("dog", "a dog runs in a circle", "1"),
        ("horse", "a horse trots in a circle to the left", "1"),
    ] {
        let out = dir.path().join(species).join(seed);
        let args = ["--species", species, "--formats", "bvh", "--seed", seed];
        let file = generate_bvh(&[&[prompt], &args[..]].concat(), &out);
        let (turn, back) = path_turn(&file);
        assert!(
            turn.abs() > 270.0,
            "{prompt} seed {seed}: turned {turn:.0}°"
        );
        assert!(
            back < 0.4,
            "{prompt} seed {seed}: ends {back:.2} of its reach away"
        );
        sides.push(turn > 0.0);
    }
    // Unsided circles go both ways over seeds; "to the left" goes left.
    assert_ne!(sides[0], sides[1]);
    assert!(sides[2]);
}
