//! The paper's 24 instruction templates (appendix "Instruction Design"): three families of eight,
//! rendered for any number of targets.
//!
//! # Wording
//!
//! For two targets every template renders exactly the paper's sentence with the slots ("...")
//! filled, plus one punctuation rule: **a slot that ends a sentence is followed by a full stop**.
//! The paper's listing writes slots as "...", which swallows the stop: compare "Please find the
//! ... and ... in the environment." with "Please help me locate the ... and ..." and with the
//! mid-text "They sound like ... and ... Can you help me locate them?". The test
//! `tests/paper_templates.rs` checks the 24 two-target sentences against the listing copied from
//! the paper.
//!
//! # Adapting to one or three (or more) targets
//!
//! * Object lists: the paper's "the A and B" becomes "the A" for one target and "the A, the B and
//!   the C" for three; "the A and the B" becomes "the A" / "the A, the B and the C". After a
//!   modifier that covers the whole list ("the visible A and B", "the visually observed A and B")
//!   the article is not repeated: "the visible A, B and C".
//! * Sound lists: "creaking" / "creaking and dragging" / "creaking, dragging and dripping water".
//! * Counts: "both" becomes "the" for one target and "all three" for three ("Find both target
//!   objects" → "Find the target object" / "Find all three target objects"; "Please locate both
//!   sound-emitting objects" → "Please locate the sound-emitting object" / "all three ...").
//! * Number agreement for one target: "where the A is", "report where it is", "It sounds like
//!   ...", "locate it", "the location of the A", "Find the object that is making ... sounds",
//!   "to find the target object".
//! * Templates with a single object slot ("Can you hear where the ... is?", "Listen for the sound
//!   of ... and use it to find the ...", "The ... produces a ... sound. ...", "Find the ... by
//!   observing its shape and appearance.") name one target: they have one variant per target, in
//!   target order (variant 0 names the first target, which is the paper's two-target sentence).
//!
//! Lists use no serial comma. The templates never reorder the targets; the sampler does not
//! either, so the texts for a target list depend on its order.

use crate::category::{Category, Targets};

/// A template family of the paper.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Family {
    /// "General": modality-neutral instructions, used by agents with both audio and vision.
    General,
    /// "Audio-Based Agent": instructions that refer to the targets' sounds.
    Audio,
    /// "Vision-Based Agent": instructions that refer to visual cues.
    Vision,
}

impl Family {
    /// The three families, in the paper's order.
    pub const ALL: [Family; 3] = [Family::General, Family::Audio, Family::Vision];

    /// Lower-case name: `general`, `audio`, `vision`.
    pub const fn name(self) -> &'static str {
        match self {
            Family::General => "general",
            Family::Audio => "audio",
            Family::Vision => "vision",
        }
    }

    /// This family's eight templates, in the paper's order.
    pub fn templates(self) -> &'static [Template] {
        let start = match self {
            Family::General => 0,
            Family::Audio => 8,
            Family::Vision => 16,
        };
        &TEMPLATES[start..start + 8]
    }
}

/// One of the paper's templates.
#[derive(Clone, Copy)]
pub struct Template {
    family: Family,
    number: u8,
    form: Form,
}

/// How a template is filled.
#[derive(Clone, Copy)]
enum Form {
    /// Names every target at once.
    All(fn(&Words<'_>) -> String),
    /// Names a single target: one variant per target.
    Each(fn(Category) -> String),
}

impl Template {
    /// The family this template belongs to.
    pub fn family(&self) -> Family {
        self.family
    }

    /// The template's position in its family's listing in the paper, 1 to 8.
    pub fn number(&self) -> u8 {
        self.number
    }

    /// Whether the template names a single target (one variant per target) rather than all.
    pub fn names_one_target(&self) -> bool {
        matches!(self.form, Form::Each(_))
    }

    /// Number of distinct texts this template renders for `targets`: 1, or one per target for a
    /// single-target template.
    pub fn variants(&self, targets: &Targets) -> usize {
        match self.form {
            Form::All(_) => 1,
            Form::Each(_) => targets.len(),
        }
    }

    /// Renders variant `variant` (see [`Template::variants`]); `None` if out of range.
    pub fn render_variant(&self, targets: &Targets, variant: usize) -> Option<String> {
        match self.form {
            Form::All(f) => (variant == 0).then(|| f(&Words(targets.as_slice()))),
            Form::Each(f) => targets.as_slice().get(variant).map(|&c| f(c)),
        }
    }

    /// The single-target variant's target, if this template names one target.
    pub fn variant_target(&self, targets: &Targets, variant: usize) -> Option<Category> {
        match self.form {
            Form::All(_) => None,
            Form::Each(_) => targets.as_slice().get(variant).copied(),
        }
    }

    /// Every text this template renders for `targets`, in variant order.
    pub fn render(&self, targets: &Targets) -> Vec<String> {
        (0..self.variants(targets))
            .filter_map(|v| self.render_variant(targets, v))
            .collect()
    }
}

impl std::fmt::Debug for Template {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Template({} #{})", self.family.name(), self.number)
    }
}

/// All 24 templates: general 1–8, audio 1–8, vision 1–8.
pub fn templates() -> &'static [Template] {
    &TEMPLATES
}

/// The phrases a multi-target template is built from.
struct Words<'a>(&'a [Category]);

