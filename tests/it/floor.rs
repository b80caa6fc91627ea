//! Generated clips keep their tails and heads above the floor: through the real binary and the
//! shipped checkpoint, the clips where a dog's motion on a bigger species put them deepest
//! under it (a lying lion's tail tip 0.52 m, a rearing horse's head 0.69 m, before
//! `generate::floor`). Needs the text model (skipped with a reason otherwise).

use omg::generate::floor::free_chains;
use omg::motion::fk;

use super::util::{generate_bvh, have_text_model, scratch};

#[test]
fn tails_and_heads_stay_above_the_floor() {
    if !have_text_model() {
        return;
    }
    let dir = scratch();
    for (prompt, species) in [
        ("a lion lies down", "lion"),
        ("the horse rears up", "horse"),
    ] {
        let args = ["--species", species, "--formats", "bvh"];
        let file = generate_bvh(&[&[prompt], &args[..]].concat(), &dir.path().join(species));
        // The species' own skeleton (with its roles) for the chains; the file's for the pose.
        let skeleton = omg::species::find(species).unwrap().skeleton().unwrap();
        let chains = free_chains(&skeleton);
        assert_eq!(chains.len(), 2, "{species}: tail and neck");
        let mut w = Vec::new();
        let mut lowest = (f64::INFINITY, String::new(), 0);
        for f in 0..file.clip.frames() {
            fk::pose_world(&file.skeleton, &file.clip, f, &mut w);
            for &c in &chains {
                // The chain's joints and the tip of its last bone.
                let mut j = c.0;
                loop {
                    let joint = &file.skeleton.joints()[j];
                    let tip = joint.end_site.map(|e| w[j].translation + w[j].rotation * e);
                    for p in [Some(w[j].translation), tip].into_iter().flatten() {
                        if p.y < lowest.0 {
                            lowest = (p.y, joint.name.clone(), f);
                        }
                    }
                    match file.skeleton.children(omg::motion::skeleton::JointId(j)) {
                        [next] => j = next.0,
                        _ => break,
                    }
                }
            }
        }
        assert!(
            lowest.0 > -1e-3,
            "{prompt}: {} at {:.3} m on frame {}",
            lowest.1,
            lowest.0,
            lowest.2
        );
    }
}
