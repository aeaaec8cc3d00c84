//! Property tests: decks made from the grammar's building blocks (real and misspelt command
//! names, keywords, numbers with units, `${...}` expressions, strings, stray characters,
//! continuations) never make parsing, scene building or trial insertion panic, and every
//! diagnostic points into its file. Valid material / contact / template lines round-trip
//! to the SI values they state.

use demdeck::deck::units::UNITS;
use demdeck::deck::{self, Diagnostics, SourceMap};
use demdeck::scene::plan::Plan;
use demdeck::scene::registry::COMMANDS;
use demdeck::scene::{Amount, Scene, build, check};
use proptest::prelude::*;
use proptest::sample::select;
use proptest::strategy::Union;

/// Keywords and names the commands understand, so that random lines get past the first
/// token of a builder.
const WORDS: &[&str] = &[
    "density",
    "youngs",
    "poisson",
    "default",
    "kn",
    "en",
    "mu",
    "muroll",
    "limit_force",
    "rolling_force",
    "rolling_cap",
    "rolling_torsion",
    "rolling_wall_spin",
    "relative",
    "own",
    "on",
    "off",
    "total",
    "elastic",
    "sphere",
    "diameter",
    "radius",
    "material",
    "plane",
    "cylinder",
    "box",
    "point",
    "normal",
    "axis",
    "center",
    "extent",
    "side",
    "inside",
    "outside",
    "pack",
    "at",
    "region",
    "template",
    "fraction",
    "count",
    "mass",
    "velocity",
    "auto",
    "hdf5",
    "every",
    "file",
    "fields",
    "id",
    "position",
    "omega",
    "force",
    "kinetic",
    "overlap",
    "contacts",
    "rebound",
    "until",
    "rest",
    "hold",
    "max",
    "x",
    "y",
    "z",
    "pom",
    "steel",
    "p5",
    "floor",
    "d",
];

/// A valid scene for the random lines to extend or break.
const BASE: &str = "variable d 5 mm
domain -0.05 0.05 -0.05 0.05 0 0.2
material pom density 1430 kg/m3 youngs 2.84 GPa poisson 0.35
material steel density 7850 kg/m3 youngs 208 GPa poisson 0.30
contact default kn 1e5 N/m en 0.8 mu 0.4
template p5 sphere diameter ${d} material pom
wall floor plane point 0 0 0 normal 0 0 1 material steel
";

/// Valid lines whose tokens get mutated.
const LINES: &[&str] = &[
    "insert bed pack region box -0.01 0.01 -0.01 0.01 0.005 0.015 template p5 count 5",
    "insert c pack region cylinder axis z center 0 0 radius 30 mm extent 2 mm 40 mm template p5 mass 1 g",
    "insert one at 0 0 ${d} template p5 velocity 0 0 -1 m/s",
    "wall cup cylinder axis z center 0 0 radius 35 mm extent 0 150 mm side inside material steel",
    "wall b box -1 1 -1 1 -1 1 material steel",
    "contact pom steel kn 1e5 N/m en 0.80 mu 0.41 muroll 6.99e-5 m limit_force on",
    "timestep auto fraction 0.02",
    "timestep 2 us",
    "dump pile hdf5 every 10 ms fields position velocity radius",
    "measure e rebound every 1 ms",
    "run until rest kinetic 1e-7 J hold 0.1 s max 3 s",
    "run 0.01 s",
    "gravity 0 0 -9.81 m/s2",
    "seed 42",
    "skin 0.5 mm",
    "variable v ${2*d/d}",
];

fn word() -> impl Strategy<Value = String> {
    prop_oneof![
        select(WORDS).prop_map(str::to_string),
        "[a-z_][a-z0-9_./-]{0,8}",
        "(/|\\./|\\.\\./)[a-z]{0,5}",
    ]
}

