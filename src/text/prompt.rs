//! Prompt understanding: find the subject of a prompt at word level, and rewrite prompts between
//! people and animals (subject, pronouns and body words), keeping left and right.
//!
//! Matching is by whole words, case-insensitive, with possessives ("A Lion's"): "dogma" and
//! "catch" are not species. Multi-word synonyms ("grizzly bear", "wolf pup") win over single words.

use crate::species::Species;

use super::words::{pronoun, pronoun_role, Gender, Role, ANIMAL_ONLY, BODY, HUMAN_NOUNS};

/// What the subject of a prompt is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SubjectKind {
    /// A person, with the gender of the word used.
    Human(Gender),
    /// A species from the registry, by registry name.
    Species(String),
}

/// The subject of a prompt: what it is and which words name it.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Subject {
    /// Person or species.
    pub kind: SubjectKind,
    /// The words as written, e.g. `"wolf pup"` or `"Lion's"`.
    pub text: String,
    /// Byte range of those words in the prompt.
    pub span: (usize, usize),
}

/// A word of a prompt: its byte range and lowercase form without a possessive `'s`.
#[derive(Clone, Debug)]
struct Word {
    start: usize,
    end: usize,
    base: String,
    possessive: bool,
}

fn words(text: &str) -> Vec<Word> {
    let mut out = Vec::new();
    let mut start = None;
    let is_word = |c: char| c.is_alphanumeric() || c == '\'' || c == '’' || c == '-';
    for (i, c) in text
        .char_indices()
        .chain(std::iter::once((text.len(), ' ')))
    {
        match (start, is_word(c)) {
            (None, true) => start = Some(i),
            (Some(s), false) => {
                let raw = text[s..i].trim_matches(|c| c == '\'' || c == '’' || c == '-');
                let s2 = s + text[s..i].find(raw).unwrap_or(0);
                if !raw.is_empty() {
                    let lower = raw.to_lowercase();
                    let (base, possessive) =
                        match lower.strip_suffix("'s").or(lower.strip_suffix("’s")) {
                            Some(b) => (b.to_string(), true),
                            None => (lower.clone(), false),
                        };
                    out.push(Word {
                        start: s2,
                        end: s2 + raw.len(),
                        base,
                        possessive,
                    });
                }
                start = None;
            }
            _ => {}
        }
    }
    out
}

/// Every species synonym as words, longest first: (words, species name).
fn synonyms(species: &[Species]) -> Vec<(Vec<String>, String)> {
    let mut out: Vec<(Vec<String>, String)> = species
        .iter()
        .flat_map(|s| {
            s.synonyms.iter().map(|syn| {
                (
                    syn.split_whitespace().map(str::to_string).collect(),
                    s.name.clone(),
                )
            })
        })
        .collect();
    out.sort_by_key(|(w, _)| std::cmp::Reverse(w.len()));
    out
}

fn human_gender(word: &str) -> Option<Gender> {
    HUMAN_NOUNS
        .iter()
        .find(|(w, _)| *w == word)
        .map(|(_, g)| *g)
}

/// Finds the subject: the first species synonym or human noun in the prompt. The pronouns
/// he/she/they count only as the first word ("She waves").
fn find(
    text: &str,
    ws: &[Word],
    syns: &[(Vec<String>, String)],
) -> Option<(Subject, usize, usize)> {
    for i in 0..ws.len() {
        for (syn, name) in syns {
            let n = syn.len();
            if i + n > ws.len() {
                continue;
            }
            let hit = (0..n).all(|k| {
                let w = &ws[i + k];
                w.base == syn[k] && (k + 1 == n || !w.possessive)
            });
            if hit {
                let span = (ws[i].start, ws[i + n - 1].end);
                let subject = Subject {
                    kind: SubjectKind::Species(name.clone()),
                    text: text[span.0..span.1].to_string(),
                    span,
                };
                return Some((subject, i, i + n));
            }
        }
        let w = &ws[i];
        let pronoun_word = matches!(w.base.as_str(), "he" | "she" | "they");
        if let Some(g) = human_gender(&w.base) {
            if !pronoun_word || i == 0 {
                let span = (w.start, w.end);
                let subject = Subject {
                    kind: SubjectKind::Human(g),
                    text: text[span.0..span.1].to_string(),
                    span,
                };
                return Some((subject, i, i + 1));
            }
        }
    }
    None
}

/// The subject of `text` among people and the `species` registry.
pub fn subject(text: &str, species: &[Species]) -> Option<Subject> {
    find(text, &words(text), &synonyms(species)).map(|(s, _, _)| s)
}

/// Nouns used without an article.
fn bare(noun: &str) -> bool {
    matches!(
        noun,
        "someone" | "somebody" | "he" | "she" | "they" | "people"
    )
}

fn article_for(noun: &str) -> &'static str {
    match noun.chars().next() {
        Some('a' | 'e' | 'i' | 'o' | 'u') => "an",
        _ => "a",
    }
}

