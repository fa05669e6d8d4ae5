//! Which objects a term is about: `*`, `class:NAME`, `id:NAME`.

use crate::scene::Scene;
use std::fmt;

/// One selector of a term; a term's selectors are united.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Selector {
    /// `*`: every movable object.
    All,
    /// `class:NAME`: the movable objects of one class.
    Class(String),
    /// `id:NAME`: one movable object.
    Id(String),
}

/// A selector string that is not of the form `*`, `class:NAME` or `id:NAME`.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("selector {0:?} is not `*`, `class:NAME` or `id:NAME`")]
pub struct BadSelector(pub String);

impl Selector {
    /// Parses `*`, `class:NAME` or `id:NAME` (NAME non-empty).
    pub fn parse(s: &str) -> Result<Selector, BadSelector> {
        let bad = || BadSelector(s.to_string());
        if s == "*" {
            return Ok(Selector::All);
        }
        let (key, name) = s.split_once(':').ok_or_else(bad)?;
        if name.is_empty() {
            return Err(bad());
        }
        match key {
            "class" => Ok(Selector::Class(name.to_string())),
            "id" => Ok(Selector::Id(name.to_string())),
            _ => Err(bad()),
        }
    }

    fn matches(&self, id: &str, class: &str) -> bool {
        match self {
            Selector::All => true,
            Selector::Class(c) => c == class,
            Selector::Id(i) => i == id,
        }
    }
}

impl fmt::Display for Selector {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Selector::All => f.write_str("*"),
            Selector::Class(c) => write!(f, "class:{c}"),
            Selector::Id(i) => write!(f, "id:{i}"),
        }
    }
}

/// The indices (into [`Scene::objects`]) of the movable objects any of `selectors` picks, in
/// scene order, each once.
pub fn select(scene: &Scene, selectors: &[Selector]) -> Vec<usize> {
    scene
        .objects
        .iter()
        .enumerate()
        .filter(|(_, o)| selectors.iter().any(|s| s.matches(&o.id, &o.class)))
        .map(|(i, _)| i)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_the_three_forms() {
        assert_eq!(Selector::parse("*"), Ok(Selector::All));
        assert_eq!(
            Selector::parse("class:plate"),
            Ok(Selector::Class("plate".into()))
        );
        assert_eq!(Selector::parse("id:a:b"), Ok(Selector::Id("a:b".into())));
        assert!(Selector::parse("plate").is_err());
        assert!(Selector::parse("class:").is_err());
        assert!(Selector::parse("kind:x").is_err());
    }
}
