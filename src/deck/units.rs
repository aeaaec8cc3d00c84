//! Physical dimensions and unit literals: every deck number is converted to SI here and
//! checked against the dimension the field expects.

use std::fmt;

/// Exponents of (length, mass, time, angle). Angle is kept as its own dimension so that
/// `rpm` (angle/time) and `Hz` (1/time) cannot be mixed up.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct Dim {
    pub l: i8,
    pub m: i8,
    pub t: i8,
    pub a: i8,
}

impl Dim {
    pub const fn new(l: i8, m: i8, t: i8, a: i8) -> Dim {
        Dim { l, m, t, a }
    }
    pub const NONE: Dim = Dim::new(0, 0, 0, 0);
    pub const LENGTH: Dim = Dim::new(1, 0, 0, 0);
    pub const MASS: Dim = Dim::new(0, 1, 0, 0);
    pub const TIME: Dim = Dim::new(0, 0, 1, 0);
    pub const ANGLE: Dim = Dim::new(0, 0, 0, 1);
    pub const DENSITY: Dim = Dim::new(-3, 1, 0, 0);
    pub const FORCE: Dim = Dim::new(1, 1, -2, 0);
    pub const STIFFNESS: Dim = Dim::new(0, 1, -2, 0);
    pub const PRESSURE: Dim = Dim::new(-1, 1, -2, 0);
    pub const FREQUENCY: Dim = Dim::new(0, 0, -1, 0);
    pub const ANGULAR_VELOCITY: Dim = Dim::new(0, 0, -1, 1);
    pub const VELOCITY: Dim = Dim::new(1, 0, -1, 0);
    pub const ACCELERATION: Dim = Dim::new(1, 0, -2, 0);
    pub const ENERGY: Dim = Dim::new(2, 1, -2, 0);

    pub fn powi(self, n: i8) -> Dim {
        Dim::new(self.l * n, self.m * n, self.t * n, self.a * n)
    }

    /// Name of the dimension and its SI unit, e.g. "a stiffness (N/m)".
    pub fn describe(self) -> String {
        let named = NAMES.iter().find(|(d, _, _)| *d == self);
        match named {
            Some((_, name, si)) => format!("{name} ({si})"),
            None => format!("a quantity of dimension {self}"),
        }
    }

    /// The units a user may write for this dimension.
    pub fn units(self) -> Vec<&'static str> {
        UNITS.iter().filter(|u| u.2 == self).map(|u| u.0).collect()
    }
}

const NAMES: &[(Dim, &str, &str)] = &[
    (Dim::NONE, "a plain number", "no unit"),
    (Dim::LENGTH, "a length", "m"),
    (Dim::MASS, "a mass", "kg"),
    (Dim::TIME, "a time", "s"),
    (Dim::ANGLE, "an angle", "rad"),
    (Dim::DENSITY, "a density", "kg/m3"),
    (Dim::FORCE, "a force", "N"),
    (Dim::STIFFNESS, "a stiffness", "N/m"),
    (Dim::PRESSURE, "a pressure or modulus", "Pa"),
    (Dim::FREQUENCY, "a frequency", "Hz"),
    (Dim::ANGULAR_VELOCITY, "an angular velocity", "rad/s"),
    (Dim::VELOCITY, "a velocity", "m/s"),
    (Dim::ACCELERATION, "an acceleration", "m/s2"),
    (Dim::ENERGY, "an energy", "J"),
];

impl std::ops::Mul for Dim {
    type Output = Dim;
    fn mul(self, o: Dim) -> Dim {
        Dim::new(self.l + o.l, self.m + o.m, self.t + o.t, self.a + o.a)
    }
}

impl std::ops::Div for Dim {
    type Output = Dim;
    fn div(self, o: Dim) -> Dim {
        Dim::new(self.l - o.l, self.m - o.m, self.t - o.t, self.a - o.a)
    }
}

impl fmt::Display for Dim {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let mut parts = Vec::new();
        for (e, s) in [
            (self.l, "m"),
            (self.m, "kg"),
            (self.t, "s"),
            (self.a, "rad"),
        ] {
            match e {
                0 => {}
                1 => parts.push(s.to_string()),
                _ => parts.push(format!("{s}^{e}")),
            }
        }
        if parts.is_empty() {
            f.write_str("1")
        } else {
            f.write_str(&parts.join(" "))
        }
    }
}

/// (spelling, factor to SI, dimension). The grammar's `unit` rule lists the same spellings.
pub const UNITS: &[(&str, f64, Dim)] = &[
    ("m", 1.0, Dim::LENGTH),
    ("cm", 1e-2, Dim::LENGTH),
    ("mm", 1e-3, Dim::LENGTH),
    ("um", 1e-6, Dim::LENGTH),
    ("s", 1.0, Dim::TIME),
    ("ms", 1e-3, Dim::TIME),
    ("us", 1e-6, Dim::TIME),
    ("kg", 1.0, Dim::MASS),
    ("g", 1e-3, Dim::MASS),
    ("kg/m3", 1.0, Dim::DENSITY),
    ("g/cm3", 1e3, Dim::DENSITY),
    ("N", 1.0, Dim::FORCE),
    ("N/m", 1.0, Dim::STIFFNESS),
    ("Pa", 1.0, Dim::PRESSURE),
    ("kPa", 1e3, Dim::PRESSURE),
    ("MPa", 1e6, Dim::PRESSURE),
    ("GPa", 1e9, Dim::PRESSURE),
    ("Hz", 1.0, Dim::FREQUENCY),
    ("rpm", std::f64::consts::PI / 30.0, Dim::ANGULAR_VELOCITY),
    ("rad/s", 1.0, Dim::ANGULAR_VELOCITY),
    ("deg", std::f64::consts::PI / 180.0, Dim::ANGLE),
    ("rad", 1.0, Dim::ANGLE),
    ("m/s", 1.0, Dim::VELOCITY),
    ("mm/s", 1e-3, Dim::VELOCITY),
    ("m/s2", 1.0, Dim::ACCELERATION),
    ("J", 1.0, Dim::ENERGY),
];

/// Look up a unit spelling: (factor to SI, dimension).
pub fn lookup(unit: &str) -> Option<(f64, Dim)> {
    UNITS.iter().find(|u| u.0 == unit).map(|u| (u.1, u.2))
}

/// A number in SI with its dimension; `dim == None` means a bare number, which takes
/// whatever dimension the field expects (a bare number is SI).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quantity {
    pub value: f64,
    pub dim: Option<Dim>,
}

impl Quantity {
    pub fn bare(value: f64) -> Self {
        Quantity { value, dim: None }
    }
    pub fn with(value: f64, dim: Dim) -> Self {
        Quantity {
            value,
            dim: Some(dim),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    #[test]
    fn units_convert_to_si_with_dimension() {
        assert_eq!(lookup("mm"), Some((1e-3, Dim::LENGTH)));
        let (f, d) = lookup("rpm").unwrap();
        assert!((10.0 * f - 1.0471975511965976).abs() < 1e-15);
        assert_eq!(d, Dim::ANGULAR_VELOCITY);
        assert_eq!(Dim::FORCE / Dim::LENGTH, Dim::STIFFNESS);
        assert_eq!(Dim::STIFFNESS.describe(), "a stiffness (N/m)");
        assert_ne!(Dim::FREQUENCY, Dim::ANGULAR_VELOCITY);
    }
}
