//! Evaluation of deck expressions with dimension checking.

// `eval` returns a whole `Diagnostic` by its given signature; errors are rare, so the size
// of the error variant does not matter.

use super::ast::{BinOp, Expr, Func};
use super::diagnostic::{Diagnostic, did_you_mean};
use super::source::Spanned;
use super::units::{Dim, Quantity};

/// Evaluate `e`; `lookup` resolves variable names to their values. Errors name the offending
/// span: an unknown variable (with "did you mean"), adding a length to a time, sqrt of a
/// negative number, division by zero.
///
/// Only variables carry spans; other errors come without a primary span so that the caller
/// can point at the whole `${...}` token.
pub fn eval(
    e: &Expr,
    lookup: &dyn Fn(&str) -> Option<Quantity>,
    names: &[&str],
) -> Result<Quantity, Diagnostic> {
    let q = match e {
        Expr::Number(v) => Quantity::bare(*v),
        Expr::Pi => Quantity::bare(std::f64::consts::PI),
        Expr::Var(name) => lookup(&name.node).ok_or_else(|| unknown(name, names))?,
        Expr::Neg(x) => {
            let q = eval(x, lookup, names)?;
            Quantity {
                value: -q.value,
                ..q
            }
        }
        Expr::Bin(op, a, b) => binary(*op, eval(a, lookup, names)?, eval(b, lookup, names)?)?,
        Expr::Call(f, x) => call(*f, eval(x, lookup, names)?)?,
    };
    if !q.value.is_finite() {
        return Err(Diagnostic::error(format!(
            "the result is not a finite number ({})",
            q.value
        ))
        .help("check for overflow or an invalid operation such as a fractional power of a negative number"));
    }
    Ok(q)
}

fn unknown(var: &Spanned<String>, names: &[&str]) -> Diagnostic {
    let name = &var.node;
    let help = match did_you_mean(name, names.iter().copied()) {
        Some(s) => format!("did you mean `{s}`?"),
        None => format!("define it with `variable {name} VALUE` before use"),
    };
    Diagnostic::error(format!("unknown variable `{name}`"))
        .at(var.span, "not defined")
        .help(help)
}

fn binary(op: BinOp, a: Quantity, b: Quantity) -> Result<Quantity, Diagnostic> {
    match op {
        BinOp::Add | BinOp::Sub => {
            let dim = match (a.dim, b.dim) {
                (None, d) | (d, None) => d,
                (Some(x), Some(y)) if x == y => Some(x),
                (Some(x), Some(y)) => {
                    let msg = if op == BinOp::Add {
                        format!("cannot add {} and {}", x.describe(), y.describe())
                    } else {
                        format!("cannot subtract {} from {}", y.describe(), x.describe())
                    };
                    return Err(Diagnostic::error(msg)
                        .help("both sides of `+` and `-` must have the same dimension"));
                }
            };
            let value = if op == BinOp::Add {
                a.value + b.value
            } else {
                a.value - b.value
            };
            Ok(Quantity { value, dim })
        }
        BinOp::Mul | BinOp::Div => {
            let sign = if op == BinOp::Mul { 1 } else { -1 };
            if op == BinOp::Div && b.value == 0.0 {
                return Err(Diagnostic::error("division by zero"));
            }
            let dim = match (a.dim, b.dim) {
                (None, None) => None,
                (x, y) => Some(combine(
                    x.unwrap_or(Dim::NONE),
                    y.unwrap_or(Dim::NONE),
                    sign,
                )?),
            };
            let value = if op == BinOp::Mul {
                a.value * b.value
            } else {
                a.value / b.value
            };
            Ok(Quantity { value, dim })
        }
        BinOp::Pow => power(a, b),
    }
}

/// `a^b`: the exponent is a plain number; a dimensioned base needs a whole exponent.
fn power(a: Quantity, b: Quantity) -> Result<Quantity, Diagnostic> {
    if let Some(d) = b.dim.filter(|d| *d != Dim::NONE) {
        return Err(Diagnostic::error(format!(
            "the exponent of `^` must be a plain number, not {}",
            d.describe()
        )));
    }
    let dim = match a.dim {
        Some(d) if d != Dim::NONE => {
            let n = b.value;
            let whole = n.fract() == 0.0 && n.abs() <= f64::from(i8::MAX);
            let raised = whole.then(|| scale(d, n as i8)).flatten();
            Some(raised.ok_or_else(|| {
                Diagnostic::error(format!(
                    "cannot raise {} to the power {n}: the exponent of a quantity with a unit must be a small whole number",
                    d.describe()
                ))
            })?)
        }
        d => d,
    };
    Ok(Quantity {
        value: a.value.powf(b.value),
        dim,
    })
}

fn call(f: Func, x: Quantity) -> Result<Quantity, Diagnostic> {
    match f {
        Func::Sqrt => {
            if x.value < 0.0 {
                return Err(Diagnostic::error(format!(
                    "cannot take the square root of a negative number ({})",
                    x.value
                )));
            }
            let dim = match x.dim {
                None => None,
                Some(d) => Some(halve(d).ok_or_else(|| {
                    Diagnostic::error(format!(
                        "cannot take the square root of {}: its unit has odd powers",
                        d.describe()
                    ))
                })?),
            };
            Ok(Quantity {
                value: x.value.sqrt(),
                dim,
            })
        }
        Func::Sin | Func::Cos => {
            if let Some(d) = x.dim.filter(|d| *d != Dim::NONE && *d != Dim::ANGLE) {
                let name = if f == Func::Sin { "sin" } else { "cos" };
                return Err(Diagnostic::error(format!(
                    "`{name}` needs an angle or a plain number, not {}",
                    d.describe()
                )));
            }
            let v = if f == Func::Sin {
                x.value.sin()
            } else {
                x.value.cos()
            };
            Ok(Quantity::bare(v))
        }
    }
}

