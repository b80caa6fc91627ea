//! The training dataset built from the real captures: canonical clips, detectors, captions,
//! splits, species, storage, and bad input (real-data tests skip with a reason without the data).

use std::sync::OnceLock;

use omg::data::build::{self, DomainSource};
use omg::data::canonical::{self, lowest_contacts};
use omg::data::store::{self, Dataset};
use omg::io::bvh::{read, ReadOptions};
use omg::motion::{fk, skeleton_file};

use super::util::{build_dataset, data_dir, omg, scratch, text};

/// The dataset of the real captures, built once per test run.
fn dataset() -> Option<&'static Dataset> {
    static CELL: OnceLock<Option<Dataset>> = OnceLock::new();
    CELL.get_or_init(|| {
        let data = data_dir()?;
        let (a, h) = DomainSource::shared(&data).unwrap();
        Some(build::build(&a, &h, false, &|_, _, _| {}).unwrap().dataset)
    })
    .as_ref()
}

#[test]
fn imported_clips_keep_the_capture_motion() {
    let Some(data) = data_dir() else { return };
    let file = skeleton_file::builtin("dog-mann").unwrap();
    let bvh = read(
        &data.join("dog-mann/D1_010_KAN01_002.bvh"),
        ReadOptions::default(),
    )
    .unwrap();
    let clip = omg::data::rig::import(&bvh, 0.01, &file).unwrap();
    let a = fk::positions(&bvh.skeleton.scaled(0.01), &bvh.clip.scaled(0.01));
    let b = fk::positions(&file.skeleton, &clip);
    let worst = a
        .iter()
        .zip(&b)
        .map(|(p, q)| p.distance(*q))
        .fold(0.0, f64::max);
    assert!(worst < 1e-4, "max {worst} m");
}

#[test]
fn canonical_clips_start_at_the_origin_facing_z_on_the_floor() {
    let Some(ds) = dataset() else { return };
    for (name, d) in ds.domains.iter() {
        let s = &d.skeleton.skeleton;
        for (clip, entry) in d.clips.iter().zip(&ds.index.domains[name].clips) {
            assert_eq!(clip.fps(), 20.0);
            let root = clip.root_translation()[0];
            assert!(
                root.x.abs() < 1e-9 && root.z.abs() < 1e-9,
                "{}: {root}",
                entry.name
            );
            let h = canonical::frame_heading(s, clip, 0).unwrap();
            assert!(h.abs() < 1e-6, "{}: heading {h}", entry.name);
            let floor = lowest_contacts(s, clip)
                .into_iter()
                .fold(f64::INFINITY, f64::min);
            assert!(floor.abs() < 1e-9, "{}: floor {floor}", entry.name);
        }
    }
}

#[test]
fn windows_have_lengths_captions_and_whole_clip_splits() {
    let Some(ds) = dataset() else { return };
    for (_, d) in ds.index.domains.iter() {
        for w in &d.windows {
            assert!((40..=196).contains(&w.len), "{}", w.id);
            assert!(w.start + w.len <= d.clips[w.clip].frames);
            let distinct: std::collections::HashSet<&String> = w.captions.iter().collect();
            assert!(distinct.len() >= 3, "{}: {:?}", w.id, w.captions);
        }
        let test = d
            .clips
            .iter()
            .filter(|c| c.split == omg::data::split::Split::Test)
            .count() as f64;
        let share = test / d.clips.len() as f64;
        assert!((0.10..=0.20).contains(&share), "test share {share}");
    }
    let dog = &ds.index.domains.animal;
    let subjects = [
        "a dog ",
        "the dog ",
        "a puppy ",
        "a pup ",
        "a hound ",
        "the canine ",
    ];
    for w in &dog.windows {
        assert!(
            w.captions
                .iter()
                .all(|c| subjects.iter().any(|s| c.starts_with(s))),
            "{:?}",
            w.captions
        );
    }
}

/// Mean root height over a window.
fn mean_hip(ds: &Dataset, id: &str) -> f64 {
    let (_, clip, _) = ds.window(id).unwrap();
    clip.root_translation().iter().map(|t| t.y).sum::<f64>() / clip.frames() as f64
}

