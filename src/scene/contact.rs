//! Contact laws per material pair (paper-notes.md) and the per-pair constants the engine
//! uses, derived once per (template, template) and (template, wall material) pair.

use super::{Material, MaterialId};
use crate::deck::source::Span;
use crate::math::Real;
use std::f64::consts::PI;

/// What the deck says for one material pair.
#[derive(Clone, Debug)]
pub struct PairLaw {
    /// Normal stiffness k_n, N/m.
    pub kn: Real,
    /// Coefficient of restitution e_n in (0, 1].
    pub en: Real,
    /// Sliding (Coulomb) friction coefficient mu_c >= 0.
    pub mu: Real,
    /// Rolling friction length mu_roll >= 0, m (constant directional torque).
    pub muroll: Real,
    /// Clamp the normal force at zero (LIGGGHTS `limitForce on`); off by default because the
    /// plain dashpot is what makes the restitution exactly e_n.
    pub limit_force: bool,
    /// Rolling torque from the elastic part k_n delta of the normal force (LIGGGHTS `cdt`)
    /// instead of the total |F_n| (the study's definition, the default).
    pub rolling_elastic: bool,
    /// Cap the rolling torque so that one step cannot reverse the relative rotation (the
    /// default); off is LIGGGHTS cdt, whose torque flips every step once rolling has stopped.
    pub rolling_cap: bool,
    /// The rolling torque opposes the whole relative rotation, twist about the normal
    /// included (the study's, the default); off removes its normal part, as LIGGGHTS cdt.
    pub rolling_torsion: bool,
    /// At a wall, the rolling torque acts on the particle's own spin (LIGGGHTS cdt) instead of
    /// its spin relative to the wall's (the default; they differ at rotating walls only).
    pub rolling_wall_own: bool,
    pub span: Span,
}

impl PairLaw {
    /// The law with the study's defaults for the options (plain dashpot, rolling torque from
    /// the total normal force).
    pub fn new(kn: Real, en: Real, mu: Real, muroll: Real, span: Span) -> PairLaw {
        PairLaw {
            kn,
            en,
            mu,
            muroll,
            limit_force: false,
            rolling_elastic: false,
            rolling_cap: true,
            rolling_torsion: true,
            rolling_wall_own: false,
            span,
        }
    }
}

/// Per-material-pair laws, with an optional `contact default` for pairs without a line.
#[derive(Clone, Debug, Default)]
pub struct ContactTable {
    n: usize,
    pairs: Vec<Option<PairLaw>>,
    pub default: Option<PairLaw>,
}

impl ContactTable {
    pub fn new(n_materials: usize) -> Self {
        ContactTable {
            n: n_materials,
            pairs: vec![None; n_materials * n_materials],
            default: None,
        }
    }
    fn idx(&self, a: MaterialId, b: MaterialId) -> usize {
        let (a, b) = (a.min(b) as usize, a.max(b) as usize);
        a * self.n + b
    }
    /// Set the law of a pair (symmetric). Returns the previous one if the pair was set.
    pub fn set(&mut self, a: MaterialId, b: MaterialId, law: PairLaw) -> Option<PairLaw> {
        let i = self.idx(a, b);
        self.pairs[i].replace(law)
    }
    /// The explicit law of a pair, if any.
    pub fn explicit(&self, a: MaterialId, b: MaterialId) -> Option<&PairLaw> {
        self.pairs[self.idx(a, b)].as_ref()
    }
    /// The law that applies: the explicit line, else the default.
    pub fn get(&self, a: MaterialId, b: MaterialId) -> Option<&PairLaw> {
        self.explicit(a, b).or(self.default.as_ref())
    }
    /// Any pair (explicit or default) with rolling friction?
    pub fn any(&self, f: impl Fn(&PairLaw) -> bool) -> bool {
        self.pairs
            .iter()
            .flatten()
            .chain(self.default.iter())
            .any(f)
    }
}

/// Tangential stiffness ratio kappa from both materials' E and nu (paper-notes.md).
pub fn kappa(a: &Material, b: &Material) -> Real {
    let (ga, gb) = (a.shear_modulus(), b.shear_modulus());
    let (na, nb) = (a.poisson, b.poisson);
    ((1.0 - na) / ga + (1.0 - nb) / gb) / ((1.0 - 0.5 * na) / ga + (1.0 - 0.5 * nb) / gb)
}

