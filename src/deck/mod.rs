//! Parsing: grammar binding, syntax tree, units, expressions, diagnostics.

pub mod ast;
pub mod diagnostic;
pub mod expr;
mod grammar;
mod lower;
pub mod source;
pub mod units;

pub use diagnostic::{Diagnostic, Diagnostics};
pub use source::{FileId, SourceFile, SourceMap, Span, Spanned};

use grammar::{DeckParser, Rule};
use lower::Lower;
use pest::Parser as _;
use std::path::{Path, PathBuf};

/// Read the deck at `path` and every file it includes (`include FILE`, relative to the
/// including deck), returning one command list in reading order.
pub fn load(path: &Path, sources: &mut SourceMap) -> Result<ast::Deck, Diagnostics> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Diagnostic::error(format!("cannot read deck `{}`: {e}", path.display())))?;
    let id = sources.add(SourceFile::new(path.display().to_string(), path, text));
    let mut stack = vec![identity(path)];
    assemble(id, sources, &mut stack)
}

/// Parse a deck given as text (tests, `demdeck check -`); `include` resolves relative to
/// the current directory.
pub fn load_str(name: &str, text: &str, sources: &mut SourceMap) -> Result<ast::Deck, Diagnostics> {
    // An empty path has no parent, so `SourceMap::dir_of` resolves against `.`.
    let id = sources.add(SourceFile::new(name, PathBuf::new(), text));
    assemble(id, sources, &mut Vec::new())
}

/// Parse one value as written after `--set NAME=`: a number with optional unit or an
/// expression, e.g. `5 mm`, `0.3`, `${2*pi}`. The text is added to `sources` as file `name`.
pub fn parse_value(
    name: &str,
    text: &str,
    sources: &mut SourceMap,
) -> Result<ast::Token, Diagnostics> {
    let file = sources.add(SourceFile::new(name, PathBuf::new(), text));
    let lower = Lower { file, base: 0 };
    if let Some(diag) = oversized_expression(text, file, 0) {
        return Err(diag.into());
    }
    match DeckParser::parse(Rule::value, text) {
        Ok(mut pairs) => Ok(lower.value(pairs.next().expect("one value"))),
        Err(e) => Err(grammar::syntax_error(&e, text, file, 0).into()),
    }
}

/// Parse file `id` and splice in its includes; `stack` holds the files being read, for
/// cycle detection.
fn assemble(
    id: FileId,
    sources: &mut SourceMap,
    stack: &mut Vec<PathBuf>,
) -> Result<ast::Deck, Diagnostics> {
    let mut deck = ast::Deck::default();
    let mut diags = Diagnostics::default();
    let (commands, errors) = parse_commands(id, &sources.get(id).text);
    diags.0.extend(errors);
    for cmd in commands {
        if cmd.name.node != "include" {
            deck.commands.push(cmd);
            continue;
        }
        match include(id, &cmd, sources, stack) {
            Ok(sub) => deck.commands.extend(sub.commands),
            Err(e) => diags.extend(e),
        }
    }
    if diags.has_errors() {
        Err(diags)
    } else {
        Ok(deck)
    }
}

