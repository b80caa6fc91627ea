//! Reading a prompt as a timeline: the actions it names, in the order they happen, each with
//! its share of the clip or its own time span.
//!
//! Two forms are read:
//! - **Sentences.** "a dog walks forward, then sits down" is two segments. Segments are split at
//!   "then", "and then", "next", "afterwards", "finally", "before" and "after" (which puts its
//!   clause first), at semicolons, and at commas between clauses that each name an action
//!   ([`crate::text::cues`]). "twice", "three times", "N times" and "again" repeat a segment;
//!   "back and forth" walks out, turns round and walks back; "and" splits only between a change
//!   of posture and an action ("stands up and walks away"). A segment without its own subject
//!   ("sits down", "it sits down") takes the first segment's ("a dog").
//! - **Timelines.** Segments separated by `;`, each `text # start # end` (seconds, the STMC
//!   form) or `text # seconds` (a duration): `a dog walks # 0 # 3; sits down # 3 # 6`. Times are
//!   checked: numbers, increasing, no overlap (simultaneous tracks are not supported yet) and no
//!   gap. A segment whose text is itself a sequence is read as one, its parts sharing its time.
//!
//! Segments of a sentence share the clip equally, a repeated one counting once per repeat.
//! What each segment means for the body (a change of posture, a state held) is
//! [`crate::text::posture`]'s.

use crate::species::Species;

use super::cues::cues;
use super::posture::{intent, Intent};
use super::prompt;
use super::words::{find_words, squeeze};

/// Most segments one prompt may hold.
pub const MAX_SEGMENTS: usize = 64;

/// When a segment happens.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Timing {
    /// A share of the clip: segments split what the explicit spans leave in proportion to it.
    Share(f64),
    /// Seconds from the clip's start.
    Span {
        /// Start, seconds.
        start: f64,
        /// End, seconds.
        end: f64,
    },
    /// A duration, seconds, following the segment before.
    Lasts(f64),
}

/// One segment of a timeline.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// The segment as a sentence of its own, with its subject ("a dog sits down").
    pub text: String,
    /// When it happens.
    pub timing: Timing,
}

/// A prompt read as segments in time order.
#[derive(Clone, Debug, PartialEq)]
pub struct Timeline {
    /// The segments, at least one.
    pub segments: Vec<Segment>,
}

impl Timeline {
    /// Whether the timeline is the prompt as one segment.
    pub fn is_single(&self) -> bool {
        self.segments.len() == 1
    }

    /// Each segment's `(start, end)` in seconds over a clip of `seconds`: explicit spans and
    /// durations as given, shares splitting the rest; the last segment runs to the clip's end.
    /// `Err` names the segment whose times do not fit the clip.
    pub fn layout(&self, seconds: f64) -> Result<Vec<(f64, f64)>, String> {
        let fixed: f64 = self
            .segments
            .iter()
            .map(|s| match s.timing {
                Timing::Span { start, end } => end - start,
                Timing::Lasts(d) => d,
                Timing::Share(_) => 0.0,
            })
            .sum();
        let shares: f64 = self
            .segments
            .iter()
            .map(|s| match s.timing {
                Timing::Share(w) => w,
                _ => 0.0,
            })
            .sum();
        if fixed > seconds + 1e-6 {
            return Err(format!(
                "the timeline lasts {fixed} s, longer than the clip's {seconds} s (set seconds to \
                 at least {fixed})"
            ));
        }
        let free = seconds - fixed;
        let mut out = Vec::with_capacity(self.segments.len());
        let mut t = 0.0;
        for s in &self.segments {
            let (start, end) = match s.timing {
                Timing::Span { start, end } => (start, end),
                Timing::Lasts(d) => (t, t + d),
                Timing::Share(w) => (t, t + free * w / shares),
            };
            out.push((start, end));
            t = end;
        }
        if let Some(last) = out.last_mut() {
            last.1 = seconds;
        }
        Ok(out)
    }
}