/// Engine constants of one contact type (a pair of templates, or a template and a wall).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PairParams {
    pub kn: Real,
    pub kt: Real,
    /// Normal damping coefficient gamma_n, kg/s (force = k_n delta + gamma_n v_n).
    pub gamma_n: Real,
    pub mu: Real,
    pub muroll: Real,
    /// Effective mass, kg.
    pub meff: Real,
    /// Contact duration t_n, s.
    pub tn: Real,
    pub limit_force: bool,
    pub rolling_elastic: bool,
    pub rolling_cap: bool,
    pub rolling_torsion: bool,
    pub rolling_wall_own: bool,
}

impl PairParams {
    /// gamma_n = 2 sqrt(m_eff k_n) (-ln e) / sqrt(pi^2 + ln^2 e): exact restitution e_n;
    /// t_n = pi / sqrt(k_n/m_eff - (gamma_n / 2 m_eff)^2); k_t = kappa m_eff (pi/t_n)^2.
    pub fn derive(law: &PairLaw, kappa: Real, meff: Real) -> PairParams {
        let ln_e = law.en.ln();
        let gamma_n = 2.0 * (meff * law.kn).sqrt() * (-ln_e) / (PI * PI + ln_e * ln_e).sqrt();
        let g = gamma_n / (2.0 * meff);
        let omega = (law.kn / meff - g * g).sqrt();
        let tn = PI / omega;
        PairParams {
            kn: law.kn,
            kt: kappa * meff * (PI / tn).powi(2),
            gamma_n,
            mu: law.mu,
            muroll: law.muroll,
            meff,
            tn,
            limit_force: law.limit_force,
            rolling_elastic: law.rolling_elastic,
            rolling_cap: law.rolling_cap,
            rolling_torsion: law.rolling_torsion,
            rolling_wall_own: law.rolling_wall_own,
        }
    }

    /// The same law as `o` but for the constants that follow m_eff (gamma_n, k_t, m_eff,
    /// t_n): one material pair in a mixture of sizes.
    pub fn differs_only_by_mass(&self, o: &PairParams) -> bool {
        let same_mass = PairParams {
            gamma_n: o.gamma_n,
            kt: o.kt,
            meff: o.meff,
            tn: o.tn,
            ..*self
        };
        same_mass == *o
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn law(en: Real) -> PairLaw {
        PairLaw::new(1e5, en, 0.0, 0.0, Span::default())
    }

    /// Sizes of one law differ only by mass, though gamma_n, t_n and k_t (in its last
    /// bits) follow m_eff; another friction is another law.
    #[test]
    fn sizes_of_one_law_differ_only_by_mass() {
        let (small, large) = (
            PairParams::derive(&law(0.8), 0.9, 1e-5),
            PairParams::derive(&law(0.8), 0.9, 4e-5),
        );
        assert!(small.gamma_n != large.gamma_n && small.tn != large.tn);
        assert!(small.differs_only_by_mass(&large) && large.differs_only_by_mass(&small));
        let rough = PairParams { mu: 0.5, ..large };
        assert!(!small.differs_only_by_mass(&rough));
    }

    #[test]
    fn contact_duration_matches_paper_reference_impact() {
        // paper-notes.md: 5 mm POM (m = 9.3593e-5 kg) on a wall, e_n = 0.80 -> t_n = 9.6353e-5 s.
        let p = PairParams::derive(&law(0.8), 1.0, 9.3593e-5);
        assert!(
            (p.tn - 9.6353e-5).abs() / 9.6353e-5 < 1e-4,
            "t_n = {} s, expected 9.6353e-5 s",
            p.tn
        );
    }

    #[test]
    fn undamped_pair_has_no_damping_and_half_period_duration() {
        let p = PairParams::derive(&law(1.0), 1.0, 1e-4);
        assert_eq!(p.gamma_n, 0.0);
        assert!((p.tn - PI * (1e-4f64 / 1e5).sqrt()).abs() < 1e-15);
        assert!((p.kt - 1e5).abs() < 1e-6);
    }
}
