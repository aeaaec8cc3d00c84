//! Typed, spanned extraction of a command's arguments: positional values first, then
//! `key value...` pairs. Values are evaluated (variables, expressions), converted to SI and
//! checked by dimension here; every problem becomes a located diagnostic.

use crate::deck::ast::{Command, Token, TokenKind};
use crate::deck::diagnostic::{Diagnostic, Diagnostics, did_you_mean};
use crate::deck::expr;
use crate::deck::source::{Span, Spanned};
use crate::deck::units::{self, Dim, Quantity};
use crate::math::{Real, Vec3, vec3};
use indexmap::IndexMap;

/// A cursor over one command's tokens. Errors are pushed to `diags`; the extraction
/// functions return `None` after reporting, so a builder can stop or continue.
pub struct Args<'a> {
    pub cmd: &'a Command,
    pos: usize,
    vars: &'a IndexMap<String, Quantity>,
    pub diags: &'a mut Diagnostics,
    /// Keywords seen so far (duplicate detection).
    seen: Vec<String>,
    /// Keywords that may appear more than once.
    repeatable: &'static [&'static str],
}

impl<'a> Args<'a> {
    pub fn new(
        cmd: &'a Command,
        vars: &'a IndexMap<String, Quantity>,
        diags: &'a mut Diagnostics,
    ) -> Self {
        Args {
            cmd,
            pos: 0,
            vars,
            diags,
            seen: Vec::new(),
            repeatable: &[],
        }
    }