impl Words<'_> {
    fn one(&self) -> bool {
        self.0.len() == 1
    }

    /// `one` for a single target, else `many`.
    fn pick(&self, one: &'static str, many: &'static str) -> &'static str {
        if self.one() { one } else { many }
    }

    /// "the A" / "the A and B" / "the A, the B and the C" (the paper's "the ... and ...").
    fn the_list(&self) -> String {
        if self.0.len() == 2 {
            format!(
                "the {} and {}",
                self.0[0].object_name(),
                self.0[1].object_name()
            )
        } else {
            self.the_each()
        }
    }

    /// "the A" / "the A and the B" / "the A, the B and the C" (the paper's "the ... and the ...").
    fn the_each(&self) -> String {
        join(self.0.iter().map(|c| format!("the {}", c.object_name())))
    }

    /// "A" / "A and B" / "A, B and C": object names after a modifier ("the visible ...").
    fn names(&self) -> String {
        join(self.0.iter().map(|c| c.object_name().to_owned()))
    }

    /// "s1" / "s1 and s2" / "s1, s2 and s3".
    fn sounds(&self) -> String {
        join(self.0.iter().map(|c| c.sound().to_owned()))
    }

    /// "the" / "both" / "all three" (…"target objects").
    fn quantifier(&self) -> String {
        match self.0.len() {
            1 => "the".to_owned(),
            2 => "both".to_owned(),
            n => format!("all {}", number_word(n)),
        }
    }
}

/// English list: "a", "a and b", "a, b and c".
fn join(items: impl Iterator<Item = String>) -> String {
    let items: Vec<String> = items.collect();
    match items.split_last() {
        None => String::new(),
        Some((last, [])) => last.clone(),
        Some((last, rest)) => format!("{} and {last}", rest.join(", ")),
    }
}

fn number_word(n: usize) -> String {
    const WORDS: [&str; 8] = [
        "zero", "one", "two", "three", "four", "five", "six", "seven",
    ];
    WORDS
        .get(n)
        .map_or_else(|| n.to_string(), |w| (*w).to_owned())
}