/// The timeline of `text` (a prompt already checked by [`prompt::check`]); `species` is the
/// registry, to find the subject by. `Err` says what is wrong with an explicit timeline.
pub fn read(text: &str, species: &[Species]) -> Result<Timeline, String> {
    let segments = if text.contains('#') {
        explicit(text)?
    } else {
        sentence(text)
    };
    if segments.len() > MAX_SEGMENTS {
        return Err(format!(
            "prompt has {} segments (at most {MAX_SEGMENTS})",
            segments.len()
        ));
    }
    // The first segment that names its subject gives it ("a cat" in "after walking, a cat
    // sits down").
    let subject = segments.iter().find_map(|s| {
        prompt::subject(&s.text, species).map(|x| s.text[..x.span.1].trim().to_string())
    });
    let segments = segments
        .into_iter()
        .map(|s| Segment {
            text: with_subject(&s.text, subject.as_deref()),
            ..s
        })
        .collect();
    Ok(Timeline { segments })
}

/// `text # start # end` or `text # seconds` segments separated by `;`.
fn explicit(text: &str) -> Result<Vec<Segment>, String> {
    let mut out: Vec<Segment> = Vec::new();
    let mut end_before = 0.0;
    for (i, part) in text
        .split(';')
        .enumerate()
        .filter(|(_, p)| !p.trim().is_empty())
    {
        let fields: Vec<&str> = part.split('#').map(str::trim).collect();
        let n = i + 1;
        let number = |s: &str| -> Result<f64, String> {
            s.trim_end_matches('s')
                .trim()
                .parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| {
                    format!("timeline segment {n}: {s:?} is not a time in seconds (expected a number ≥ 0)")
                })
        };
        if fields[0].is_empty() {
            return Err(format!("timeline segment {n} has no text before '#'"));
        }
        let timing = match fields[1..] {
            [d] => {
                let d = number(d)?;
                if d <= 0.0 {
                    return Err(format!("timeline segment {n} lasts 0 s (expected more)"));
                }
                Timing::Lasts(d)
            }
            [s, e] => {
                let (start, end) = (number(s)?, number(e)?);
                if end <= start {
                    return Err(format!(
                        "timeline segment {n} ends at {end} s, not after its start at {start} s"
                    ));
                }
                if start < end_before - 1e-6 {
                    return Err(format!(
                        "timeline segment {n} starts at {start} s, before the segment before it \
                         ends at {end_before} s (overlapping segments are not supported yet)"
                    ));
                }
                if start > end_before + 1e-6 {
                    return Err(format!(
                        "timeline segment {n} starts at {start} s, leaving a gap after {end_before} s \
                         (start it where the one before ends)"
                    ));
                }
                Timing::Span { start, end }
            }
            [] => Timing::Share(1.0),
            _ => {
                return Err(format!(
                    "timeline segment {n} {:?} has {} '#' fields (expected `text # start # end` \
                     or `text # seconds`)",
                    part.trim(),
                    fields.len() - 1
                ))
            }
        };
        end_before = match timing {
            Timing::Span { end, .. } => end,
            Timing::Lasts(d) => end_before + d,
            Timing::Share(_) => end_before,
        };
        out.push(Segment {
            text: fields[0].to_string(),
            timing,
        });
    }
    if out.is_empty() {
        return Err("the timeline has no segments".into());
    }
    // A segment that is itself a sequence ("walks, then sits down # 0 # 4") is read as one,
    // its parts sharing its time equally.
    Ok(out.into_iter().flat_map(nested).collect())
}

/// `segment` read as a sentence: its parts, each an equal share of its time.
fn nested(segment: Segment) -> Vec<Segment> {
    let parts = sentence(&segment.text);
    let n = parts.len() as f64;
    if parts.len() < 2 {
        return vec![segment];
    }
    parts
        .into_iter()
        .enumerate()
        .map(|(i, p)| Segment {
            text: p.text,
            timing: match segment.timing {
                Timing::Span { start, end } => {
                    let at = |k: f64| start + (end - start) * k / n;
                    Timing::Span {
                        start: at(i as f64),
                        end: at(i as f64 + 1.0),
                    }
                }
                Timing::Lasts(d) => Timing::Lasts(d / n),
                Timing::Share(w) => Timing::Share(w / n),
            },
        })
        .collect()
}