    fn peek(&self) -> Option<&'a Token> {
        self.cmd.args.get(self.pos)
    }

    /// The point just after the last consumed token, for "expected X here" at a line end.
    /// Empty: at the end of the file there is no character after the token to underline.
    fn end_span(&self) -> Span {
        let s = self
            .cmd
            .args
            .get(self.pos.wrapping_sub(1))
            .map(|t| t.span)
            .unwrap_or(self.cmd.name.span);
        Span::new(s.file, s.end, s.end)
    }

    pub fn at_end(&self) -> bool {
        self.pos >= self.cmd.args.len()
    }

    fn missing(&mut self, what: &str) {
        let name = &self.cmd.name.node;
        self.diags.push(
            Diagnostic::error(format!("`{name}` is missing {what}"))
                .at(self.end_span(), format!("expected {what} here"))
                .help(format!("see `demdeck help {name}`")),
        );
    }

    /// The next token as a word (a name or a choice).
    pub fn word(&mut self, what: &str) -> Option<Spanned<String>> {
        match self.peek() {
            None => {
                self.missing(what);
                None
            }
            Some(t) => {
                self.pos += 1;
                match &t.kind {
                    TokenKind::Word(w) | TokenKind::Str(w) => Some(Spanned::new(w.clone(), t.span)),
                    TokenKind::Num { .. } => {
                        self.diags.push(
                            Diagnostic::error(format!("expected {what}, found a number"))
                                .at(t.span, format!("expected {what}")),
                        );
                        None
                    }
                }
            }
        }
    }

    /// The next token as one of `choices`.
    pub fn choice(&mut self, what: &str, choices: &[&str]) -> Option<Spanned<String>> {
        let w = self.word(what)?;
        if choices.contains(&w.node.as_str()) {
            return Some(w);
        }
        let noun = what
            .strip_prefix("an ")
            .or_else(|| what.strip_prefix("a "))
            .unwrap_or(what);
        let mut d = Diagnostic::error(format!("unknown {noun} `{}`", w.node))
            .at(w.span, format!("expected one of: {}", choices.join(", ")));
        if let Some(s) = did_you_mean(&w.node, choices.iter().copied()) {
            d = d.help(format!("did you mean `{s}`?"));
        }
        self.diags.push(d);
        None
    }

    /// The next token as a quantity of dimension `dim`, in SI.
    pub fn quantity(&mut self, dim: Dim, what: &str) -> Option<Real> {
        let Some(t) = self.peek() else {
            self.missing(&format!("{what} ({})", dim.describe()));
            return None;
        };
        self.pos += 1;
        let r = eval_token(t, dim, self.vars);
        r.map_err(|d| self.diags.push(d)).ok()
    }

    /// A quantity that must be > 0.
    pub fn positive(&mut self, dim: Dim, what: &str) -> Option<Real> {
        let span = self.peek().map(|t| t.span);
        let v = self.quantity(dim, what)?;
        if v > 0.0 {
            return Some(v);
        }
        self.diags.push(
            Diagnostic::error(format!("{what} must be positive, found {v}"))
                .at(span.unwrap_or_default(), format!("expected {what} > 0")),
        );
        None
    }

    /// A quantity checked by `ok`, reporting `rule` ("in (0, 1]") when it fails.
    pub fn checked(
        &mut self,
        dim: Dim,
        what: &str,
        rule: &str,
        ok: impl Fn(Real) -> bool,
    ) -> Option<Real> {
        let span = self.peek().map(|t| t.span);
        let v = self.quantity(dim, what)?;
        if ok(v) {
            return Some(v);
        }
        self.diags.push(
            Diagnostic::error(format!("{what} must be {rule}, found {v}"))
                .at(span.unwrap_or_default(), format!("expected {what} {rule}")),
        );
        None
    }

    /// A non-negative integer (counts, seeds).
    pub fn integer(&mut self, what: &str) -> Option<u64> {
        let span = self.peek().map(|t| t.span);
        let v = self.quantity(Dim::NONE, what)?;
        if v >= 0.0 && v.fract() == 0.0 && v < 1.8e19 {
            return Some(v as u64);
        }
        self.diags.push(
            Diagnostic::error(format!("{what} must be a whole number >= 0, found {v}"))
                .at(span.unwrap_or_default(), "expected a whole number"),
        );
        None
    }

    /// Three quantities of one dimension.
    pub fn vec3(&mut self, dim: Dim, what: &str) -> Option<Vec3> {
        let x = self.quantity(dim, &format!("{what} x"));
        let y = self.quantity(dim, &format!("{what} y"));
        let z = self.quantity(dim, &format!("{what} z"));
        Some(vec3(x?, y?, z?))
    }

    /// Next keyword among `allowed`, or `None` at the end of the command. An unknown or
    /// repeated keyword is reported (with "did you mean"), and extraction stops.
    pub fn key(&mut self, allowed: &[&str]) -> Option<Spanned<String>> {
        let t = self.peek()?;
        let Some(w) = t.word() else {
            let src = self.describe(t);
            self.diags.push(
                Diagnostic::error(format!("expected a keyword, found {src}"))
                    .at(t.span, format!("expected one of: {}", allowed.join(", ")))
                    .help(format!(
                        "too many values before this point? see `demdeck help {}`",
                        self.cmd.name.node
                    )),
            );
            self.pos = self.cmd.args.len();
            return None;
        };
        self.pos += 1;
        if !allowed.contains(&w) {
            let mut d = Diagnostic::error(format!(
                "unknown keyword `{w}` for `{}`",
                self.cmd.name.node
            ))
            .at(t.span, format!("expected one of: {}", allowed.join(", ")));
            if let Some(s) = did_you_mean(w, allowed.iter().copied()) {
                d = d.help(format!("did you mean `{s}`?"));
            } else if let Some(h) = unknown_unit(w).filter(|_| self.pos >= 2) {
                d = d.help(h);
            }
            self.diags.push(d);
            self.pos = self.cmd.args.len();
            return None;
        }
        if !self.repeatable.contains(&w) && self.seen.iter().any(|s| s == w) {
            self.diags.push(
                Diagnostic::error(format!("keyword `{w}` given twice")).at(t.span, "repeated here"),
            );
        }
        self.seen.push(w.to_string());
        Some(Spanned::new(w.to_string(), t.span))
    }

    /// Whether keyword `k` was given.
    pub fn has(&self, k: &str) -> bool {
        self.seen.iter().any(|s| s == k)
    }

    /// Report keywords that are required but absent.
    pub fn require(&mut self, keys: &[&str]) -> bool {
        let mut ok = true;
        for k in keys {
            if !self.has(k) {
                ok = false;
                let name = &self.cmd.name.node;
                self.diags.push(
                    Diagnostic::error(format!("`{name}` needs `{k}`"))
                        .at(self.cmd.name.span, format!("no `{k}` given"))
                        .help(format!("see `demdeck help {name}`")),
                );
            }
        }
        ok
    }

    /// Report tokens left over after the builder took what it understands.
    pub fn finish(&mut self) {
        if let Some(t) = self.peek() {
            let name = &self.cmd.name.node;
            let src = self.describe(t);
            // A word right after a number without a unit is most likely a misspelt unit
            // (`run 0.1 sx`).
            let after_number = self.pos > 0
                && matches!(
                    self.cmd.args[self.pos - 1].kind,
                    TokenKind::Num { unit: None, .. }
                );
            let help = match &t.kind {
                TokenKind::Word(w) if after_number => unknown_unit(w),
                _ => None,
            };
            let help = help.unwrap_or_else(|| format!("see `demdeck help {name}`"));
            self.diags.push(
                Diagnostic::error(format!("{src} is not expected after `{name}`"))
                    .at(t.span, "not expected here")
                    .help(help),
            );
            self.pos = self.cmd.args.len();
        }
    }

    fn describe(&self, t: &Token) -> String {
        match &t.kind {
            TokenKind::Word(w) => format!("the word `{w}`"),
            TokenKind::Str(s) => format!("the string \"{s}\""),
            TokenKind::Num { .. } => "a number".to_string(),
        }
    }
}