const fn all(family: Family, number: u8, f: fn(&Words<'_>) -> String) -> Template {
    Template {
        family,
        number,
        form: Form::All(f),
    }
}

const fn each(family: Family, number: u8, f: fn(Category) -> String) -> Template {
    Template {
        family,
        number,
        form: Form::Each(f),
    }
}

use Family::{Audio, General, Vision};

static TEMPLATES: [Template; 24] = [
    // General
    all(General, 1, |w| {
        format!("Please help me locate {}.", w.the_list())
    }),
    all(General, 2, |w| {
        format!(
            "Please help me find where {} {}.",
            w.the_list(),
            w.pick("is", "are")
        )
    }),
    all(General, 3, |w| {
        format!("Your task is to find {} for me.", w.the_list())
    }),
    all(General, 4, |w| {
        format!(
            "Show me the {} of {}.",
            w.pick("location", "locations"),
            w.the_list()
        )
    }),
    all(General, 5, |w| {
        format!("Please find {} in the environment.", w.the_list())
    }),
    all(General, 6, |w| {
        format!(
            "Search for {} and report where {}.",
            w.the_list(),
            w.pick("it is", "they are")
        )
    }),
    all(General, 7, |w| format!("Navigate to {}.", w.the_each())),
    all(General, 8, |w| {
        format!(
            "Find {} target {}: {}.",
            w.quantifier(),
            w.pick("object", "objects"),
            w.the_each()
        )
    }),
    // Audio-Based Agent
    all(Audio, 1, |w| {
        format!(
            "The environment contains sounds from {}. Please locate {} sound-emitting {}.",
            w.sounds(),
            w.quantifier(),
            w.pick("object", "objects")
        )
    }),
    all(Audio, 2, |w| {
        format!(
            "I cannot find {} anymore. {} like {}. Can you help me locate {}?",
            w.the_list(),
            w.pick("It sounds", "They sound"),
            w.sounds(),
            w.pick("it", "them")
        )
    }),
    each(Audio, 3, |c| {
        format!("Can you hear where the {} is?", c.object_name())
    }),
    each(Audio, 4, |c| {
        format!(
            "Listen for the sound of {} and use it to find the {}.",
            c.sound(),
            c.object_name()
        )
    }),
    all(Audio, 5, |w| {
        format!(
            "Find the {} that {} making {} sounds.",
            w.pick("object", "objects"),
            w.pick("is", "are"),
            w.sounds()
        )
    }),
    all(Audio, 6, |w| {
        format!("Use the audio cues to locate {}.", w.the_list())
    }),
    all(Audio, 7, |w| {
        format!(
            "Follow the sounds associated with {} to find the target {}.",
            w.sounds(),
            w.pick("object", "objects")
        )
    }),
    each(Audio, 8, |c| {
        format!(
            "The {} produces a {} sound. Please locate it using the sound cue.",
            c.object_name(),
            c.sound()
        )
    }),
    // Vision-Based Agent
    all(Vision, 1, |w| {
        format!("Based on the visual observation, find {}.", w.the_list())
    }),
    all(Vision, 2, |w| {
        format!("Look for {} in the scene.", w.the_list())
    }),
    all(Vision, 3, |w| {
        format!("Use visual cues to locate {}.", w.the_list())
    }),
    all(Vision, 4, |w| {
        format!("Search the environment for the visible {}.", w.names())
    }),
    each(Vision, 5, |c| {
        format!(
            "Find the {} by observing its shape and appearance.",
            c.object_name()
        )
    }),
    all(Vision, 6, |w| {
        format!("Watch for visual evidence of {}.", w.the_list())
    }),
    all(Vision, 7, |w| {
        format!("Inspect the scene and locate {}.", w.the_list())
    }),
    all(Vision, 8, |w| {
        format!("Navigate toward the visually observed {}.", w.names())
    }),
];

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    fn targets(ids: &[&str]) -> Targets {
        Targets::parse(ids).unwrap()
    }

    #[test]
    fn families_hold_eight_numbered_templates() {
        for family in Family::ALL {
            let ts = family.templates();
            assert_eq!(ts.len(), 8);
            for (i, t) in ts.iter().enumerate() {
                assert_eq!(t.family(), family);
                assert_eq!(usize::from(t.number()), i + 1);
            }
        }
    }

    #[test]
    fn one_target_adaptations() {
        let t = targets(&["sink"]);
        let g = Family::General.templates();
        assert_eq!(g[1].render(&t), ["Please help me find where the sink is."]);
        assert_eq!(g[3].render(&t), ["Show me the location of the sink."]);
        assert_eq!(
            g[5].render(&t),
            ["Search for the sink and report where it is."]
        );
        assert_eq!(g[7].render(&t), ["Find the target object: the sink."]);
        let a = Family::Audio.templates();
        assert_eq!(
            a[0].render(&t),
            ["The environment contains sounds from dripping water. \
                 Please locate the sound-emitting object."]
        );
        assert_eq!(
            a[1].render(&t),
            [
                "I cannot find the sink anymore. It sounds like dripping water. \
                 Can you help me locate it?"
            ]
        );
        assert_eq!(
            a[4].render(&t),
            ["Find the object that is making dripping water sounds."]
        );
        assert_eq!(
            a[6].render(&t),
            ["Follow the sounds associated with dripping water to find the target object."]
        );
    }

    #[test]
    fn three_target_adaptations() {
        let t = targets(&["chair", "table", "chest_of_drawers"]);
        let g = Family::General.templates();
        assert_eq!(
            g[0].render(&t),
            ["Please help me locate the chair, the table and the chest of drawers."]
        );
        assert_eq!(
            g[7].render(&t),
            ["Find all three target objects: the chair, the table and the chest of drawers."]
        );
        let a = Family::Audio.templates();
        assert_eq!(
            a[0].render(&t),
            [
                "The environment contains sounds from dragging, clattering silverware and \
                 sliding drawers. Please locate all three sound-emitting objects."
            ]
        );
        assert_eq!(
            a[2].render(&t),
            [
                "Can you hear where the chair is?",
                "Can you hear where the table is?",
                "Can you hear where the chest of drawers is?"
            ]
        );
        let v = Family::Vision.templates();
        assert_eq!(
            v[3].render(&t),
            ["Search the environment for the visible chair, table and chest of drawers."]
        );
    }

    #[test]
    fn variants_are_bounded() {
        let t = targets(&["bed", "counter"]);
        for tpl in templates() {
            let n = tpl.variants(&t);
            assert_eq!(n, if tpl.names_one_target() { 2 } else { 1 });
            assert!(tpl.render_variant(&t, n).is_none());
            assert_eq!(tpl.variant_target(&t, 0).is_some(), tpl.names_one_target());
        }
    }
}