/// Read and parse the file named by an `include` command of file `id`.
fn include(
    id: FileId,
    cmd: &ast::Command,
    sources: &mut SourceMap,
    stack: &mut Vec<PathBuf>,
) -> Result<ast::Deck, Diagnostics> {
    let usage = "write `include FILE`, with FILE a word or a quoted string, relative to this deck's directory";
    let file = match cmd.args.as_slice() {
        [] => {
            return Err(Diagnostic::error("`include` needs a file name")
                .at(cmd.span, "no file given")
                .help(usage)
                .into());
        }
        [tok] => match &tok.kind {
            ast::TokenKind::Word(s) | ast::TokenKind::Str(s) => Spanned::new(s.clone(), tok.span),
            ast::TokenKind::Num { .. } => {
                return Err(
                    Diagnostic::error("`include` needs a file name, not a number")
                        .at(tok.span, "not a file name")
                        .help(usage)
                        .into(),
                );
            }
        },
        [_, extra, ..] => {
            return Err(Diagnostic::error("`include` takes exactly one file name")
                .at(extra.span, "unexpected extra token")
                .help(usage)
                .into());
        }
    };
    let path = sources.dir_of(id).join(&file.node);
    let key = identity(&path);
    if stack.contains(&key) {
        return Err(Diagnostic::error(format!(
            "include cycle: `{}` is already being read",
            file.node
        ))
        .at(file.span, "included again here")
        .help(format!(
            "`{}` includes itself, directly or through other files",
            path.display()
        ))
        .into());
    }
    // Reading a device such as /dev/zero would never end: only regular files are read.
    let regular = std::fs::metadata(&path).map(|m| m.is_file());
    let text = match regular {
        Ok(false) => Err(std::io::Error::other("not a regular file")),
        _ => std::fs::read_to_string(&path),
    }
    .map_err(|e| {
        Diagnostic::error(format!("cannot read include file `{}`: {e}", file.node))
            .at(file.span, "cannot read this file")
            .help(format!("resolved to `{}`", path.display()))
    })?;
    let sub = sources.add(SourceFile::new(path.display().to_string(), &path, text));
    stack.push(key);
    let result = assemble(sub, sources, stack);
    stack.pop();
    result
}

/// The same file reached by different relative paths compares equal once canonicalized.
fn identity(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
}

/// Parse the commands of one file line by line, so that every bad line gets its own error
/// and the good lines around it are still read.
fn parse_commands(file: FileId, text: &str) -> (Vec<ast::Command>, Vec<Diagnostic>) {
    let mut commands = Vec::new();
    let mut errors = Vec::new();
    let mut base = 0;
    while base < text.len() {
        let rest = &text[base..];
        let lower = Lower { file, base };
        let line_len = recover_len(rest);
        if let Some(diag) = oversized_expression(&rest[..line_len], file, base) {
            errors.push(diag);
            base += line_len;
            continue;
        }
        let consumed = match DeckParser::parse(Rule::line, rest) {
            Ok(pairs) => {
                let mut end = 0;
                for p in pairs {
                    end = p.as_span().end();
                    if p.as_rule() == Rule::command {
                        commands.push(lower.command(p));
                    }
                }
                end
            }
            Err(e) => {
                errors.push(grammar::syntax_error(&e, rest, file, base));
                line_len
            }
        };
        if consumed == 0 {
            // Only possible at the end of the text; guards against looping forever.
            break;
        }
        base += consumed;
    }
    (commands, errors)
}

/// Length of the logical line at the start of `rest` (continuations joined).
fn recover_len(rest: &str) -> usize {
    DeckParser::parse(Rule::recover, rest)
        .map(|mut p| p.next().map_or(0, |p| p.as_span().end()))
        .unwrap_or(0)
}

/// Most brackets open at once inside one `${...}`.
const MAX_NESTING: usize = 32;
/// Most operators in one `${...}`.
const MAX_OPERATORS: usize = 256;

/// Expressions are parsed, lowered and evaluated recursively, so a huge one would overflow
/// the stack: refuse a logical line (or `--set` value) starting at byte `base`, whose
/// expression nests brackets deeper than [`MAX_NESTING`] or has more than
/// [`MAX_OPERATORS`] operators, before parsing it. Counted from each `${` to its `}`.
fn oversized_expression(line: &str, file: FileId, base: usize) -> Option<Diagnostic> {
    let (mut inside, mut depth, mut ops) = (false, 0usize, 0usize);
    let mut prev = ' ';
    for (i, c) in line.char_indices() {
        match c {
            '{' if prev == '$' => (inside, depth, ops) = (true, 0, 0),
            '}' => inside = false,
            '(' if inside => depth += 1,
            ')' if inside => depth = depth.saturating_sub(1),
            '+' | '-' | '*' | '/' | '^' if inside => ops += 1,
            _ => {}
        }
        prev = c;
        let what = if depth > MAX_NESTING {
            format!("brackets nested more than {MAX_NESTING} deep")
        } else if ops > MAX_OPERATORS {
            format!("more than {MAX_OPERATORS} operators")
        } else {
            continue;
        };
        return Some(
            Diagnostic::error(format!("expression too large: {what}"))
                .at(
                    Span::new(file, base + i, base + i + 1),
                    "limit reached here",
                )
                .help("split it into several `variable` lines"),
        );
    }
    None
}

