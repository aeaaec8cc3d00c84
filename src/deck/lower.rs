//! pest pairs -> [`ast`](super::ast) nodes. Only shape and spans; no meaning is attached.

use super::ast::{BinOp, Command, Expr, Func, Token, TokenKind};
use super::grammar::Rule;
use super::source::{FileId, Span, Spanned};
use pest::iterators::{Pair, Pairs};
use pest::pratt_parser::{Assoc, Op, PrattParser};
use std::sync::LazyLock;

/// Precedence, loosest first: `+ -`, `* /`, unary `-`, then right-associative `^`, so that
/// `-2^2` is `-(2^2)`.
static PRATT: LazyLock<PrattParser<Rule>> = LazyLock::new(|| {
    PrattParser::new()
        .op(Op::infix(Rule::add, Assoc::Left) | Op::infix(Rule::sub, Assoc::Left))
        .op(Op::infix(Rule::mul, Assoc::Left) | Op::infix(Rule::div, Assoc::Left))
        .op(Op::prefix(Rule::neg))
        .op(Op::infix(Rule::pow, Assoc::Right))
});

/// Lowers pairs parsed from a slice of one file that starts at byte `base`.
pub struct Lower {
    pub file: FileId,
    pub base: usize,
}

impl Lower {
    fn span(&self, p: &Pair<Rule>) -> Span {
        let s = p.as_span();
        Span::new(self.file, self.base + s.start(), self.base + s.end())
    }

    /// A command pair.
    pub fn command(&self, cmd: Pair<Rule>) -> Command {
        let span = self.span(&cmd);
        let mut inner = cmd.into_inner().filter(|p| p.as_rule() != Rule::token_end);
        let name = inner.next().expect("a command starts with its name");
        Command {
            name: Spanned::new(name.as_str().to_string(), self.span(&name)),
            args: inner.map(|p| self.token(p)).collect(),
            span,
        }
    }

    /// A `value` pair: its single token.
    pub fn value(&self, value: Pair<Rule>) -> Token {
        let tok = value.into_inner().next().expect("a value holds one token");
        self.token(tok)
    }

    /// A `word`, `string` or `number` pair.
    fn token(&self, p: Pair<Rule>) -> Token {
        let span = self.span(&p);
        let kind = match p.as_rule() {
            Rule::word => TokenKind::Word(p.as_str().to_string()),
            Rule::string => {
                let inner = p.into_inner().next().expect("a string has a body");
                TokenKind::Str(unescape(inner.as_str()))
            }
            Rule::number => {
                let mut inner = p.into_inner();
                let value = inner.next().expect("a number has a value part");
                let expr = match value.as_rule() {
                    Rule::literal => Expr::Number(float(value.as_str())),
                    Rule::braced => self.expr(value.into_inner()),
                    Rule::var_ref => self.var(value.into_inner().next().expect("`$` has a name")),
                    r => unreachable!("number value {r:?}"),
                };
                let unit = inner
                    .next()
                    .map(|u| Spanned::new(u.as_str().to_string(), self.span(&u)));
                TokenKind::Num { expr, unit }
            }
            r => unreachable!("token {r:?}"),
        };
        Token { kind, span }
    }

    /// The pairs inside `braced`, `group` or `call` after the function name: an `expr`
    /// followed by its closing bracket.
    fn expr(&self, mut pairs: Pairs<Rule>) -> Expr {
        let e = pairs.next().expect("an expression");
        PRATT
            .map_primary(|p| match p.as_rule() {
                Rule::expr_number => Expr::Number(float(p.as_str())),
                Rule::pi => Expr::Pi,
                Rule::var_name => self.var(p),
                Rule::group => self.expr(p.into_inner()),
                Rule::call => {
                    let mut inner = p.into_inner();
                    let func = match inner.next().expect("a call has a name").as_str() {
                        "sqrt" => Func::Sqrt,
                        "sin" => Func::Sin,
                        "cos" => Func::Cos,
                        f => unreachable!("function {f}"),
                    };
                    Expr::Call(func, Box::new(self.expr(inner)))
                }
                r => unreachable!("primary {r:?}"),
            })
            .map_prefix(|_, e| Expr::Neg(Box::new(e)))
            .map_infix(|a, op, b| {
                let op = match op.as_rule() {
                    Rule::add => BinOp::Add,
                    Rule::sub => BinOp::Sub,
                    Rule::mul => BinOp::Mul,
                    Rule::div => BinOp::Div,
                    Rule::pow => BinOp::Pow,
                    r => unreachable!("operator {r:?}"),
                };
                Expr::Bin(op, Box::new(a), Box::new(b))
            })
            .parse(e.into_inner())
    }

    fn var(&self, name: Pair<Rule>) -> Expr {
        Expr::Var(Spanned::new(name.as_str().to_string(), self.span(&name)))
    }
}

/// The grammar only admits decimal literals, which `f64` always parses (huge ones to
/// infinity, which evaluation reports).
fn float(s: &str) -> f64 {
    s.parse().expect("grammar admits only valid float literals")
}

/// `\"` -> `"` and `\\` -> `\`; other backslashes stay (Windows paths).
fn unescape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    let mut chars = s.chars();
    while let Some(c) = chars.next() {
        if c == '\\' {
            match chars.as_str().chars().next() {
                Some(n @ ('"' | '\\')) => {
                    out.push(n);
                    chars.next();
                }
                _ => out.push(c),
            }
        } else {
            out.push(c);
        }
    }
    out
}