fn capitalise(s: &str) -> String {
    let mut c = s.chars();
    match c.next() {
        Some(f) => f.to_uppercase().chain(c).collect(),
        None => String::new(),
    }
}

/// Which way body words are mapped.
#[derive(Clone, Copy, PartialEq, Eq)]
enum Direction {
    ToAnimal,
    ToHuman,
}

/// Rewrites `text`: the subject becomes `noun` (with `gender`, `None` for an animal), pronouns
/// after the subject follow, body words are mapped in `direction`.
fn rewrite(
    text: &str,
    noun: &str,
    gender: Option<Gender>,
    direction: Direction,
    species: &[Species],
) -> String {
    let ws = words(text);
    let Some((subject, first, after)) = find(text, &ws, &synonyms(species)) else {
        return text.to_string();
    };
    let mut out = String::with_capacity(text.len() + 16);
    // Subject: a bare word (someone, she) takes no article; a noun after a bare one gets "a";
    // an adjacent a/an is fixed for the new noun.
    let adjacent = (first > 0 && matches!(ws[first - 1].base.as_str(), "a" | "an" | "the"))
        .then(|| ws[first - 1].clone());
    let was_bare = bare(&ws[first].base);
    let (start, phrase) = match &adjacent {
        Some(a) if bare(noun) => (a.start, noun.to_string()),
        Some(a) if a.base == "the" => (subject.span.0, noun.to_string()),
        Some(a) => (a.start, format!("{} {noun}", article_for(noun))),
        None if was_bare && !bare(noun) => {
            (subject.span.0, format!("{} {noun}", article_for(noun)))
        }
        None => (subject.span.0, noun.to_string()),
    };
    let mut phrase = phrase;
    if ws[after - 1].possessive {
        phrase.push_str("'s");
    }
    out.push_str(&text[..start]);
    let upper = text[start..].chars().next().is_some_and(char::is_uppercase);
    out.push_str(&if upper { capitalise(&phrase) } else { phrase });
    let mut cursor = subject.span.1;
    // The rest: pronouns and body words.
    let mut i = after;
    while i < ws.len() {
        let w = &ws[i];
        let body: Option<(usize, &str)> = match direction {
            Direction::ToAnimal => BODY
                .iter()
                .find(|(h, _)| w.base == *h)
                .map(|(_, a)| (1, *a)),
            Direction::ToHuman => BODY
                .iter()
                .map(|(h, a)| (*a, *h))
                .chain(ANIMAL_ONLY.iter().copied())
                .find_map(|(a, h)| {
                    let parts: Vec<&str> = a.split(' ').collect();
                    let n = parts.len();
                    let hit = i + n <= ws.len() && (0..n).all(|k| ws[i + k].base == parts[k]);
                    hit.then_some((n, h))
                }),
        };
        let replacement = if let Some((n, word)) = body {
            Some((n, word.to_string()))
        } else if let Some(mut role) = pronoun_role(&w.base) {
            if w.base == "her" {
                let next_is_word = ws.get(i + 1).is_some_and(|n| {
                    text[w.end..n.start].trim().is_empty()
                        && !matches!(
                            n.base.as_str(),
                            "and" | "then" | "while" | "as" | "before" | "after" | "to" | "with"
                        )
                });
                if !next_is_word {
                    role = Role::Object;
                }
            }
            Some((1, pronoun(gender, role).to_string()))
        } else {
            None
        };
        if let Some((n, word)) = replacement {
            let (s, e) = (w.start, ws[i + n - 1].end);
            out.push_str(&text[cursor..s]);
            let upper = text[s..].chars().next().is_some_and(char::is_uppercase);
            out.push_str(&if upper { capitalise(&word) } else { word });
            cursor = e;
            i += n;
        } else {
            i += 1;
        }
    }
    out.push_str(&text[cursor..]);
    out
}

/// `text` with the words left and right swapped (whole words, any case, the case kept):
/// the caption of a motion's mirror image.
pub fn mirrored(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut word = String::new();
    let flush = |word: &mut String, out: &mut String| {
        let other = match word.to_lowercase().as_str() {
            "left" => Some("right"),
            "right" => Some("left"),
            _ => None,
        };
        match other {
            Some(o) if word.chars().all(char::is_uppercase) => out.push_str(&o.to_uppercase()),
            Some(o) if word.starts_with(char::is_uppercase) => out.push_str(&capitalise(o)),
            Some(o) => out.push_str(o),
            None => out.push_str(word),
        }
        word.clear();
    };
    for ch in text.chars() {
        if ch.is_alphanumeric() {
            word.push(ch);
        } else {
            flush(&mut word, &mut out);
            out.push(ch);
        }
    }
    flush(&mut word, &mut out);
    out
}

/// The animal version of a human caption: "a man kicks with his left leg" → "a horse kicks
/// with its left hind leg" (`noun` = "horse").
pub fn to_animal(text: &str, noun: &str, species: &[Species]) -> String {
    rewrite(text, noun, None, Direction::ToAnimal, species)
}