#[test]
fn sitting_windows_sit_lower_than_walking_ones_and_jumps_leave_the_ground() {
    let Some(ds) = dataset() else { return };
    let dog = &ds.index.domains.animal;
    let only = |w: &&omg::data::store::WindowEntry, a: &str, not: &[&str]| {
        w.actions.iter().any(|x| x == a) && !w.actions.iter().any(|x| not.contains(&x.as_str()))
    };
    let mut compared = 0;
    for c in 0..dog.clips.len() {
        let here: Vec<_> = dog.windows.iter().filter(|w| w.clip == c).collect();
        let sits: Vec<_> = here
            .iter()
            .filter(|w| only(w, "sit", &["walk", "trot", "run", "stand"]))
            .collect();
        let walks: Vec<_> = here
            .iter()
            .filter(|w| only(w, "walk", &["sit", "lie", "beg"]))
            .collect();
        if let (false, false) = (sits.is_empty(), walks.is_empty()) {
            let walk_hip = walks
                .iter()
                .map(|w| mean_hip(ds, &w.id))
                .fold(f64::INFINITY, f64::min);
            for s in sits {
                let h = mean_hip(ds, &s.id);
                assert!(
                    h < walk_hip,
                    "{}: hips {h} not below walking {walk_hip}",
                    s.id
                );
                compared += 1;
            }
        }
    }
    assert!(compared > 0, "no clip has both sitting and walking windows");
    let skel = &ds.domains.animal.skeleton.skeleton;
    let paws = {
        let p = skel.roles().unwrap().primal;
        [p[1], p[2], p[4], p[5]]
    };
    let jumps: Vec<_> = dog
        .windows
        .iter()
        .filter(|w| w.actions.iter().any(|a| a == "jump"))
        .collect();
    assert!(!jumps.is_empty());
    for w in jumps {
        let (_, clip, _) = ds.window(&w.id).unwrap();
        let mut pose = Vec::new();
        let mut airborne = 0;
        for f in 0..clip.frames() {
            fk::pose_world(skel, &clip, f, &mut pose);
            let tips = canonical::contact_points(skel, &pose, &paws);
            let low = tips.iter().map(|p| p.y).fold(f64::INFINITY, f64::min);
            let ground = lowest_contacts(skel, &clip)
                .into_iter()
                .fold(f64::INFINITY, f64::min);
            if low - ground > 0.02 {
                airborne += 1;
            }
        }
        assert!(airborne >= 2, "{}: {airborne} airborne frames", w.id);
    }
}

