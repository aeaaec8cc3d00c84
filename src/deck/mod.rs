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

use std::path::Path;

/// Read the deck at `path` and every file it includes (`include FILE`, relative to the
/// including deck), returning one command list in reading order.
pub fn load(path: &Path, sources: &mut SourceMap) -> Result<ast::Deck, Diagnostics> {
    todo!("parser helper: {path:?} {sources:?}")
}

/// Parse a deck given as text (tests, `demdeck check -`); `include` resolves relative to
/// the current directory.
pub fn load_str(name: &str, text: &str, sources: &mut SourceMap) -> Result<ast::Deck, Diagnostics> {
    todo!("parser helper: {name} {text} {sources:?}")
}

/// Parse one value as written after `--set NAME=`: a number with optional unit or an
/// expression, e.g. `5 mm`, `0.3`, `${2*pi}`. The text is added to `sources` as file `name`.
pub fn parse_value(
    name: &str,
    text: &str,
    sources: &mut SourceMap,
) -> Result<ast::Token, Diagnostics> {
    todo!("parser helper: {name} {text} {sources:?}")
}