#[cfg(test)]
mod tests {
    use super::ast::{Expr, TokenKind};
    use super::units::{Quantity, UNITS};
    use super::*;

    fn parse(text: &str) -> (ast::Deck, SourceMap) {
        let mut sources = SourceMap::default();
        let deck = load_str("test.deck", text, &mut sources)
            .unwrap_or_else(|d| panic!("{}", d.render(&sources, false)));
        (deck, sources)
    }

    fn errors(text: &str) -> (Diagnostics, SourceMap) {
        let mut sources = SourceMap::default();
        let diags = load_str("test.deck", text, &mut sources).expect_err("should fail");
        (diags, sources)
    }

    fn slice(sources: &SourceMap, span: Span) -> &str {
        &sources.get(span.file).text[span.start..span.end]
    }

    /// A compact rendering: `w:word`, `s:string`, `n:value[unit]` (plain numbers evaluated).
    fn show(tok: &ast::Token) -> String {
        match &tok.kind {
            TokenKind::Word(w) => format!("w:{w}"),
            TokenKind::Str(s) => format!("s:{s}"),
            TokenKind::Num { expr, unit } => {
                let v =
                    expr::eval(expr, &|_| None, &[]).map_or("?".into(), |q| q.value.to_string());
                match unit {
                    Some(u) => format!("n:{v}[{}]", u.node),
                    None => format!("n:{v}"),
                }
            }
        }
    }

    fn shown(cmd: &ast::Command) -> Vec<String> {
        cmd.args.iter().map(show).collect()
    }

    fn value_of(text: &str) -> f64 {
        let (deck, _) = parse(&format!("v {text}"));
        match &deck.commands[0].args[0].kind {
            TokenKind::Num { expr, .. } => expr::eval(expr, &|_| None, &[]).unwrap().value,
            k => panic!("not a number: {k:?}"),
        }
    }

    #[test]
    fn commands_comments_continuations_and_spans() {
        let text = "# header\r\n\
                    material pom density 1.4 g/cm3 & # continued\r\n\
                    \t  youngs 2.84e9 Pa   # trailing\r\n\
                    \n\
                    dump \"out/a #1.h5\" every 5ms file out/pile.h5\n\
                    run 1e5 .5 +3 -9.81 ${2*d} $d";
        let (deck, sources) = parse(text);
        let names: Vec<_> = deck.commands.iter().map(|c| c.name.node.as_str()).collect();
        assert_eq!(names, ["material", "dump", "run"]);
        let c = &deck.commands[0];
        assert_eq!(
            shown(c),
            [
                "w:pom",
                "w:density",
                "n:1.4[g/cm3]",
                "w:youngs",
                "n:2840000000[Pa]"
            ]
        );
        assert_eq!(
            slice(&sources, c.span),
            &text[10..text.find("   #").unwrap()]
        );
        assert_eq!(slice(&sources, c.args[2].span), "1.4 g/cm3");
        let unit = match &c.args[2].kind {
            TokenKind::Num { unit, .. } => unit.clone().unwrap(),
            _ => unreachable!(),
        };
        assert_eq!(slice(&sources, unit.span), "g/cm3");
        assert_eq!(sources.locate(c.args[3].span), "test.deck:3:4");
        assert_eq!(
            shown(&deck.commands[1]),
            [
                "s:out/a #1.h5",
                "w:every",
                "n:5[ms]",
                "w:file",
                "w:out/pile.h5"
            ]
        );
        let run = &deck.commands[2];
        assert_eq!(&shown(run)[..4], ["n:100000", "n:0.5", "n:3", "n:-9.81"]);
        assert_eq!(slice(&sources, run.args[4].span), "${2*d}");
        let TokenKind::Num {
            expr: Expr::Var(v), ..
        } = &run.args[5].kind
        else {
            panic!("`$d` is a variable")
        };
        assert_eq!((v.node.as_str(), slice(&sources, v.span)), ("d", "d"));
        assert_eq!(
            slice(&sources, run.span),
            &text[text.find("run").unwrap()..]
        );
    }

