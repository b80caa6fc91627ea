//! Action cues: the few words of a text that decide which motion fits it, read from a closed
//! vocabulary, for retrieval to weigh beside the sentence embedding.
//!
//! all-MiniLM-L6-v2 places "turns left" next to "turns right" and "walks backward" next to
//! "walks" (a cat's "makes a left turn" retrieved a right turn; "the horse backs up" a window
//! that barely moves; "lowers its head" scored 0.43 against "bows down", below every threshold).
//! These cues are the lexical half of a hybrid ranking, as search engines pair a keyword score
//! with a dense one: which actions a text names, and which side.

/// An action a text names.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Action {
    /// Sits, is seated, plops down on its rear.
    Sit,
    /// Lies down.
    Lie,
    /// Stands still, in place, without moving.
    Stand,
    /// Walks, strolls, steps.
    Walk,
    /// Runs, trots, jogs, gallops, sprints, dashes.
    Run,
    /// Jumps, leaps, hops.
    Jump,
    /// Turns, pivots.
    Turn,
    /// Moves backward, backs up.
    Backward,
    /// Moves sideways, sidesteps, walks to the left or right.
    Sideways,
    /// Rears up, stands on its hind legs, begs.
    Rear,
    /// Raises, lifts or waves a limb.
    Raise,
    /// Kicks.
    Kick,
    /// Lowers its head: bows, sniffs, grazes.
    HeadDown,
}

/// Every action, in order.
pub const ACTIONS: [Action; 13] = [
    Action::Sit,
    Action::Lie,
    Action::Stand,
    Action::Walk,
    Action::Run,
    Action::Jump,
    Action::Turn,
    Action::Backward,
    Action::Sideways,
    Action::Rear,
    Action::Raise,
    Action::Kick,
    Action::HeadDown,
];

impl Action {
    /// Whether the action carries the body along or round (walk, run, jump, turn, backward,
    /// sideways).
    pub fn moves(self) -> bool {
        use Action::*;
        matches!(self, Walk | Run | Jump | Turn | Backward | Sideways)
    }

    /// The action's name in reports: its variant in lower case (`walk`, `headdown`).
    pub fn name(self) -> &'static str {
        use Action::*;
        match self {
            Sit => "sit",
            Lie => "lie",
            Stand => "stand",
            Walk => "walk",
            Run => "run",
            Jump => "jump",
            Turn => "turn",
            Backward => "backward",
            Sideways => "sideways",
            Rear => "rear",
            Raise => "raise",
            Kick => "kick",
            HeadDown => "headdown",
        }
    }
}

/// The side a text names.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// Left.
    Left,
    /// Right.
    Right,
    /// Both ("both hands", "both front paws").
    Both,
}

/// The cues of one text.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Cues {
    /// The actions named, one bit per [`ACTIONS`] entry.
    actions: u16,
    /// The side named last, if any.
    pub side: Option<Side>,
    /// The text names the ground or what is on it ("sniffs the ground", "grazes"): a lowered
    /// head goes all the way down.
    pub ground: bool,
}

impl Cues {
    /// No cues.
    pub const NONE: Cues = Cues {
        actions: 0,
        side: None,
        ground: false,
    };

    /// Whether the text names `a`.
    pub fn has(&self, a: Action) -> bool {
        self.actions & bit(a) != 0
    }

    /// The actions named, in [`ACTIONS`] order.
    pub fn actions(&self) -> impl Iterator<Item = Action> + '_ {
        ACTIONS.into_iter().filter(|&a| self.has(a))
    }

    /// Actions both name.
    pub fn shared(&self, other: &Cues) -> u32 {
        (self.actions & other.actions).count_ones()
    }

    /// Actions `self` names that `other` does not.
    pub fn missing_from(&self, other: &Cues) -> u32 {
        (self.actions & !other.actions).count_ones()
    }

    /// Both name a side, and not the same one.
    pub fn side_conflicts(&self, other: &Cues) -> bool {
        matches!((self.side, other.side), (Some(a), Some(b)) if a != b)
    }

    fn add(&mut self, a: Action) {
        self.actions |= bit(a);
    }
}

fn bit(a: Action) -> u16 {
    1 << (a as u16)
}

