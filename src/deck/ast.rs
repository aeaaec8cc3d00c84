//! Owned syntax tree of a deck: commands made of tokens, every node spanned.
//! No meaning is attached here: which token is a keyword and which a value is decided by
//! the command's schema in `scene::registry`.

use super::source::{Span, Spanned};

/// A whole deck, includes already spliced in (each command keeps the span of its own file).
#[derive(Clone, Debug, Default)]
pub struct Deck {
    pub commands: Vec<Command>,
}

/// One command line (continuations joined): `name token token ...`.
#[derive(Clone, Debug)]
pub struct Command {
    pub name: Spanned<String>,
    pub args: Vec<Token>,
    /// The whole command, name to last token.
    pub span: Span,
}

/// One argument token.
#[derive(Clone, Debug)]
pub struct Token {
    pub kind: TokenKind,
    pub span: Span,
}

#[derive(Clone, Debug)]
pub enum TokenKind {
    /// A bare word: keyword, name, or `box`, `z`, `inside`, ...
    Word(String),
    /// A quoted string (file names, titles).
    Str(String),
    /// A number, variable reference or `${expression}`, with an optional unit after it.
    Num {
        expr: Expr,
        unit: Option<Spanned<String>>,
    },
}

/// An arithmetic expression. Leaves may carry units inside `${...}` only through variables.
#[derive(Clone, Debug, PartialEq)]
pub enum Expr {
    Number(f64),
    /// `${NAME}` or a bare `NAME` inside `${...}`.
    Var(Spanned<String>),
    /// The constant `pi`.
    Pi,
    Neg(Box<Expr>),
    Bin(BinOp, Box<Expr>, Box<Expr>),
    /// `sqrt(x)`, `sin(x)`, `cos(x)`.
    Call(Func, Box<Expr>),
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BinOp {
    Add,
    Sub,
    Mul,
    Div,
    Pow,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Func {
    Sqrt,
    Sin,
    Cos,
}

impl Token {
    pub fn word(&self) -> Option<&str> {
        match &self.kind {
            TokenKind::Word(w) => Some(w),
            _ => None,
        }
    }
    /// A short description for messages: "`steel`", "the number `5 mm`".
    pub fn describe(&self, text: &str) -> String {
        let src = text.get(self.span.start..self.span.end).unwrap_or("?");
        match &self.kind {
            TokenKind::Word(_) => format!("the word `{src}`"),
            TokenKind::Str(_) => format!("the string `{src}`"),
            TokenKind::Num { .. } => format!("the number `{src}`"),
        }
    }
}