/// `a * b^sign` on exponents, refusing exponents that do not fit (instead of overflowing).
fn combine(a: Dim, b: Dim, sign: i8) -> Result<Dim, Diagnostic> {
    let f = |x: i8, y: i8| y.checked_mul(sign).and_then(|y| x.checked_add(y));
    match (f(a.l, b.l), f(a.m, b.m), f(a.t, b.t), f(a.a, b.a)) {
        (Some(l), Some(m), Some(t), Some(an)) => Ok(Dim::new(l, m, t, an)),
        _ => Err(Diagnostic::error(
            "the unit of the result has too large powers",
        )),
    }
}

fn scale(d: Dim, n: i8) -> Option<Dim> {
    Some(Dim::new(
        d.l.checked_mul(n)?,
        d.m.checked_mul(n)?,
        d.t.checked_mul(n)?,
        d.a.checked_mul(n)?,
    ))
}

fn halve(d: Dim) -> Option<Dim> {
    let h = |x: i8| (x % 2 == 0).then_some(x / 2);
    Some(Dim::new(h(d.l)?, h(d.m)?, h(d.t)?, h(d.a)?))
}

#[cfg(test)]
mod tests {
    use super::super::ast::TokenKind;
    use super::super::{SourceMap, parse_value};
    use super::*;

    /// Variables `d` = 2 mm, `t` = 1 ms, `a` = 90 deg, `n` = 4 (bare), `z` = 0.
    fn run(text: &str) -> (Result<Quantity, Diagnostic>, SourceMap) {
        let mut sources = SourceMap::default();
        let tok = parse_value("expr", text, &mut sources).expect("parses");
        let TokenKind::Num { expr, .. } = tok.kind else {
            panic!("not a number")
        };
        let vars = [
            ("d", Quantity::with(2e-3, Dim::LENGTH)),
            ("t", Quantity::with(1e-3, Dim::TIME)),
            ("a", Quantity::with(std::f64::consts::FRAC_PI_2, Dim::ANGLE)),
            ("n", Quantity::bare(4.0)),
            ("z", Quantity::bare(0.0)),
        ];
        let lookup = |name: &str| vars.iter().find(|v| v.0 == name).map(|v| v.1);
        let names: Vec<&str> = vars.iter().map(|v| v.0).collect();
        (eval(&expr, &lookup, &names), sources)
    }

    fn ok(text: &str) -> Quantity {
        run(text)
            .0
            .unwrap_or_else(|e| panic!("{text}: {}", e.message))
    }

    fn err(text: &str) -> Diagnostic {
        run(text).0.expect_err(text)
    }

    fn close(q: Quantity, value: f64, dim: Option<Dim>) -> bool {
        (q.value - value).abs() <= 1e-12 * value.abs().max(1.0) && q.dim == dim
    }

    #[test]
    fn dimensions_follow_the_operators() {
        assert!(close(ok("${d * d / t}"), 4e-3, Some(Dim::new(2, 0, -1, 0))));
        assert!(close(ok("${d + 1}"), 1.002, Some(Dim::LENGTH)));
        assert!(close(ok("${2 * d}"), 4e-3, Some(Dim::LENGTH)));
        assert!(close(ok("${n * 2}"), 8.0, None));
        assert!(close(ok("${d / d}"), 1.0, Some(Dim::NONE)));
        assert!(close(ok("${d^2}"), 4e-6, Some(Dim::new(2, 0, 0, 0))));
        assert!(close(ok("${sqrt(d*d)}"), 2e-3, Some(Dim::LENGTH)));
        assert!(close(ok("${-t}"), -1e-3, Some(Dim::TIME)));
        assert!(close(ok("${sin(a)}"), 1.0, None));
        assert!(close(ok("${n^0.5}"), 2.0, None));
    }

    #[test]
    fn mixing_dimensions_is_an_error() {
        assert_eq!(
            err("${d + t}").message,
            "cannot add a length (m) and a time (s)"
        );
        assert_eq!(
            err("${d - t}").message,
            "cannot subtract a time (s) from a length (m)"
        );
        assert!(
            err("${d^0.5}")
                .message
                .starts_with("cannot raise a length (m)")
        );
        assert!(err("${2^d}").message.contains("exponent"));
        assert!(
            err("${sqrt(d)}")
                .message
                .contains("square root of a length")
        );
        assert!(err("${sin(d)}").message.contains("angle"));
    }

    #[test]
    fn arithmetic_errors() {
        assert_eq!(err("${1/z}").message, "division by zero");
        assert!(err("${sqrt(-n)}").message.contains("negative"));
        assert!(err("${10^400}").message.contains("not a finite number"));
        assert!(err("${(-8)^(1/3)}").message.contains("not a finite number"));
        assert!(err("${1/z}").primary.is_none());
    }

    #[test]
    fn unknown_variables_are_located_and_suggested() {
        let (r, sources) = run("${2 * dd}");
        let e = r.unwrap_err();
        assert_eq!(e.message, "unknown variable `dd`");
        assert_eq!(e.help.as_deref(), Some("did you mean `d`?"));
        assert_eq!(e.location(&sources).as_deref(), Some("expr:1:7"));
        assert_eq!(
            err("$speed").help.as_deref(),
            Some("define it with `variable speed VALUE` before use")
        );
    }
}
