//! Evaluation of deck expressions with dimension checking.

use super::ast::Expr;
use super::diagnostic::Diagnostic;
use super::units::Quantity;

/// Evaluate `e`; `lookup` resolves variable names to their values. Errors name the offending
/// span: an unknown variable (with "did you mean"), adding a length to a time, sqrt of a
/// negative number, division by zero.
pub fn eval(
    e: &Expr,
    lookup: &dyn Fn(&str) -> Option<Quantity>,
    names: &[&str],
) -> Result<Quantity, Diagnostic> {
    todo!("parser helper {e:?} {:?} {names:?}", lookup("x"))
}
