//! Messages for a name that is not there: every candidate when there are few, else the
//! nearest ones by edit distance ("did you mean …"), so that the name meant is never cut off
//! a list.

use crate::multibody::{FrameKind, Model};

/// Up to this many candidates are all listed.
const LIST_ALL: usize = 12;
/// Beyond [`LIST_ALL`], the nearest this many.
const NEAREST: usize = 5;

/// Levenshtein distance between `a` and `b`, case-insensitive, in characters.
fn edit_distance(a: &str, b: &str) -> usize {
    let a: Vec<char> = a.to_lowercase().chars().collect();
    let b: Vec<char> = b.to_lowercase().chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.iter().enumerate() {
        let mut diagonal = row[0];
        row[0] = i + 1;
        for (j, cb) in b.iter().enumerate() {
            let substitution = diagonal + usize::from(ca != cb);
            diagonal = row[j + 1];
            row[j + 1] = substitution.min(row[j] + 1).min(row[j + 1] + 1);
        }
    }
    row[b.len()]
}

/// What to tell about `name` among `candidates` (what they are: `what`, e.g. "frames"):
/// all of them when there are at most twelve, else "did you mean" the five nearest by edit
/// distance, with the count.
pub fn candidates_hint(name: &str, what: &str, candidates: &[&str]) -> String {
    if candidates.is_empty() {
        return format!("there are no {what}");
    }
    if candidates.len() <= LIST_ALL {
        return format!("the {what}: {}", quoted(candidates.iter().copied()));
    }
    let mut ranked: Vec<(usize, &str)> = candidates
        .iter()
        .map(|c| (edit_distance(name, c), *c))
        .collect();
    // Stable: equally near names keep their order (the model's).
    ranked.sort_by_key(|(d, _)| *d);
    format!(
        "did you mean {}? ({} {what} in all)",
        quoted(ranked.iter().take(NEAREST).map(|(_, c)| *c)),
        candidates.len()
    )
}

fn quoted<'a>(names: impl Iterator<Item = &'a str>) -> String {
    names
        .map(|n| format!("`{n}`"))
        .collect::<Vec<_>>()
        .join(", ")
}

/// Why `name` is not a moving joint of `model`: a fixed joint has no coordinate; otherwise
/// the moving joints ([`candidates_hint`]).
pub fn not_a_moving_joint(model: &Model, name: &str) -> String {
    if model
        .frames()
        .iter()
        .any(|f| f.kind == FrameKind::FixedJoint && f.name == name)
    {
        return format!(
            "`{name}` is a fixed joint: it has no coordinate (nor motor); name a moving joint"
        );
    }
    let joints: Vec<&str> = model.joints().iter().map(|j| j.name.as_str()).collect();
    format!(
        "no such joint ({})",
        candidates_hint(name, "moving joints", &joints)
    )
}

/// Why `name` is not a frame of `model` ([`candidates_hint`] over every frame).
pub fn not_a_frame(model: &Model, name: &str) -> String {
    let frames: Vec<&str> = model.frames().iter().map(|f| f.name.as_str()).collect();
    candidates_hint(name, "frames", &frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn edit_distance_counts_insertions_deletions_and_substitutions() {
        assert_eq!(edit_distance("tool0", "tool0"), 0);
        assert_eq!(edit_distance("tool", "tool0"), 1);
        assert_eq!(edit_distance("Tool0", "tool0"), 0);
        assert_eq!(edit_distance("tol0", "tool0"), 1);
        assert_eq!(edit_distance("kitten", "sitting"), 3);
        assert_eq!(edit_distance("", "abc"), 3);
    }

    #[test]
    fn few_candidates_are_all_listed_many_are_ranked() {
        assert_eq!(
            candidates_hint("x", "frames", &["a", "b"]),
            "the frames: `a`, `b`"
        );
        // 21 frames, the one meant last: it is named first, not cut off.
        let mut many: Vec<String> = (0..20).map(|k| format!("link{k}_visual")).collect();
        many.push("tool0".into());
        let refs: Vec<&str> = many.iter().map(String::as_str).collect();
        let hint = candidates_hint("tool_0", "frames", &refs);
        assert!(hint.starts_with("did you mean `tool0`"), "{hint}");
        assert!(hint.ends_with("(21 frames in all)"), "{hint}");
        assert_eq!(hint.matches('`').count(), 2 * NEAREST, "{hint}");
    }
}