#[test]
fn species_stand_at_their_height_with_feet_on_the_floor() {
    let Some(ds) = dataset() else { return };
    let dog = &ds.index.domains.animal;
    let base = &ds.domains.animal.skeleton.skeleton;
    // The rest pose is a standing frame: take the standing window closest to it.
    let stillness = |c: &omg::motion::Clip| {
        let q = c.rotations();
        q.iter()
            .map(|r| r.angle_between(glam::DQuat::IDENTITY))
            .sum::<f64>()
            / q.len() as f64
    };
    let standing = dog
        .windows
        .iter()
        .filter(|w| w.actions == ["stand"])
        .min_by(|a, b| {
            let s = |w: &omg::data::store::WindowEntry| stillness(&ds.window(&w.id).unwrap().1);
            s(a).total_cmp(&s(b))
        })
        .expect("a window where the dog only stands");
    let (_, clip, _) = ds.window(&standing.id).unwrap();
    assert!(
        stillness(&clip) < 0.2,
        "{} is far from the rest pose",
        standing.id
    );
    // Rest frames: the captured dog (grounded on its own) has its four paws within 2 cm of each
    // other. In those frames a species' lowest paw must be within 2 cm of the floor, and its four
    // paws no more than 2 cm less level than the dog's (scaled to the species' size): the capture's
    // own paws are up to ~2 cm apart.
    let ground =
        |s: &omg::motion::Skeleton, c: &omg::motion::Clip| omg::species::retarget(c, s, s).unwrap();
    let own = ground(base, &clip);
    let p = base.roles().unwrap().primal;
    let paws = [p[1], p[2], p[4], p[5]];
    let mut pose = Vec::new();
    let dog_paws: Vec<Vec<f64>> = (0..own.frames())
        .map(|f| {
            fk::pose_world(base, &own, f, &mut pose);
            canonical::contact_points(base, &pose, &paws)
                .iter()
                .map(|t| t.y)
                .collect()
        })
        .collect();
    let spread = |v: &[f64]| {
        v.iter().copied().fold(f64::MIN, f64::max) - v.iter().copied().fold(f64::MAX, f64::min)
    };
    let rest_frames: Vec<usize> = (0..own.frames())
        .filter(|&f| spread(&dog_paws[f]) < 0.02)
        .collect();
    assert!(
        rest_frames.len() >= 10,
        "{}: {} rest frames",
        standing.id,
        rest_frames.len()
    );
    for s in omg::species::builtin().unwrap() {
        let skel = s.skeleton().unwrap();
        let moved = omg::species::retarget(&clip, base, &skel).unwrap();
        let chest = skel.roles().unwrap().primal[6];
        let p = skel.roles().unwrap().primal;
        let paws = [p[1], p[2], p[4], p[5]];
        let size = omg::species::shoulder_height(&skel) / omg::species::shoulder_height(base);
        let (mut heights, mut worst, mut spread_excess) = (Vec::new(), 0.0f64, 0.0f64);
        for f in rest_frames.iter().copied() {
            fk::pose_world(&skel, &moved, f, &mut pose);
            let tips = canonical::contact_points(&skel, &pose, &paws);
            let low = tips.iter().map(|t| t.y).fold(f64::INFINITY, f64::min);
            heights.push(pose[chest.0].translation.y - low);
            let ys: Vec<f64> = tips.iter().map(|t| t.y).collect();
            worst = worst.max(low.abs());
            spread_excess = spread_excess.max(spread(&ys) - spread(&dog_paws[f]) * size);
        }
        heights.sort_by(f64::total_cmp);
        let median = heights[heights.len() / 2];
        let want = omg::species::shoulder_height(&skel);
        assert!(
            (median - want).abs() / want < 0.05,
            "{}: stands {median:.3} m, declared {want:.3} m",
            s.name
        );
        assert!(
            worst < 0.02,
            "{}: the lowest paw is {worst:.3} m off the floor while standing",
            s.name
        );
        assert!(
            spread_excess < 0.02,
            "{}: paws {spread_excess:.3} m less level than the dog's",
            s.name
        );
    }
}

#[test]
fn dataset_files_are_deterministic_and_read_back() {
    let Some(data) = data_dir() else { return };
    let dir = scratch();
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for (out, threads) in [(&a, 1), (&b, 2)] {
        build_dataset(&data, out, threads);
    }
    for f in [
        "index.json",
        "motion.safetensors",
        "skeletons/animal.toml",
        "skeletons/human.toml",
    ] {
        assert!(
            std::fs::read(a.join(f)).unwrap() == std::fs::read(b.join(f)).unwrap(),
            "{f} differs"
        );
    }
    let back = store::read(&a).unwrap();
    assert_eq!(back.index.domains.animal.clips.len(), 41);
    let stats = omg(&["data", "stats", a.to_str().unwrap()]);
    let s = String::from_utf8_lossy(&stats.stdout);
    assert!(
        s.contains("animal (dog-mann): 41 clips") && s.contains("sit ") && s.contains("test:"),
        "{s}"
    );
    let id = back.index.domains.animal.windows[3].id.clone();
    let out = dir.path().join("w.usda");
    let show = omg(&[
        "data",
        "show",
        a.to_str().unwrap(),
        "--window",
        &id,
        "-o",
        out.to_str().unwrap(),
    ]);
    assert!(show.status.success(), "{}", text(&show));
    assert!(std::fs::read_to_string(&out)
        .unwrap()
        .contains("SkelAnimation"));
    let bad = omg(&[
        "data",
        "show",
        a.to_str().unwrap(),
        "--window",
        "animal/nope/0000",
        "-o",
        out.to_str().unwrap(),
    ]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("no window 'animal/nope/0000'"));
}