/// Single words and the action each names.
const WORDS: &[(&str, Action)] = &[
    ("sit", Action::Sit),
    ("sits", Action::Sit),
    ("sitting", Action::Sit),
    ("sat", Action::Sit),
    ("seated", Action::Sit),
    ("plops", Action::Sit),
    ("squats", Action::Sit),
    ("haunches", Action::Sit),
    ("lie", Action::Lie),
    ("lies", Action::Lie),
    ("lying", Action::Lie),
    ("lays", Action::Lie),
    ("sprawls", Action::Lie),
    ("still", Action::Stand),
    ("motionless", Action::Stand),
    ("waits", Action::Stand),
    ("idle", Action::Stand),
    ("walk", Action::Walk),
    ("walks", Action::Walk),
    ("walking", Action::Walk),
    ("strolls", Action::Walk),
    ("stroll", Action::Walk),
    ("ambles", Action::Walk),
    ("wanders", Action::Walk),
    ("steps", Action::Walk),
    ("paces", Action::Walk),
    ("run", Action::Run),
    ("runs", Action::Run),
    ("running", Action::Run),
    ("sprint", Action::Run),
    ("sprints", Action::Run),
    ("dash", Action::Run),
    ("dashes", Action::Run),
    ("gallop", Action::Run),
    ("gallops", Action::Run),
    ("jogs", Action::Run),
    ("trots", Action::Run),
    ("races", Action::Run),
    ("jump", Action::Jump),
    ("jumps", Action::Jump),
    ("jumping", Action::Jump),
    ("leap", Action::Jump),
    ("leaps", Action::Jump),
    ("hops", Action::Jump),
    ("pounces", Action::Jump),
    ("turn", Action::Turn),
    ("turns", Action::Turn),
    ("turning", Action::Turn),
    ("pivots", Action::Turn),
    ("backward", Action::Backward),
    ("backwards", Action::Backward),
    ("reverses", Action::Backward),
    ("retreats", Action::Backward),
    ("sideways", Action::Sideways),
    ("sidesteps", Action::Sideways),
    ("sidestep", Action::Sideways),
    ("strafes", Action::Sideways),
    ("rears", Action::Rear),
    ("begs", Action::Rear),
    ("beg", Action::Rear),
    ("raise", Action::Raise),
    ("raises", Action::Raise),
    ("lift", Action::Raise),
    ("lifts", Action::Raise),
    ("wave", Action::Raise),
    ("waves", Action::Raise),
    ("waving", Action::Raise),
    ("kick", Action::Kick),
    ("kicks", Action::Kick),
    ("kicking", Action::Kick),
    ("bow", Action::HeadDown),
    ("bows", Action::HeadDown),
    ("bowing", Action::HeadDown),
    ("sniff", Action::HeadDown),
    ("sniffs", Action::HeadDown),
    ("graze", Action::HeadDown),
    ("grazes", Action::HeadDown),
    ("grazing", Action::HeadDown),
];

/// Word pairs and the action each names.
const PAIRS: &[(&str, &str, Action)] = &[
    ("in", "place", Action::Stand),
    ("without", "moving", Action::Stand),
    ("stays", "standing", Action::Stand),
    ("remains", "standing", Action::Stand),
    ("backs", "up", Action::Backward),
    ("back", "up", Action::Backward),
    ("backing", "up", Action::Backward),
    ("backs", "away", Action::Backward),
    ("the", "side", Action::Sideways),
    ("rear", "up", Action::Rear),
    ("hind", "legs", Action::Rear),
    ("its", "rear", Action::Sit),
    ("their", "rear", Action::Sit),
    ("his", "rear", Action::Sit),
    ("her", "rear", Action::Sit),
    ("lowers", "its", Action::HeadDown),
    ("lowers", "their", Action::HeadDown),
    ("lowers", "his", Action::HeadDown),
    ("lowers", "her", Action::HeadDown),
    ("head", "down", Action::HeadDown),
    ("paw", "up", Action::Raise),
    ("paws", "up", Action::Raise),
    ("hoof", "up", Action::Raise),
    ("hooves", "up", Action::Raise),
    ("hand", "up", Action::Raise),
    ("hands", "up", Action::Raise),
    ("bends", "down", Action::HeadDown),
];

/// Words that make "to the left / right" name a limb or a turn rather than a sideways path.
const NOT_A_PATH: &[&str] = &[
    "paw", "paws", "leg", "legs", "hand", "hands", "foot", "feet", "arm", "arms", "turn", "turns",
    "turning", "pivots",
];

/// Words that put a lowered head on the ground: sniffing and grazing are done there.
const GROUND: &[&str] = &[
    "sniff", "sniffs", "sniffing", "graze", "grazes", "grazing", "ground", "floor", "grass",
];

/// Words naming an animal's front limbs: raising both of them is rearing up.
const FORELIMBS: &[&str] = &["paws", "forepaws", "forelegs", "hooves", "front"];

