//! The pest binding of `grammar/deck.pest`, and syntax errors phrased in the deck's terms.

use super::diagnostic::Diagnostic;
use super::source::{FileId, Span};
use pest::error::{Error, ErrorVariant, InputLocation};
use pest_derive::Parser;

#[derive(Parser)]
#[grammar = "../grammar/deck.pest"]
pub struct DeckParser;

/// A human name for each rule, as used in "expected ..." messages. Exhaustive on purpose: a
/// rule added to the grammar must get a name here.
pub fn describe(rule: Rule) -> &'static str {
    match rule {
        Rule::EOI => "end of input",
        Rule::value_end => "the end of the value (only one token is allowed)",
        Rule::line => "a command line",
        Rule::line_end => "end of line",
        Rule::command => "a command",
        Rule::command_name => "a command name (a word such as `material`)",
        Rule::token_end => "a space before the next token",
        Rule::recover => "the rest of the line",
        Rule::value => "a value, e.g. `5 mm` or `${2*pi}`",
        Rule::word => "a word",
        Rule::string => "a quoted string",
        Rule::string_inner => "the text of a string",
        Rule::close_quote => "`\"` to close the string",
        Rule::number => "a number with an optional unit (e.g. `5 mm`)",
        Rule::literal | Rule::expr_number => "a number",
        Rule::var_ref => "a variable reference `$NAME`",
        Rule::unit => "a unit (e.g. `mm` or `N/m`)",
        Rule::braced => "an expression `${...}`",
        Rule::expr_close => "`}` to close `${`",
        Rule::expr => "an expression",
        Rule::neg => "`-`",
        Rule::add | Rule::sub | Rule::mul | Rule::div | Rule::pow => {
            "an operator (`+`, `-`, `*`, `/` or `^`)"
        }
        Rule::call => "a function call, e.g. `sqrt(x)`",
        Rule::func => "a function name (`sqrt`, `sin` or `cos`)",
        Rule::pi => "`pi`",
        Rule::var_name => "a variable name",
        Rule::group => "a parenthesized expression",
        Rule::close_paren => "`)`",
        // Silent rules: never reported by pest, named for completeness.
        Rule::WHITESPACE | Rule::gap => "a space",
        Rule::COMMENT => "a comment",
        Rule::continuation => "a line continuation `&`",
        Rule::arg => "a word, number or quoted string",
        Rule::word_body => "a word",
        Rule::ident_char => "a letter, digit, `_`, `-`, `.` or `/`",
        Rule::decimal => "a number",
        Rule::infix => "an operator (`+`, `-`, `*`, `/` or `^`)",
        Rule::primary => "a number, variable, function call or `(`",
    }
}

/// Turn a pest error from parsing `text` (which starts at byte `base` of file `file`) into a
/// diagnostic "expected X, found Y" underlining what was found.
pub fn syntax_error(err: &Error<Rule>, text: &str, file: FileId, base: usize) -> Diagnostic {
    let pos = match err.location {
        InputLocation::Pos(p) | InputLocation::Span((p, _)) => p,
    };
    let (found, len) = found_at(&text[pos..]);
    let span = Span::new(file, base + pos, base + pos + len);
    let mut expected = match &err.variant {
        ErrorVariant::ParsingError { positives, .. } => positives.clone(),
        ErrorVariant::CustomError { message } => {
            return Diagnostic::error(message.clone()).at(span, "here");
        }
    };
    // At the start of a line "end of line" is also acceptable, but saying so hides the point.
    if expected.contains(&Rule::command_name) {
        expected = vec![Rule::command_name];
    }
    // What could continue the token or line first, separators last.
    expected.sort_by_key(|r| matches!(r, Rule::token_end | Rule::line_end));
    let mut names: Vec<&str> = Vec::new();
    for r in expected {
        let n = describe(r);
        if !names.contains(&n) {
            names.push(n);
        }
    }
    let message = match names.split_last() {
        None => format!("unexpected {found}"),
        Some((last, [])) => format!("expected {last}, found {found}"),
        Some((last, rest)) => format!("expected {} or {last}, found {found}", rest.join(", ")),
    };
    Diagnostic::error(message).at(span, format!("unexpected {found}"))
}

/// A short rendering of the text at an error position and how many bytes to underline:
/// the whole word if one starts here, else one character.
fn found_at(rest: &str) -> (String, usize) {
    let is_word = |c: char| c.is_alphanumeric() || c == '_';
    match rest.chars().next() {
        None => ("end of file".into(), 0),
        Some('\n' | '\r') => ("end of line".into(), 0),
        Some(c) if is_word(c) => {
            let len = rest.find(|c| !is_word(c)).unwrap_or(rest.len());
            (format!("`{}`", &rest[..len]), len)
        }
        Some(c) => (format!("`{c}`"), c.len_utf8()),
    }
}
