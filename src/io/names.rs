//! Joint names made safe for a file format: bad characters become `_`, duplicates get `_2`, `_3`…

/// Makes each name keep only characters for which `ok` holds (others become `_`), be non-empty,
/// and be unique. Names that are already valid and unique come back unchanged.
pub fn unique_names<'a>(
    names: impl Iterator<Item = &'a str>,
    ok: impl Fn(char) -> bool,
) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for name in names {
        let mut clean: String = name.chars().map(|c| if ok(c) { c } else { '_' }).collect();
        if clean.is_empty() {
            clean.push('_');
        }
        let base = clean.clone();
        let mut n = 2;
        while out.contains(&clean) {
            clean = format!("{base}_{n}");
            n += 1;
        }
        out.push(clean);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn replaces_and_deduplicates() {
        let names = ["a b", "a_b", "ok", ""];
        let out = unique_names(names.into_iter(), |c| c.is_ascii_alphanumeric() || c == '_');
        assert_eq!(out, ["a_b", "a_b_2", "ok", "_"]);
    }
}