/// The hint for a word that reads like a unit demdeck does not know, if `w` does.
fn unknown_unit(w: &str) -> Option<String> {
    let like_unit = w.len() <= 6 && w.chars().all(|c| c.is_ascii_alphanumeric() || c == '/');
    (like_unit && units::lookup(w).is_none()).then(|| {
        format!("if `{w}` is a unit, it is not one demdeck knows; see `demdeck help units`")
    })
}

/// Evaluate a numeric token, apply its unit, and check the dimension against `dim`.
pub fn eval_token(
    t: &Token,
    dim: Dim,
    vars: &IndexMap<String, Quantity>,
) -> Result<Real, Diagnostic> {
    let TokenKind::Num { expr, unit } = &t.kind else {
        let what = match &t.kind {
            TokenKind::Word(w) => format!("the word `{w}`"),
            _ => "a string".to_string(),
        };
        let mut d = Diagnostic::error(format!("expected {}, found {what}", dim.describe()))
            .at(t.span, "expected a number");
        if let TokenKind::Word(w) = &t.kind
            && vars.contains_key(w.as_str())
        {
            d = d.help(format!("to use the variable, write `${{{w}}}`"));
        }
        return Err(d);
    };
    let names: Vec<&str> = vars.keys().map(String::as_str).collect();
    let mut q = expr::eval(expr, &|n| vars.get(n).copied(), &names).map_err(|d| {
        if d.primary.is_none() {
            d.at(t.span, "while evaluating this value")
        } else {
            d
        }
    })?;
    if let Some(u) = unit {
        let (factor, udim) = units::lookup(&u.node).expect("grammar only admits known units");
        if let Some(d) = q.dim.filter(|d| *d != Dim::NONE) {
            return Err(Diagnostic::error(format!(
                "a unit after a value that already has one ({})",
                d.describe()
            ))
            .at(u.span, "second unit"));
        }
        q = Quantity::with(q.value * factor, udim);
    }
    match q.dim {
        Some(d) if d != dim && !(d == Dim::NONE && dim == Dim::NONE) => {
            let units = dim.units();
            let help = if units.is_empty() {
                "write a plain number".to_string()
            } else {
                format!("units for {}: {}", dim.describe(), units.join(", "))
            };
            Err(Diagnostic::error(format!(
                "expected {}, found {}",
                dim.describe(),
                d.describe()
            ))
            .at(t.span, format!("this is {}", d.describe()))
            .help(help))
        }
        _ if !q.value.is_finite() => {
            Err(Diagnostic::error("value is not a finite number").at(t.span, "not finite"))
        }
        _ => Ok(q.value),
    }
}

impl<'a> Args<'a> {
    /// Current token index (to come back to a value whose meaning depends on later keys).
    pub fn position(&self) -> usize {
        self.pos
    }
    pub fn seek(&mut self, pos: usize) {
        self.pos = pos.min(self.cmd.args.len());
    }
    pub fn skip(&mut self, n: usize) {
        self.seek(self.pos + n);
    }
    /// Span of the next token (or of the line end).
    pub fn next_span(&self) -> Span {
        self.peek()
            .map(|t| t.span)
            .unwrap_or_else(|| self.end_span())
    }
    pub fn peek_word(&self) -> Option<&'a str> {
        self.peek().and_then(Token::word)
    }
    /// Let these keywords appear several times (e.g. `template` in a mix).
    pub fn set_repeatable(&mut self, keys: &'static [&'static str]) {
        self.repeatable = keys;
    }
}