/// The cues of `text` (any case; punctuation ignored). Raising both front paws (or forelegs,
/// hooves) is read as [`Action::Rear`]: a quadruped cannot hold both up standing on them.
pub fn cues(text: &str) -> Cues {
    let lower = text.to_lowercase();
    let words: Vec<&str> = lower
        .split(|c: char| !(c.is_alphanumeric() || c == '-'))
        .filter(|w| !w.is_empty())
        .collect();
    let mut out = Cues {
        ground: words.iter().any(|w| GROUND.contains(w)),
        ..Cues::default()
    };
    for w in &words {
        if let Some(&(_, a)) = WORDS.iter().find(|(k, _)| k == w) {
            out.add(a);
        }
        match *w {
            "left" => out.side = Some(Side::Left),
            "right" => out.side = Some(Side::Right),
            "both" => out.side = Some(Side::Both),
            _ => {}
        }
    }
    for p in words.windows(2) {
        if let Some(&(_, _, a)) = PAIRS.iter().find(|(x, y, _)| *x == p[0] && *y == p[1]) {
            out.add(a);
        }
    }
    // "walks to the left" is a sideways path; "turns to the left", "its left paw" are not.
    let path = words
        .windows(3)
        .any(|p| p[0] == "to" && matches!(p[2], "left" | "right"));
    if path && !words.iter().any(|w| NOT_A_PATH.contains(w)) {
        out.add(Action::Sideways);
    }
    // A four-legged animal holds both front paws up only by rearing onto its hind legs.
    let forelimbs = words.iter().any(|w| FORELIMBS.contains(w)) && !words.contains(&"hind");
    if out.has(Action::Raise) && out.side == Some(Side::Both) && forelimbs {
        out.actions &= !bit(Action::Raise);
        out.add(Action::Rear);
        out.side = None;
    }
    // Moving backward or sideways is a way of walking.
    if out.has(Action::Backward) || out.has(Action::Sideways) {
        out.add(Action::Walk);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn actions(text: &str) -> Vec<Action> {
        cues(text).actions().collect()
    }

    #[test]
    fn prompts_name_their_actions() {
        use Action::*;
        assert_eq!(actions("a puppy plops down on its rear"), [Sit]);
        assert_eq!(actions("The horse rears up!"), [Rear]);
        assert_eq!(actions("a bear stands up on its hind legs"), [Rear]);
        assert_eq!(actions("the horse backs up"), [Walk, Backward]);
        assert_eq!(actions("a dog walks backwards"), [Walk, Backward]);
        assert_eq!(actions("a deer waits without moving"), [Stand]);
        assert_eq!(actions("a goat lowers its head to graze"), [HeadDown]);
        assert_eq!(actions("a human bows down sadly"), [HeadDown]);
        assert_eq!(actions("a cat makes a left turn"), [Turn]);
        assert_eq!(
            actions("a dog walks forward, stands in place and then turns toward its right"),
            [Stand, Walk, Turn]
        );
    }

    #[test]
    fn to_the_side_is_a_path_unless_a_limb_or_turn_is_named() {
        use Action::*;
        assert_eq!(actions("a pig steps to the left"), [Walk, Sideways]);
        assert_eq!(actions("someone walks to the right"), [Walk, Sideways]);
        assert_eq!(actions("the dog turns to the right"), [Turn]);
        assert_eq!(actions("a fox lifts its paw to the left"), [Raise]);
    }

    #[test]
    fn both_front_paws_up_is_rearing_and_both_hands_up_a_raise() {
        use Action::*;
        for text in [
            "a dog raises both front paws with a masculine style",
            "the dog lifts both front paws up in a masculine way",
            "a horse lifts both hooves",
            "a dog puts both front paws up in the air in a manly manner",
        ] {
            let c = cues(text);
            assert_eq!(c.actions().collect::<Vec<_>>(), [Rear], "{text}");
            assert_eq!(c.side, None, "{text}");
        }
        assert_eq!(actions("a dog puts its left front paw up"), [Raise]);
        let hands = cues("a person puts both hands up in the air");
        assert_eq!(hands.actions().collect::<Vec<_>>(), [Raise]);
        assert_eq!(hands.side, Some(Side::Both));
        assert_eq!(actions("a dog lifts its right front paw"), [Raise]);
        assert_eq!(actions("a dog lifts both hind paws"), [Raise]);
    }

    #[test]
    fn sides_are_read_and_compared() {
        let right = cues("a bear raises its right paw");
        let left = cues("a person raises their left hand");
        let both = cues("a person raises both hands");
        assert_eq!(right.side, Some(Side::Right));
        assert!(right.side_conflicts(&left));
        assert!(right.side_conflicts(&both));
        assert!(!right.side_conflicts(&cues("a person raises a hand")));
        assert_eq!(right.shared(&left), 1);
        assert_eq!(cues("a dog sits").missing_from(&cues("a dog walks")), 1);
    }
}