#[test]
fn bad_sources_are_reported_or_skipped_with_a_count() {
    let Some(data) = data_dir() else { return };
    let dir = scratch();
    let animal = dir.path().join("animal");
    std::fs::create_dir(&animal).unwrap();
    for clip in ["D1_010_KAN01_002", "D1_ex04_KAN02_003"] {
        std::fs::copy(
            data.join(format!("dog-mann/{clip}.bvh")),
            animal.join(format!("{clip}.bvh")),
        )
        .unwrap();
    }
    std::fs::write(animal.join("broken.bvh"), "HIERARCHY\nROOT Hips\n{\n").unwrap();
    std::fs::write(
        animal.join("labels.tsv"),
        "clip\tlabel\taction\ttrim_start_s\ttrim_end_s\nD1_010_KAN01_002\tdog_run01\trun\t\t\nmissing_clip\tx\twalk\t\t\n",
    )
    .unwrap();
    let human = data.join("human-bandai");
    let out = dir.path().join("ds");
    let args = |skip: bool| {
        let mut v = vec![
            "data",
            "build",
            "--animal",
            animal.to_str().unwrap(),
            "--human",
            human.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ];
        if skip {
            v.push("--skip-bad");
        }
        v
    };
    let strict = omg(&args(false));
    assert_eq!(strict.status.code(), Some(2), "{}", text(&strict));
    let err = String::from_utf8_lossy(&strict.stderr);
    assert!(
        err.contains("labels.tsv:3") && err.contains("missing_clip"),
        "{err}"
    );
    assert!(!out.exists(), "a failed build wrote {out:?}");
    let lenient = omg(&args(true));
    assert!(lenient.status.success(), "{}", text(&lenient));
    let err = String::from_utf8_lossy(&lenient.stderr);
    assert!(
        err.contains("missing_clip") && err.contains("broken.bvh"),
        "{err}"
    );
    assert!(
        String::from_utf8_lossy(&lenient.stdout).contains("2 problems skipped"),
        "{}",
        text(&lenient)
    );
    let missing = omg(&[
        "data",
        "build",
        "--animal",
        "no/such/dir",
        "--human",
        human.to_str().unwrap(),
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr)
        .contains("no/such/dir: animal data folder not found"));
}

#[test]
fn species_list_prints_json() {
    let out = omg(&["species", "--json"]);
    assert!(out.status.success(), "{}", text(&out));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let names: Vec<&str> = v
        .as_array()
        .unwrap()
        .iter()
        .map(|s| s["name"].as_str().unwrap())
        .collect();
    assert!(
        names.len() >= 12 && names.contains(&"horse") && names.contains(&"cat"),
        "{names:?}"
    );
    let horse = v
        .as_array()
        .unwrap()
        .iter()
        .find(|s| s["name"] == "horse")
        .unwrap();
    assert!((horse["shoulder_height_m"].as_f64().unwrap() - 1.6).abs() < 1e-6);
    assert!(horse["synonyms"]
        .as_array()
        .unwrap()
        .iter()
        .any(|s| s == "stallion"));
}

#[test]
fn left_and_right_in_human_captions_match_the_motion() {
    let Some(ds) = dataset() else { return };
    let human = &ds.index.domains.human;
    let skel = &ds.domains.human.skeleton.skeleton;
    let (l, r) = (skel.find("Hand_L").unwrap(), skel.find("Hand_R").unwrap());
    let mut checked = 0;
    for w in &human.windows {
        let side = match w.actions[0].as_str() {
            "raise-up-left-hand" | "wave-left-hand" => "left",
            "raise-up-right-hand" | "wave-right-hand" => "right",
            _ => continue,
        };
        assert!(
            w.captions.iter().all(|c| c.contains(side)),
            "{}: {:?}",
            w.id,
            w.captions
        );
        let (_, clip, _) = ds.window(&w.id).unwrap();
        let pos = fk::positions(skel, &clip);
        let top = |j: omg::motion::JointId| {
            pos.chunks(skel.len())
                .map(|f| f[j.0].y)
                .fold(f64::MIN, f64::max)
        };
        let (hl, hr) = (top(l), top(r));
        let raised = if side == "left" { hl > hr } else { hr > hl };
        assert!(
            raised,
            "{}: left hand up to {hl:.2} m, right {hr:.2} m",
            w.id
        );
        checked += 1;
    }
    assert!(checked > 40, "only {checked} one-handed windows");
}
