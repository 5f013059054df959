//! Target categories (the benchmark's seven sounding object categories) and validated target
//! lists.

use std::fmt;
use std::str::FromStr;

use crate::error::{LangError, Result};

/// A sounding target category of the benchmark. Each has an object name (as it appears in an
/// instruction) and a sound description (what the source plays, as it appears in the audio
/// templates).
///
/// | category           | object name        | sound description          | benchmark sound       |
/// |--------------------|--------------------|----------------------------|-----------------------|
/// | `picture`          | picture            | camera shutter clicking    | camera shutter        |
/// | `sink`             | sink               | dripping water             | dripping water        |
/// | `bed`              | bed                | creaking                   | creaking              |
/// | `counter`          | counter            | coin dropping              | coin dropping         |
/// | `table`            | table              | clattering silverware      | silverware dropping   |
/// | `chair`            | chair              | dragging                   | dragging              |
/// | `chest_of_drawers` | chest of drawers   | sliding drawers            | pulling drawers       |
///
/// The descriptions are noun phrases that also work as a noun modifier, so they read well in every
/// audio template: "They sound like coin dropping and creaking", "Listen for the sound of dripping
/// water", "Find the objects that are making creaking and dragging sounds", "The chair produces a
/// dragging sound". None starts with a vowel, so "a … sound" never needs "an" (a unit test checks).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Category {
    /// A picture; sounds like a camera shutter.
    Picture,
    /// A sink; dripping water.
    Sink,
    /// A bed; creaking.
    Bed,
    /// A kitchen counter; coins dropping.
    Counter,
    /// A table; silverware dropping.
    Table,
    /// A chair; being dragged.
    Chair,
    /// A chest of drawers; drawers being pulled.
    ChestOfDrawers,
}

impl Category {
    /// All seven categories, in the order of the table above.
    pub const ALL: [Category; 7] = [
        Category::Picture,
        Category::Sink,
        Category::Bed,
        Category::Counter,
        Category::Table,
        Category::Chair,
        Category::ChestOfDrawers,
    ];

    /// The canonical identifier (`snake_case`), as used in scene files and on the command line.
    pub const fn id(self) -> &'static str {
        match self {
            Category::Picture => "picture",
            Category::Sink => "sink",
            Category::Bed => "bed",
            Category::Counter => "counter",
            Category::Table => "table",
            Category::Chair => "chair",
            Category::ChestOfDrawers => "chest_of_drawers",
        }
    }

    /// The object's name as written in an instruction ("chest of drawers").
    pub const fn object_name(self) -> &'static str {
        match self {
            Category::ChestOfDrawers => "chest of drawers",
            other => other.id(),
        }
    }

    /// The sound description substituted into the audio templates.
    pub const fn sound(self) -> &'static str {
        match self {
            Category::Picture => "camera shutter clicking",
            Category::Sink => "dripping water",
            Category::Bed => "creaking",
            Category::Counter => "coin dropping",
            Category::Table => "clattering silverware",
            Category::Chair => "dragging",
            Category::ChestOfDrawers => "sliding drawers",
        }
    }

    /// Every accepted identifier, for error messages.
    pub fn allowed_ids() -> Vec<&'static str> {
        Category::ALL.iter().map(|c| c.id()).collect()
    }
}

impl fmt::Display for Category {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.id())
    }
}

impl FromStr for Category {
    type Err = LangError;

    /// Parses the canonical identifier; surrounding whitespace and ASCII case are ignored, and the
    /// object name ("chest of drawers") is accepted too.
    fn from_str(s: &str) -> Result<Self> {
        let key = s.trim().to_ascii_lowercase();
        Category::ALL
            .into_iter()
            .find(|c| c.id() == key || c.object_name() == key)
            .ok_or_else(|| LangError::UnknownCategory {
                given: s.to_owned(),
                allowed: Category::allowed_ids(),
            })
    }
}

/// A validated, ordered list of distinct targets (at least one). The order matters: the
/// instruction names the targets in this order.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub struct Targets(Vec<Category>);

impl Targets {
    /// Validates a target list: non-empty, no category twice.
    pub fn new(targets: impl IntoIterator<Item = Category>) -> Result<Self> {
        let targets: Vec<Category> = targets.into_iter().collect();
        if targets.is_empty() {
            return Err(LangError::NoTargets);
        }
        for (i, t) in targets.iter().enumerate() {
            if targets[..i].contains(t) {
                return Err(LangError::DuplicateTarget(t.id()));
            }
        }
        Ok(Targets(targets))
    }

    /// A list known to be valid (the crate's own constants).
    pub(crate) fn from_validated(targets: Vec<Category>) -> Self {
        debug_assert!(Targets::new(targets.iter().copied()).is_ok());
        Targets(targets)
    }

    /// Parses and validates category identifiers, e.g. `["chair", "table", "chest_of_drawers"]`.
    pub fn parse<S: AsRef<str>>(ids: &[S]) -> Result<Self> {
        let parsed = ids
            .iter()
            .map(|s| s.as_ref().parse())
            .collect::<Result<Vec<Category>>>()?;
        Targets::new(parsed)
    }

    /// The targets, in order.
    pub fn as_slice(&self) -> &[Category] {
        &self.0
    }

    /// Number of targets (at least 1).
    pub fn len(&self) -> usize {
        self.0.len()
    }

    /// Always false: a `Targets` holds at least one category. Present for API symmetry.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }
}

impl TryFrom<&[Category]> for Targets {
    type Error = LangError;

    fn try_from(value: &[Category]) -> Result<Self> {
        Targets::new(value.iter().copied())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn ids_round_trip_and_unknown_lists_allowed() {
        for c in Category::ALL {
            assert_eq!(c.id().parse::<Category>().unwrap(), c);
            assert_eq!(c.object_name().parse::<Category>().unwrap(), c);
        }
        assert_eq!(
            " Chest_Of_Drawers ".parse::<Category>().unwrap(),
            Category::ChestOfDrawers
        );
        let err = "sofa".parse::<Category>().unwrap_err();
        let msg = err.to_string();
        assert!(matches!(err, LangError::UnknownCategory { .. }));
        for c in Category::ALL {
            assert!(msg.contains(c.id()), "{msg}");
        }
    }

    #[test]
    fn sound_descriptions_take_the_article_a() {
        for c in Category::ALL {
            let first = c.sound().chars().next().unwrap();
            assert!(
                !"aeiou".contains(first),
                "{c}: 'a {} sound' would need 'an'",
                c.sound()
            );
        }
    }

    #[test]
    fn target_lists_are_validated() {
        assert!(matches!(Targets::new([]), Err(LangError::NoTargets)));
        assert!(matches!(
            Targets::parse(&["bed", "table", "bed"]),
            Err(LangError::DuplicateTarget("bed"))
        ));
        assert!(matches!(
            Targets::parse(&["bed", "lamp"]),
            Err(LangError::UnknownCategory { .. })
        ));
        let t = Targets::parse(&["chair", "table"]).unwrap();
        assert_eq!(t.as_slice(), &[Category::Chair, Category::Table]);
        assert_eq!(t.len(), 2);
    }
}