    #[test]
    fn units_attach_directly_or_after_spaces_but_not_to_words() {
        let (deck, sources) =
            parse("a 5mm\nb 5 mm\nc 5 mass 2\nd 5\tm\ne 2 ms 3 mm/s 4 m/s2 1 kg/m3\n");
        let all: Vec<_> = deck.commands.iter().map(shown).collect();
        assert_eq!(all[0], ["n:5[mm]"]);
        assert_eq!(all[1], ["n:5[mm]"]);
        assert_eq!(all[2], ["n:5", "w:mass", "n:2"]);
        assert_eq!(all[3], ["n:5[m]"]);
        assert_eq!(all[4], ["n:2[ms]", "n:3[mm/s]", "n:4[m/s2]", "n:1[kg/m3]"]);
        assert_eq!(slice(&sources, deck.commands[0].args[0].span), "5mm");
    }

    #[test]
    fn every_unit_spelling_parses_as_itself() {
        for (spelling, _, _) in UNITS {
            let (deck, _) = parse(&format!("v 1 {spelling}\nw 1{spelling}"));
            for c in &deck.commands {
                assert_eq!(shown(c), [format!("n:1[{spelling}]")], "unit {spelling}");
            }
        }
    }

    #[test]
    fn expression_precedence() {
        assert_eq!(value_of("${2+3*4^2}"), 50.0);
        assert_eq!(value_of("${-2^2}"), -4.0);
        assert_eq!(value_of("${2^3^2}"), 512.0);
        assert_eq!(value_of("${2^-1}"), 0.5);
        assert_eq!(value_of("${10 - 4 - 3}"), 3.0);
        assert_eq!(value_of("${8/4/2}"), 1.0);
        assert_eq!(value_of("${(1+2)*3}"), 9.0);
        assert_eq!(value_of("${sqrt(16)*pi}"), 4.0 * std::f64::consts::PI);
        assert_eq!(value_of("${cos(0) + sin(0)}"), 1.0);
    }

    #[test]
    fn syntax_errors_point_at_the_offending_text() {
        let (diags, sources) =
            errors("atom_style sphere\nmaterial pom density @\n5 mm\nrun 5mass\n");
        let found: Vec<_> = diags
            .0
            .iter()
            .map(|d| (d.location(&sources).unwrap(), d.message.clone()))
            .collect();
        assert_eq!(found.len(), 3, "{found:?}");
        assert_eq!(found[0].0, "test.deck:2:22");
        assert!(
            found[0]
                .1
                .starts_with("expected a word, a quoted string, a number"),
            "{}",
            found[0].1
        );
        assert!(found[0].1.ends_with("found `@`"), "{}", found[0].1);
        assert_eq!(found[1].0, "test.deck:3:1");
        assert!(
            found[1].1.starts_with("expected a command name"),
            "{}",
            found[1].1
        );
        assert_eq!(found[2].0, "test.deck:4:6");
        assert!(found[2].1.ends_with("found `mass`"), "{}", found[2].1);
    }