/// The human version of an animal prompt, for finding a matching human motion: "a bear waves its
/// right paw" → "a person waves their right hand". `noun` picks the person word (its gender sets
/// the pronouns); `"person"` is the usual choice.
pub fn to_human(text: &str, noun: &str, species: &[Species]) -> String {
    let gender = human_gender(noun).unwrap_or(Gender::Neutral);
    rewrite(text, noun, Some(gender), Direction::ToHuman, species)
}

/// Longest accepted prompt, in characters.
pub const MAX_PROMPT_CHARS: usize = 1000;

/// Why `text` cannot be a prompt (empty, only spaces, control characters such as NUL, longer
/// than [`MAX_PROMPT_CHARS`]), or `None` if it can.
pub fn check(text: &str) -> Option<String> {
    if text.trim().is_empty() {
        return Some(
            "prompt is empty (expected a sentence such as \"a dog walks forward\")".into(),
        );
    }
    if let Some(c) = text.chars().find(|c| c.is_control()) {
        return Some(format!(
            "prompt {text:?} holds the control character {c:?} (expected plain text)"
        ));
    }
    let n = text.chars().count();
    if n > MAX_PROMPT_CHARS {
        return Some(format!(
            "prompt is {n} characters long (at most {MAX_PROMPT_CHARS})"
        ));
    }
    None
}

/// The prompt as used for `target`: if it names another species or a person, the subject is
/// rewritten to the target's name (the job's species wins); otherwise it is kept.
pub fn for_species(text: &str, target: &Species, species: &[Species]) -> String {
    match subject(text, species).map(|s| s.kind) {
        Some(SubjectKind::Species(name)) if name == target.name => text.to_string(),
        Some(_) => to_animal(text, &target.name, species),
        None => text.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mirrored_captions_swap_left_and_right_only() {
        assert_eq!(
            mirrored("Left turn, then a dog lifts its right paw; leftover rights"),
            "Right turn, then a dog lifts its left paw; leftover rights"
        );
        assert_eq!(
            mirrored("a pup walks to the LEFT"),
            "a pup walks to the RIGHT"
        );
        assert_eq!(
            mirrored(&mirrored("turns right, left")),
            "turns right, left"
        );
    }

    fn reg() -> Vec<Species> {
        crate::species::builtin().unwrap()
    }

    fn kind(text: &str) -> Option<(SubjectKind, String)> {
        subject(text, &reg()).map(|s| (s.kind, s.text))
    }

    #[test]
    fn finds_subjects_at_word_level() {
        let dog = SubjectKind::Species("dog".into());
        assert_eq!(
            kind("a dog jumps over a log"),
            Some((dog.clone(), "dog".into()))
        );
        assert_eq!(kind("The Puppy runs"), Some((dog, "Puppy".into())));
        assert_eq!(
            kind("A Lion's tail swings"),
            Some((SubjectKind::Species("lion".into()), "Lion's".into()))
        );
        assert_eq!(kind("a grizzly bear waves").unwrap().1, "grizzly bear");
        assert_eq!(kind("dogma is a catch-22"), None);
        assert_eq!(
            kind("someone waves").unwrap().0,
            SubjectKind::Human(Gender::Neutral)
        );
        assert_eq!(
            kind("She walks in a circle").unwrap().0,
            SubjectKind::Human(Gender::Female)
        );
        assert_eq!(kind("a catwalk model struts"), None);
        assert_eq!(kind("the bulldozer moves"), None);
    }

    #[test]
    fn rewrites_between_people_and_animals() {
        let r = reg();
        assert_eq!(
            to_human("a bear waves its right paw", "person", &r),
            "a person waves their right hand"
        );
        assert_eq!(
            to_animal("a man kicks with his left leg", "horse", &r),
            "a horse kicks with its left hind leg"
        );
        assert_eq!(
            to_animal("Someone raises both arms", "dog", &r),
            "A dog raises both front legs"
        );
        assert_eq!(
            to_animal("an old man bows", "horse", &r),
            "an old horse bows"
        );
        assert_eq!(to_animal("a man waves", "elk", &r), "an elk waves");
        assert_eq!(
            to_human("the dog shakes its muzzle", "someone", &r),
            "someone shakes their face"
        );
        assert_eq!(
            to_human("A Lion's paws are raised", "man", &r),
            "A man's hands are raised"
        );
        assert_eq!(
            to_animal(
                "a woman waves at her friend and then her hand drops",
                "cat",
                &r
            ),
            "a cat waves at its friend and then its front paw drops"
        );
    }

    #[test]
    fn the_jobs_species_wins() {
        let r = reg();
        let horse = r.iter().find(|s| s.name == "horse").unwrap();
        assert_eq!(
            for_species("a dog jumps over a log", horse, &r),
            "a horse jumps over a log"
        );
        assert_eq!(
            for_species("a stallion rears", horse, &r),
            "a stallion rears"
        );
        assert_eq!(
            for_species("a person waves their hand", horse, &r),
            "a horse waves its front paw"
        );
        assert_eq!(
            for_species("jumps over a log", horse, &r),
            "jumps over a log"
        );
    }
}