/// Words that join two clauses in time order ("A then B").
const THEN: [&str; 6] = [
    "and then",
    "then",
    "next",
    "afterwards",
    "finally",
    "and finally",
];

/// Words a clause may open with that only say when it happens.
const LEADING: [&str; 7] = [
    "and",
    "then",
    "next",
    "afterwards",
    "finally",
    "before",
    "after",
];

/// A sentence's segments: clauses in time order, repeats expanded.
fn sentence(text: &str) -> Vec<Segment> {
    let mut clauses: Vec<String> = Vec::new();
    for part in text.split(';') {
        for piece in split_commas(part) {
            for clause in split_words(&piece) {
                clauses.extend(split_and(&clause));
            }
        }
    }
    let mut out = Vec::new();
    for c in clauses {
        for t in expand(&c) {
            out.push(Segment {
                text: t,
                timing: Timing::Share(1.0),
            });
        }
    }
    if out.is_empty() {
        out.push(Segment {
            text: text.trim().to_string(),
            timing: Timing::Share(1.0),
        });
    }
    out
}

/// `text` split at commas between clauses that each name an action ("a dog walks, sits, then
/// lies down"); a comma inside a noun phrase ("a big, brown dog walks") stays.
fn split_commas(text: &str) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for piece in text.split(',') {
        let names_action = |s: &str| cues(s).actions().next().is_some() || starts_with_then(s);
        match out.last_mut() {
            Some(last) if !(names_action(last) && names_action(piece)) => {
                last.push(',');
                last.push_str(piece);
            }
            _ => out.push(piece.to_string()),
        }
    }
    out
}

fn starts_with_then(s: &str) -> bool {
    let lower = s.trim().to_lowercase();
    THEN.iter()
        .chain(&["before", "after"])
        .any(|w| lower.starts_with(&format!("{w} ")))
}

/// `text` split at the time words of [`THEN`], "before" and "after" (the clause after "after"
/// happens first).
fn split_words(text: &str) -> Vec<String> {
    let words: Vec<&str> = text.split_whitespace().collect();
    let lower: Vec<String> = words.iter().map(|w| w.to_lowercase()).collect();
    let mut cuts: Vec<(usize, usize, bool)> = Vec::new(); // (first word, words, reversed)
    let mut i = 0;
    while i < words.len() {
        let two = lower.get(i + 1).map(|n| format!("{} {n}", lower[i]));
        let (len, reversed) = match (lower[i].as_str(), two.as_deref()) {
            (_, Some("and then" | "and finally")) => (2, false),
            ("then" | "next" | "afterwards" | "finally" | "before", _) => (1, false),
            ("after", _) => (1, true),
            _ => (0, false),
        };
        // A time word that starts the text or ends it joins nothing.
        if len > 0 && i > 0 && i + len < words.len() {
            cuts.push((i, len, reversed));
            i += len;
        } else {
            i += 1;
        }
    }
    let mut out: Vec<String> = Vec::new();
    let mut from = 0;
    let mut reverse_next = false;
    for &(at, len, reversed) in &cuts {
        push_clause(&mut out, &words[from..at], reverse_next);
        reverse_next = reversed;
        from = at + len;
    }
    push_clause(&mut out, &words[from..], reverse_next);
    out
}