/// A command name: a real one, a misspelling of one, or any word.
fn command_name() -> impl Strategy<Value = String> {
    let real = || select(COMMANDS.iter().map(|c| c.name).collect::<Vec<_>>());
    prop_oneof![
        4 => real().prop_map(str::to_string),
        2 => (real(), any::<prop::sample::Index>(), "[a-z]").prop_map(|(n, i, c)| {
            // Replace one character: a likely typo.
            let k = i.index(n.len());
            format!("{}{c}{}", &n[..k], &n[k + 1..])
        }),
        1 => word(),
    ]
}

fn literal() -> impl Strategy<Value = String> {
    prop_oneof![
        (-1000i64..1000).prop_map(|n| n.to_string()),
        any::<f64>().prop_map(|x| x.to_string()),
        (any::<f32>(), -330i32..330).prop_map(|(m, e)| format!("{m}e{e}")),
        select(vec![".5", "5.", "+3", "-0", "1e999", "1e-999", "0", "1E+2"])
            .prop_map(str::to_string),
    ]
}

/// `${...}` contents from random operators, functions, variables and brackets; `clean`
/// keeps to the grammar.
fn expr(clean: bool) -> impl Strategy<Value = String> {
    let leaf = prop_oneof![
        literal().prop_map(|s| s.trim_start_matches(['+', '-']).to_string()),
        select(vec!["d", "pi", "x", "v", "pom"]).prop_map(str::to_string),
    ];
    let funcs = if clean {
        vec!["sqrt", "sin", "cos"]
    } else {
        vec!["sqrt", "sin", "cos", "tan", ""]
    };
    leaf.prop_recursive(4, 24, 3, move |inner| {
        prop_oneof![
            (
                inner.clone(),
                select(vec!["+", "-", "*", "/", "^", " ^ "]),
                inner.clone()
            )
                .prop_map(|(a, op, b)| format!("{a}{op}{b}")),
            inner.clone().prop_map(|a| format!("-{a}")),
            inner.clone().prop_map(|a| format!("({a})")),
            (select(funcs.clone()), inner).prop_map(|(f, a)| format!("{f}({a})")),
        ]
    })
}

fn unit() -> impl Strategy<Value = String> {
    select(UNITS.iter().map(|u| u.0).collect::<Vec<_>>()).prop_map(str::to_string)
}

fn number(clean: bool) -> impl Strategy<Value = String> {
    let broken = if clean { 0 } else { 1 };
    let value = weighted(vec![
        (3, literal().boxed()),
        (1, expr(clean).prop_map(|e| format!("${{{e}}}")).boxed()),
        (
            1,
            select(vec!["$d", "$x", "$v"])
                .prop_map(str::to_string)
                .boxed(),
        ),
        (broken, expr(clean).prop_map(|e| format!("${{{e}")).boxed()),
        (
            broken,
            select(vec!["$", "${}", "$(d)"])
                .prop_map(str::to_string)
                .boxed(),
        ),
    ]);
    (
        value,
        prop::option::of((select(vec!["", " ", "\t"]), unit())),
    )
        .prop_map(|(v, u)| match u {
            Some((sep, u)) => format!("{v}{sep}{u}"),
            None => v,
        })
}

/// A token; unless `clean`, also broken strings and stray characters.
fn token(clean: bool) -> impl Strategy<Value = String> {
    let broken = if clean { 0 } else { 1 };
    weighted(vec![
        (4, word().boxed()),
        (4, number(clean).boxed()),
        (
            1,
            "[a-z #&]{0,3}(\\\\\\\\|\\\\\")?[a-z]{0,3}"
                .prop_map(|s| format!("\"{s}\""))
                .boxed(),
        ),
        (broken, "\"[a-z #&\\\\\"]{0,6}".boxed()),
        (
            broken,
            select(vec![
                "@",
                "{",
                "}",
                "$",
                "&",
                "#",
                "\"",
                "é",
                "\u{1F600}",
                "\\",
                "\r",
            ])
            .prop_map(str::to_string)
            .boxed(),
        ),
    ])
}

