//! Property: a human caption swapped to an animal and back returns the original subject and
//! body words, for every species and every body word.

use proptest::prelude::*;

use omg::text::prompt::{to_animal, to_human};
use omg::text::words::BODY;

proptest! {
    #![proptest_config(ProptestConfig::with_cases(200))]
    #[test]
    fn human_to_animal_to_human_is_identity(
        subject in 0usize..6,
        verb in 0usize..4,
        side in 0usize..3,
        body in 0usize..BODY.len(),
        body2 in 0usize..BODY.len(),
        species in 0usize..17,
        capital in any::<bool>(),
    ) {
        let subjects = [("a man", "his", "man"), ("a woman", "her", "woman"), ("a person", "their", "person"),
                        ("someone", "their", "someone"), ("the man", "his", "man"), ("the girl", "her", "girl")];
        let (s, p, noun) = subjects[subject];
        let verbs = ["waves", "raises", "lifts", "shakes"];
        let sides = ["left ", "right ", ""];
        let mut caption = format!("{s} {} {p} {}{} and then lowers {p} {}", verbs[verb], sides[side], BODY[body].0, BODY[body2].0);
        if capital {
            caption = caption[..1].to_uppercase() + &caption[1..];
        }
        let registry = omg::species::builtin().unwrap();
        let animal = &registry[species].name;
        let swapped = to_animal(&caption, animal, &registry);
        prop_assert!(swapped.contains(animal.as_str()), "{}", swapped);
        prop_assert!(!swapped.contains(&format!(" {p} ")) || p == "its", "{}", swapped);
        let back = to_human(&swapped, noun, &registry);
        prop_assert_eq!(back, caption);
    }
}