/// `clause` split at an "and" between a change of posture and an action ("stands up and walks
/// away", "walks over and lies down"); "walks and turns right" (both standing) and "lies down and
/// falls asleep" (the second keeps the posture) stay whole.
fn split_and(clause: &str) -> Vec<String> {
    let words: Vec<&str> = clause.split_whitespace().collect();
    for (i, w) in words.iter().enumerate() {
        if !w.eq_ignore_ascii_case("and") || i == 0 || i + 1 == words.len() {
            continue;
        }
        let (left, right) = (words[..i].join(" "), words[i + 1..].join(" "));
        let (a, b) = (intent(&left), intent(&right));
        let change = |x: Intent| matches!(x, Intent::Change { .. });
        if a != b && a != Intent::Keep && b != Intent::Keep && (change(a) || change(b)) {
            let mut out = vec![left];
            out.extend(split_and(&right));
            return out;
        }
    }
    vec![clause.to_string()]
}

/// Appends the clause of `words` (before the one last pushed when `first`).
fn push_clause(out: &mut Vec<String>, words: &[&str], first: bool) {
    // A clause that opens with a time word ("and finally lies down", after a comma) drops it.
    let opening = words
        .iter()
        .take_while(|w| LEADING.contains(&w.to_lowercase().as_str()))
        .count();
    let clause = words[opening..]
        .join(" ")
        .trim_matches(|c: char| c == ',' || c.is_whitespace())
        .to_string();
    if clause.is_empty() {
        return;
    }
    match (first, out.len()) {
        (true, n) if n > 0 => out.insert(n - 1, clause),
        _ => out.push(clause),
    }
}

/// A clause with its repeats expanded: "jumps twice" → two "jumps"; "walks back and forth" →
/// out, round and back.
fn expand(clause: &str) -> Vec<String> {
    let lower = clause.to_lowercase();
    if let Some(at) = lower.find("back and forth") {
        let out = format!(
            "{}forward{}",
            &clause[..at],
            &clause[at + "back and forth".len()..]
        );
        let turn = "turns around".to_string();
        return vec![out.clone(), turn, out];
    }
    const COUNTS: [(&str, usize); 9] = [
        ("twice", 2),
        ("two times", 2),
        ("three times", 3),
        ("thrice", 3),
        ("four times", 4),
        ("five times", 5),
        ("2 times", 2),
        ("3 times", 3),
        ("4 times", 4),
    ];
    for (words, n) in COUNTS {
        if let Some(at) = find_words(&lower, words) {
            let once = squeeze(&format!("{}{}", &clause[..at], &clause[at + words.len()..]));
            return vec![once; n];
        }
    }
    if let Some(at) = find_words(&lower, "again") {
        let once = squeeze(&format!(
            "{}{}",
            &clause[..at],
            &clause[at + "again".len()..]
        ));
        return vec![once.clone(), once];
    }
    vec![clause.to_string()]
}

/// Determiners and pronouns a clause with its own subject starts with.
const OWN_SUBJECT: [&str; 9] = ["a", "an", "the", "this", "that", "my", "our", "one", "some"];

/// Pronouns standing for the subject.
const PRONOUNS: [&str; 4] = ["it", "he", "she", "they"];

