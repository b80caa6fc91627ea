//! Word tables for prompt rewriting: human subjects, pronouns, and body words that map between
//! people and quadrupeds.

/// Grammatical gender of a human subject, which picks its pronouns.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Gender {
    /// he / him / his / himself.
    Male,
    /// she / her / her / herself.
    Female,
    /// they / them / their / themselves.
    Neutral,
}

/// Nouns that name a human subject, with their gender.
pub const HUMAN_NOUNS: [(&str, Gender); 22] = [
    ("person", Gender::Neutral),
    ("someone", Gender::Neutral),
    ("somebody", Gender::Neutral),
    ("human", Gender::Neutral),
    ("individual", Gender::Neutral),
    ("figure", Gender::Neutral),
    ("character", Gender::Neutral),
    ("child", Gender::Neutral),
    ("kid", Gender::Neutral),
    ("people", Gender::Neutral),
    ("man", Gender::Male),
    ("boy", Gender::Male),
    ("guy", Gender::Male),
    ("gentleman", Gender::Male),
    ("he", Gender::Male),
    ("woman", Gender::Female),
    ("girl", Gender::Female),
    ("lady", Gender::Female),
    ("she", Gender::Female),
    ("they", Gender::Neutral),
    ("dancer", Gender::Neutral),
    ("athlete", Gender::Neutral),
];

/// Pronoun roles.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// he, she, they, it.
    Subject,
    /// him, her, them, it.
    Object,
    /// his, her, their, its.
    Possessive,
    /// himself, herself, themselves, itself.
    Reflexive,
}

/// The pronoun of `gender` (`None`: an animal, "it") in `role`.
pub fn pronoun(gender: Option<Gender>, role: Role) -> &'static str {
    match (gender, role) {
        (None, Role::Subject | Role::Object) => "it",
        (None, Role::Possessive) => "its",
        (None, Role::Reflexive) => "itself",
        (Some(Gender::Male), Role::Subject) => "he",
        (Some(Gender::Male), Role::Object) => "him",
        (Some(Gender::Male), Role::Possessive) => "his",
        (Some(Gender::Male), Role::Reflexive) => "himself",
        (Some(Gender::Female), Role::Subject) => "she",
        (Some(Gender::Female), Role::Object | Role::Possessive) => "her",
        (Some(Gender::Female), Role::Reflexive) => "herself",
        (Some(Gender::Neutral), Role::Subject) => "they",
        (Some(Gender::Neutral), Role::Object) => "them",
        (Some(Gender::Neutral), Role::Possessive) => "their",
        (Some(Gender::Neutral), Role::Reflexive) => "themselves",
    }
}

/// The role of a pronoun word, `None` if it is not one. "her" is possessive before a word and
/// an object otherwise (decided by the caller).
pub fn pronoun_role(word: &str) -> Option<Role> {
    Some(match word {
        "he" | "she" | "they" | "it" => Role::Subject,
        "him" | "them" => Role::Object,
        "his" | "their" | "its" | "her" => Role::Possessive,
        "himself" | "herself" | "themselves" | "itself" => Role::Reflexive,
        _ => return None,
    })
}

/// Body words: (human, animal), singular and plural, longest animal phrases first. Human → animal
/// → human returns the original words.
pub const BODY: [(&str, &str); 10] = [
    ("hands", "front paws"),
    ("hand", "front paw"),
    ("arms", "front legs"),
    ("arm", "front leg"),
    ("feet", "hind paws"),
    ("foot", "hind paw"),
    ("legs", "hind legs"),
    ("leg", "hind leg"),
    ("face", "snout"),
    ("fingers", "claws"),
];

/// Animal body words with no fixed human partner, mapped one way (animal → human).
pub const ANIMAL_ONLY: [(&str, &str); 7] = [
    ("paws", "hands"),
    ("paw", "hand"),
    ("muzzle", "face"),
    ("back legs", "legs"),
    ("back leg", "leg"),
    ("forelegs", "arms"),
    ("foreleg", "arm"),
];

/// Byte offset of the first `words` in `lower` that starts and ends at word boundaries.
pub fn find_words(lower: &str, words: &str) -> Option<usize> {
    lower.match_indices(words).map(|(i, _)| i).find(|&i| {
        let before = lower[..i].chars().next_back();
        let after = lower[i + words.len()..].chars().next();
        !before.is_some_and(char::is_alphanumeric) && !after.is_some_and(char::is_alphanumeric)
    })
}

/// `text` with runs of spaces made one and the ends trimmed.
pub fn squeeze(text: &str) -> String {
    text.split_whitespace().collect::<Vec<_>>().join(" ")
}