/// What goes between tokens: spaces, tabs, or a continuation onto the next line; unless
/// `clean`, also nothing at all.
fn gap(clean: bool) -> impl Strategy<Value = &'static str> {
    let broken = if clean { 0 } else { 1 };
    weighted(vec![
        (8, Just(" ").boxed()),
        (1, Just("\t").boxed()),
        (1, Just("  & # continued\n   ").boxed()),
        (1, Just(" &\r\n").boxed()),
        (broken, Just("").boxed()),
    ])
}

/// `prop_oneof!` with weights, where a weight of 0 leaves the option out.
fn weighted<T: std::fmt::Debug + 'static>(
    options: Vec<(u32, BoxedStrategy<T>)>,
) -> BoxedStrategy<T> {
    Union::new_weighted(options.into_iter().filter(|o| o.0 > 0).collect()).boxed()
}

fn join(name: String, toks: Vec<(&str, String)>) -> String {
    toks.into_iter()
        .fold(name, |line, (gap, tok)| format!("{line}{gap}{tok}"))
}

/// One random line: a command of random tokens, a mutated valid line, a comment or blank.
fn line(clean: bool) -> impl Strategy<Value = String> {
    let random = (
        command_name(),
        prop::collection::vec((gap(clean), token(clean)), 0..10),
    )
        .prop_map(|(n, t)| join(n, t));
    let mutated = (
        select(LINES),
        any::<prop::sample::Index>(),
        0..3u8,
        token(clean),
    )
        .prop_map(|(l, i, how, tok)| {
            let mut toks: Vec<String> = l.split(' ').map(str::to_string).collect();
            let k = i.index(toks.len());
            match how {
                0 => toks[k] = tok,
                1 => {
                    toks.remove(k);
                }
                _ => toks.insert(k, tok),
            }
            toks.join(" ")
        });
    let end = weighted(vec![
        (8, Just("\n").boxed()),
        (1, Just("\r\n").boxed()),
        (1, Just(" # note\n").boxed()),
        (1, Just("&\n").boxed()),
        (if clean { 0 } else { 1 }, Just("").boxed()),
    ]);
    (
        prop_oneof![
            3 => random,
            3 => mutated,
            1 => select(LINES).prop_map(str::to_string),
            1 => Just("# comment".to_string()),
            1 => Just(String::new()),
        ],
        end,
    )
        .prop_map(|(l, e)| format!("{l}{e}"))
}

/// Valid lines (each at most once), perhaps each with one number replaced by a random one.
fn valid_lines() -> impl Strategy<Value = String> {
    let lines = prop::sample::subsequence(LINES, 0..8);
    lines.prop_flat_map(|ls| {
        let n = ls.len();
        let subs = prop::collection::vec(
            prop::option::weighted(0.3, (any::<prop::sample::Index>(), number(true))),
            n,
        );
        subs.prop_map(move |subs| {
            let mut out = String::new();
            for (l, sub) in ls.iter().zip(subs) {
                let mut toks: Vec<&str> = l.split(' ').collect();
                let numeric: Vec<usize> = (0..toks.len())
                    .filter(|&k| toks[k].starts_with(|c: char| c.is_ascii_digit() || c == '-'))
                    .collect();
                if let (Some((i, num)), false) = (&sub, numeric.is_empty()) {
                    toks[numeric[i.index(numeric.len())]] = num;
                }
                out += &toks.join(" ");
                out.push('\n');
            }
            out
        })
    })
}

/// A deck: the valid base scene and valid lines with random numbers (so that trial
/// insertion runs), or maybe the base and then random lines, half of which keep to the
/// grammar so that they reach the scene builders.
fn deck_text() -> impl Strategy<Value = String> {
    let random = (any::<bool>(), any::<bool>()).prop_flat_map(|(base, clean)| {
        prop::collection::vec(line(clean), 0..12).prop_map(move |lines| {
            let head = if base { BASE } else { "" };
            format!("{head}{}", lines.concat())
        })
    });
    let valid = valid_lines().prop_map(|lines| format!("{BASE}{lines}"));
    prop_oneof![3 => random, 1 => valid]
}

