//! The two-target rendering of every template is the paper's sentence (appendix "Insturction
//! Design" of the CRONA paper, copied verbatim below) with its slots filled, plus the documented
//! punctuation rule: a slot that ends a sentence is followed by a full stop.

use crona_lang::{Category, Family, Targets};

/// Slot fillers, in slot order: O1/O2 = first/second object name, S1/S2 = their sounds,
/// L = the object list "A and B" (General 6 has one slot for both objects: "... and report where
/// they are").
#[derive(Clone, Copy)]
enum Slot {
    O1,
    O2,
    S1,
    S2,
    L,
}
use Slot::{L, O1, O2, S1, S2};

const PAPER: [(Family, &str, &[Slot]); 24] = [
    (
        Family::General,
        "Please help me locate the ... and ...",
        &[O1, O2],
    ),
    (
        Family::General,
        "Please help me find where the ... and ... are.",
        &[O1, O2],
    ),
    (
        Family::General,
        "Your task is to find the ... and ... for me.",
        &[O1, O2],
    ),
    (
        Family::General,
        "Show me the locations of the ... and ...",
        &[O1, O2],
    ),
    (
        Family::General,
        "Please find the ... and ... in the environment.",
        &[O1, O2],
    ),
    (
        Family::General,
        "Search for the ... and report where they are.",
        &[L],
    ),
    (
        Family::General,
        "Navigate to the ... and the ...",
        &[O1, O2],
    ),
    (
        Family::General,
        "Find both target objects: the ... and the ...",
        &[O1, O2],
    ),
    (
        Family::Audio,
        "The environment contains sounds from ... and ... Please locate both sound-emitting objects.",
        &[S1, S2],
    ),
    (
        Family::Audio,
        "I cannot find the ... and ... anymore. They sound like ... and ... Can you help me locate them?",
        &[O1, O2, S1, S2],
    ),
    (Family::Audio, "Can you hear where the ... is?", &[O1]),
    (
        Family::Audio,
        "Listen for the sound of ... and use it to find the ...",
        &[S1, O1],
    ),
    (
        Family::Audio,
        "Find the objects that are making ... and ... sounds.",
        &[S1, S2],
    ),
    (
        Family::Audio,
        "Use the audio cues to locate the ... and ...",
        &[O1, O2],
    ),
    (
        Family::Audio,
        "Follow the sounds associated with ... and ... to find the target objects.",
        &[S1, S2],
    ),
    (
        Family::Audio,
        "The ... produces a ... sound. Please locate it using the sound cue.",
        &[O1, S1],
    ),
    (
        Family::Vision,
        "Based on the visual observation, find the ... and ...",
        &[O1, O2],
    ),
    (
        Family::Vision,
        "Look for the ... and ... in the scene.",
        &[O1, O2],
    ),
    (
        Family::Vision,
        "Use visual cues to locate the ... and ...",
        &[O1, O2],
    ),
    (
        Family::Vision,
        "Search the environment for the visible ... and ...",
        &[O1, O2],
    ),
    (
        Family::Vision,
        "Find the ... by observing its shape and appearance.",
        &[O1],
    ),
    (
        Family::Vision,
        "Watch for visual evidence of the ... and ...",
        &[O1, O2],
    ),
    (
        Family::Vision,
        "Inspect the scene and locate the ... and ...",
        &[O1, O2],
    ),
    (
        Family::Vision,
        "Navigate toward the visually observed ... and ...",
        &[O1, O2],
    ),
];

/// The paper's line with its slots filled for targets (a, b), adding the full stop after a slot
/// that ends a sentence (end of line, or followed by a capitalised word).
fn expected(line: &str, slots: &[Slot], a: Category, b: Category) -> String {
    let parts: Vec<&str> = line.split("...").collect();
    assert_eq!(parts.len(), slots.len() + 1, "slot count of {line:?}");
    let mut out = parts[0].to_owned();
    for (slot, rest) in slots.iter().zip(&parts[1..]) {
        out += &match slot {
            O1 => a.object_name().to_owned(),
            O2 => b.object_name().to_owned(),
            S1 => a.sound().to_owned(),
            S2 => b.sound().to_owned(),
            L => format!("{} and {}", a.object_name(), b.object_name()),
        };
        let ends_sentence =
            rest.is_empty() || rest.starts_with(' ') && rest[1..].starts_with(char::is_uppercase);
        if ends_sentence {
            out.push('.');
        }
        out += rest;
    }
    out
}

fn check_pair(a: Category, b: Category) {
    let targets = Targets::new([a, b]).expect("two distinct categories");
    let mut lines = PAPER.iter();
    for family in Family::ALL {
        for template in family.templates() {
            let (paper_family, line, slots) = lines.next().expect("24 paper lines");
            assert_eq!(*paper_family, family);
            // Variant 0 names the first target in single-slot templates: the paper's sentence.
            let got = template
                .render_variant(&targets, 0)
                .expect("variant 0 exists");
            assert_eq!(got, expected(line, slots, a, b), "{template:?}");
            if template.names_one_target() {
                // The second variant is the same sentence about the second target.
                let second = template
                    .render_variant(&targets, 1)
                    .expect("variant 1 exists");
                assert_eq!(second, expected(line, slots, b, a), "{template:?}");
            }
        }
    }
}

#[test]
fn two_target_rendering_is_the_papers_text() {
    check_pair(Category::Bed, Category::Counter);
    check_pair(Category::Picture, Category::Table);
    check_pair(Category::ChestOfDrawers, Category::Sink);
}

#[test]
fn apartment_examples_read_as_expected() {
    let t = Targets::parse(&["bed", "counter"]).expect("valid");
    let audio = Family::Audio.templates();
    assert_eq!(
        audio[1].render(&t),
        [
            "I cannot find the bed and counter anymore. They sound like creaking and coin dropping. \
          Can you help me locate them?"
        ]
    );
    assert_eq!(
        audio[7].render(&t),
        [
            "The bed produces a creaking sound. Please locate it using the sound cue.",
            "The counter produces a coin dropping sound. Please locate it using the sound cue."
        ]
    );
}