    #[test]
    fn unterminated_strings_and_expressions() {
        let (diags, sources) = errors("title \"abc\nv ${2 + 3\nw ${}\n");
        let msgs: Vec<_> = diags.0.iter().map(|d| d.message.as_str()).collect();
        assert_eq!(msgs.len(), 3);
        assert_eq!(
            msgs[0],
            "expected `\"` to close the string, found end of line"
        );
        assert!(msgs[1].contains("`}` to close `${`"), "{}", msgs[1]);
        assert!(msgs[1].ends_with("found end of line"), "{}", msgs[1]);
        assert_eq!(msgs[2], "expected an expression, found `}`");
        assert_eq!(diags.0[1].location(&sources).unwrap(), "test.deck:2:10");
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("demdeck-{name}-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("sub")).unwrap();
        dir
    }

    #[test]
    fn include_is_relative_to_the_including_file() {
        let dir = temp_dir("include");
        std::fs::write(dir.join("main.deck"), "a 1\ninclude sub/mat.deck\nd 4\n").unwrap();
        std::fs::write(dir.join("sub/mat.deck"), "b 2\ninclude \"more.deck\"\n").unwrap();
        std::fs::write(dir.join("sub/more.deck"), "c 3\n").unwrap();
        let mut sources = SourceMap::default();
        let deck = load(&dir.join("main.deck"), &mut sources).unwrap();
        let names: Vec<_> = deck.commands.iter().map(|c| c.name.node.as_str()).collect();
        assert_eq!(names, ["a", "b", "c", "d"]);
        assert_eq!(sources.files.len(), 3);
        let c = &deck.commands[2];
        assert!(sources.locate(c.span).ends_with("more.deck:1:1"));
        assert_eq!(slice(&sources, c.span), "c 3");
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn include_errors() {
        let dir = temp_dir("include-errors");
        std::fs::write(
            dir.join("main.deck"),
            "a 1\ninclude  missing.deck\ninclude\ninclude x y\n",
        )
        .unwrap();
        std::fs::write(dir.join("loop.deck"), "include sub/back.deck\n").unwrap();
        std::fs::write(dir.join("sub/back.deck"), "include \"../loop.deck\"\n").unwrap();
        let mut sources = SourceMap::default();
        let diags = load(&dir.join("main.deck"), &mut sources).unwrap_err();
        assert_eq!(diags.0.len(), 3, "{}", diags.render(&sources, false));
        let missing = &diags.0[0];
        assert!(
            missing
                .message
                .starts_with("cannot read include file `missing.deck`: "),
            "{}",
            missing.message
        );
        assert!(
            missing
                .location(&sources)
                .unwrap()
                .ends_with("main.deck:2:10")
        );
        assert!(missing.help.as_ref().unwrap().contains("missing.deck"));
        assert!(diags.0[1].message.contains("needs a file name"));
        assert!(
            diags.0[2]
                .location(&sources)
                .unwrap()
                .ends_with("main.deck:4:11")
        );
        assert!(diags.0[2].message.contains("exactly one"));

        let mut sources = SourceMap::default();
        let diags = load(&dir.join("loop.deck"), &mut sources).unwrap_err();
        assert_eq!(diags.0.len(), 1);
        assert!(
            diags.0[0].message.starts_with("include cycle"),
            "{}",
            diags.render(&sources, false)
        );
        assert!(
            diags.0[0]
                .location(&sources)
                .unwrap()
                .ends_with("back.deck:1:9")
        );

        let mut sources = SourceMap::default();
        let err = load(&dir.join("nope.deck"), &mut sources).unwrap_err();
        assert!(err.0[0].primary.is_none() && err.0[0].message.contains("nope.deck"));
        std::fs::remove_dir_all(dir).unwrap();
    }

    #[test]
    fn parse_value_takes_exactly_one_token() {
        let mut sources = SourceMap::default();
        let tok = parse_value("--set d", "5 mm", &mut sources).unwrap();
        assert_eq!(show(&tok), "n:5[mm]");
        let tok = parse_value("--set k", "1e5 N/m", &mut sources).unwrap();
        assert_eq!(show(&tok), "n:100000[N/m]");
        assert_eq!(
            show(&parse_value("--set a", "${2*pi}", &mut sources).unwrap()),
            format!("n:{}", 2.0 * std::f64::consts::PI)
        );
        assert_eq!(
            show(&parse_value("--set m", "steel", &mut sources).unwrap()),
            "w:steel"
        );
        let err = parse_value("--set d", "5 mm 3", &mut sources).unwrap_err();
        assert_eq!(err.0[0].location(&sources).unwrap(), "--set d:1:6");
        assert_eq!(
            err.0[0].message,
            "expected the end of the value (only one token is allowed), found `3`"
        );
        assert!(parse_value("--set e", "", &mut sources).is_err());
    }

    #[test]
    fn variables_evaluate_with_their_dimension() {
        let (deck, _) = parse("v ${2*d}");
        let TokenKind::Num { expr, .. } = &deck.commands[0].args[0].kind else {
            panic!()
        };
        let q = expr::eval(
            expr,
            &|n| (n == "d").then(|| Quantity::with(0.003, units::Dim::LENGTH)),
            &["d"],
        )
        .unwrap();
        assert_eq!(q, Quantity::with(0.006, units::Dim::LENGTH));
    }
}