/// `clause` with `subject` put in front when it has none of its own, or in place of a pronoun.
fn with_subject(clause: &str, subject: Option<&str>) -> String {
    let clause = squeeze(clause);
    let Some(subject) = subject else {
        return clause;
    };
    let first = clause
        .split_whitespace()
        .next()
        .unwrap_or("")
        .to_lowercase();
    if OWN_SUBJECT.contains(&first.as_str()) || clause.starts_with(subject) {
        clause
    } else if PRONOUNS.contains(&first.as_str()) {
        format!("{subject}{}", &clause[first.len()..])
    } else {
        format!("{subject} {clause}")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn texts(prompt: &str) -> Vec<String> {
        let registry = crate::species::builtin().expect("species");
        read(prompt, &registry)
            .expect("reads")
            .segments
            .into_iter()
            .map(|s| s.text)
            .collect()
    }

    #[test]
    fn sentences_split_in_time_order_with_their_subject() {
        assert_eq!(
            texts("a dog walks forward, then sits down"),
            ["a dog walks forward", "a dog sits down"]
        );
        assert_eq!(
            texts("the horse trots, then stops and stands still"),
            ["the horse trots", "the horse stops and stands still"]
        );
        assert_eq!(
            texts("a cat sits down after walking to the left"),
            ["a cat walking to the left", "a cat sits down"]
        );
        assert_eq!(
            texts("a fox sniffs the ground before it lies down"),
            ["a fox sniffs the ground", "a fox lies down"]
        );
        assert_eq!(
            texts("a dog stands up and walks away"),
            ["a dog stands up", "a dog walks away"]
        );
        assert_eq!(
            texts("a dog walks, sits, and finally lies down"),
            ["a dog walks", "a dog sits", "a dog lies down"]
        );
    }

    #[test]
    fn single_actions_and_noun_phrases_stay_whole() {
        for p in [
            "a dog jumps up and down",
            "a big, brown dog walks forward",
            "a dog walks and turns right",
            "a cat lies down and falls asleep",
            "then",
        ] {
            assert_eq!(texts(p), [p], "{p}");
        }
    }

    #[test]
    fn counts_repeat_and_back_and_forth_turns_round() {
        assert_eq!(
            texts("a wolf jumps twice"),
            ["a wolf jumps", "a wolf jumps"]
        );
        assert_eq!(texts("a dog barks three times").len(), 3);
        assert_eq!(
            texts("a dog walks back and forth"),
            [
                "a dog walks forward",
                "a dog turns around",
                "a dog walks forward"
            ]
        );
    }

    #[test]
    fn a_timeline_segment_that_is_a_sequence_shares_its_time() {
        let registry = crate::species::builtin().unwrap();
        let t = read(
            "a dog walks, then sits down # 0 # 4; runs # 4 # 8",
            &registry,
        )
        .unwrap();
        let texts: Vec<&str> = t.segments.iter().map(|s| s.text.as_str()).collect();
        assert_eq!(texts, ["a dog walks", "a dog sits down", "a dog runs"]);
        assert_eq!(t.layout(8.0).unwrap(), [(0.0, 2.0), (2.0, 4.0), (4.0, 8.0)]);
        let d = read("a dog jumps twice # 3; lies down # 2", &registry).unwrap();
        assert_eq!(d.layout(5.0).unwrap(), [(0.0, 1.5), (1.5, 3.0), (3.0, 5.0)]);
    }

    #[test]
    fn explicit_timelines_keep_their_times_and_refuse_bad_ones() {
        let registry = crate::species::builtin().expect("species");
        let t = read("a dog walks # 0 # 3; sits down # 3 # 5", &registry).expect("reads");
        assert_eq!(t.segments[1].text, "a dog sits down");
        assert_eq!(t.layout(6.0).expect("fits"), [(0.0, 3.0), (3.0, 6.0)]);
        let d = read("a dog walks # 2; a dog runs", &registry).expect("reads");
        assert_eq!(d.layout(6.0).expect("fits"), [(0.0, 2.0), (2.0, 6.0)]);
        for (bad, says) in [
            ("walk # 0 # x", "not a time"),
            ("walk # 3 # 1", "not after its start"),
            ("walk # 0 # 3; sit # 2 # 4", "overlapping"),
            ("walk # 0 # 3; sit # 4 # 5", "gap"),
            ("walk # 1 # 2 # 3", "'#' fields"),
            (" # 3", "no text"),
        ] {
            let e = read(bad, &registry).expect_err(bad);
            assert!(e.contains(says), "{bad}: {e}");
        }
        let long = read("a dog walks # 0 # 8", &registry).expect("reads");
        assert!(long.layout(6.0).expect_err("too long").contains("longer"));
    }

    #[test]
    fn shares_split_the_clip_evenly() {
        let registry = crate::species::builtin().expect("species");
        let t = read("a wolf jumps twice, then runs", &registry).expect("reads");
        let l = t.layout(6.0).expect("fits");
        assert_eq!(l.len(), 3);
        assert!(
            (l[0].1 - 2.0).abs() < 1e-9 && (l[2].0 - 4.0).abs() < 1e-9,
            "{l:?}"
        );
    }
}