/// Particles all inserts ask for (as the engine counts them).
fn requested(scene: &Scene) -> f64 {
    let mass = |t: u16| scene.templates[t as usize].mass;
    scene
        .inserts
        .iter()
        .map(|i| match i.amount {
            Amount::Count(n) => n as f64,
            Amount::Mass(m) => i.mix.iter().map(|&(t, f)| (f * m / mass(t)).round()).sum(),
        })
        .sum()
}

/// Every diagnostic has a message and spans on char boundaries inside its file, and renders.
fn assert_located(diags: &Diagnostics, sources: &SourceMap) {
    for d in &diags.0 {
        assert!(!d.message.is_empty(), "a diagnostic without a message");
        for (s, _) in d.primary.iter().chain(&d.secondary) {
            let text = &sources.get(s.file).text;
            assert!(
                s.start <= s.end && text.get(s.start..s.end).is_some(),
                "`{}`: span {}..{} outside its file of {} bytes",
                d.message,
                s.start,
                s.end,
                text.len()
            );
        }
        assert!(!d.render(sources, false).is_empty());
    }
}

/// Parse, build, plan and trial-insert `text`; returns the scene if it was accepted.
fn run_deck(text: &str) -> Option<Scene> {
    let mut sources = SourceMap::default();
    let failed = |e: Diagnostics, sources: &SourceMap| {
        assert!(e.has_errors(), "rejected without an error:\n{text}");
        assert_located(&e, sources);
    };
    let deck = match deck::load_str("prop.deck", text, &mut sources) {
        Ok(d) => d,
        Err(e) => {
            failed(e, &sources);
            return None;
        }
    };
    let built = match build::from_deck(&deck, &sources, "prop.deck", Vec::new()) {
        Ok(b) => b,
        Err(e) => {
            failed(e, &sources);
            return None;
        }
    };
    assert_located(&built.warnings, &sources);
    Plan::from_scene(&built.scene);
    if requested(&built.scene) <= 1000.0 {
        assert_located(&check::trial_inserts(&built.scene).1, &sources);
    }
    Some(built.scene)
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-12 * b.abs()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(768))]

    #[test]
    fn random_decks_never_panic_and_errors_point_into_the_deck(text in deck_text()) {
        run_deck(&text);
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(256))]

    #[test]
    fn valid_material_contact_and_template_lines_round_trip(
        name in "[a-z][a-z0-9_]{0,8}".prop_filter("a keyword of `contact`", |n| n != "default"),
        keys in Just(["density", "youngs", "poisson"]).prop_shuffle(),
        (rho, e, nu) in (1.0..2e4f64, 1e-3..1e3f64, -0.99..0.49f64),
        (kn, en, mu, muroll) in (1e-3..1e9f64, 1e-3..=1.0f64, 0.0..2.0f64, 0.0..10.0f64),
        diameter in 1e-3..1e3f64,
    ) {
        let value = |k: &str| match k {
            "density" => format!("density {rho} kg/m3"),
            "youngs" => format!("youngs {e} GPa"),
            _ => format!("poisson {nu}"),
        };
        let props: Vec<String> = keys.iter().map(|k| value(k)).collect();
        let text = format!(
            "domain -1 1 -1 1 -1 1\n\
             material {name} {}\n\
             contact {name} {name} kn {kn} N/m en {en} mu {mu} muroll {muroll} mm\n\
             template t sphere diameter {diameter} mm material {name}\n",
            props.join(" ")
        );
        let scene = run_deck(&text).unwrap_or_else(|| panic!("rejected:\n{text}"));
        let m = &scene.materials[&name];
        prop_assert_eq!(m.density, rho);
        prop_assert!(close(m.youngs, e * 1e9), "{} vs {}", m.youngs, e * 1e9);
        prop_assert_eq!(m.poisson, nu);
        let law = scene.contacts.explicit(0, 0).expect("the pair law");
        prop_assert_eq!((law.kn, law.en, law.mu), (kn, en, mu));
        prop_assert!(close(law.muroll, muroll * 1e-3));
        prop_assert!(close(scene.templates["t"].radius, diameter * 1e-3 / 2.0));
    }
}
