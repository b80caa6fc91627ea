//! Text: the sentence encoder (all-MiniLM-L6-v2 in candle), its embedding cache, and prompt
//! understanding (subjects, human ↔ animal rewriting).

pub mod cache;
pub mod cues;
pub mod encoder;
pub mod posture;
pub mod prompt;
pub mod sequence;
pub mod shape;
pub mod words;
