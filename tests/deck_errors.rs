//! The bad-deck corpus: every file under tests/decks/bad/ states, in `#! LINE:COL MESSAGE
//! [| HELP]` lines, the diagnostics `demdeck check` must report (position in that file;
//! `-` for a deck-wide problem). One test walks them all, so a new case is a new file.

use demdeck::scene::check;
use std::path::Path;

struct Expect {
    loc: Option<String>,
    message: String,
    help: Option<String>,
}

fn expectations(text: &str) -> Vec<Expect> {
    text.lines()
        .filter_map(|l| l.strip_prefix("#! "))
        .map(|l| {
            let (loc, rest) = l.split_once(' ').expect("`#! LOC MESSAGE`");
            let (message, help) = match rest.split_once(" | ") {
                Some((m, h)) => (m.to_string(), Some(h.to_string())),
                None => (rest.to_string(), None),
            };
            Expect {
                loc: (loc != "-").then(|| loc.to_string()),
                message,
                help,
            }
        })
        .collect()
}

#[test]
fn every_bad_deck_reports_the_expected_diagnostic_at_the_expected_place() {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/decks/bad");
    let out = std::env::temp_dir().join("demdeck-bad-deck-out");
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    files.sort();
    assert!(
        files.len() >= 25,
        "the corpus has {} decks, expected at least 25",
        files.len()
    );
    let mut failures = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let expect = expectations(&text);
        assert!(
            !expect.is_empty(),
            "{} has no `#!` expectation",
            f.display()
        );
        let (sources, result) = check::diagnose(f, &[], &out);
        let diags = match result {
            Ok(_) => {
                failures.push(format!("{}: accepted, but expected an error", f.display()));
                continue;
            }
            Err(d) => d,
        };
        let rendered = diags.render(&sources, false);
        for e in &expect {
            let found = diags.errors().any(|d| {
                let loc_ok = match (&e.loc, d.location(&sources)) {
                    (None, None) => true,
                    (Some(want), Some(got)) => got == format!("{}:{want}", f.display()),
                    _ => false,
                };
                let help_ok = e
                    .help
                    .as_ref()
                    .is_none_or(|h| d.help.as_deref().is_some_and(|dh| dh.contains(h)));
                loc_ok && d.message.contains(&e.message) && help_ok
            });
            if !found {
                failures.push(format!(
                    "{}: expected `{}` at {}{}\n  got:\n{rendered}",
                    f.display(),
                    e.message,
                    e.loc.as_deref().unwrap_or("(no location)"),
                    e.help
                        .as_ref()
                        .map(|h| format!(" with help `{h}`"))
                        .unwrap_or_default()
                ));
            }
        }
    }
    assert!(
        failures.is_empty(),
        "{} of {} bad decks misreported:\n{}",
        failures.len(),
        files.len(),
        failures.join("\n")
    );
}

#[test]
fn every_shipped_deck_passes_check() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let out = std::env::temp_dir().join("demdeck-good-deck-out");
    let decks = ["decks", "decks/bench"].map(|d| std::fs::read_dir(root.join(d)).unwrap());
    for e in decks.into_iter().flatten() {
        let f = e.unwrap().path();
        if f.extension().is_some_and(|x| x == "deck") {
            let (sources, result) = check::diagnose(&f, &[], &out);
            if let Err(d) = result {
                panic!(
                    "{} fails check:\n{}",
                    f.display(),
                    d.render(&sources, false)
                );
            }
        }
    }
}
