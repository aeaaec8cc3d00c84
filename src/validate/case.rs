//! `case.toml`: the small TOML subset a validation case is described in (top-level
//! `key = value` lines and `[quantity.NAME]` tables, strings in double quotes, numbers).

use crate::math::Real;
use std::collections::BTreeMap;
use std::path::Path;

/// A value of the subset.
#[derive(Clone, Debug)]
pub enum Value {
    Str(String),
    Num(Real),
}

/// One compared quantity: its tolerance, whether it is absolute, and why.
#[derive(Clone, Debug)]
pub struct Quantity {
    pub name: String,
    pub tolerance: Real,
    /// `kind = "absolute"`: |a - b|; otherwise |a - b| / |b|.
    pub absolute: bool,
    pub reason: String,
}

/// A parsed `case.toml`.
#[derive(Clone, Debug)]
pub struct CaseToml {
    pub top: BTreeMap<String, Value>,
    pub quantities: Vec<Quantity>,
}

impl CaseToml {
    pub fn read(path: &Path) -> Result<CaseToml, String> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
        let at = |n: usize, what: &str| format!("{}:{}: {what}", path.display(), n + 1);
        let mut top = BTreeMap::new();
        let mut tables: Vec<(String, BTreeMap<String, Value>)> = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.trim();
            if line.is_empty() || line.starts_with('#') {
                continue;
            }
            if let Some(name) = line.strip_prefix("[quantity.") {
                tables.push((name.trim_end_matches(']').to_string(), BTreeMap::new()));
                continue;
            }
            let (k, v) = line
                .split_once('=')
                .ok_or_else(|| at(n, "expected key = value"))?;
            let v = v.trim();
            let value = match v.strip_prefix('"') {
                Some(s) => Value::Str(s.trim_end_matches('"').to_string()),
                None => Value::Num(
                    v.parse()
                        .map_err(|_| at(n, &format!("`{v}` is not a number")))?,
                ),
            };
            match tables.last_mut() {
                Some((_, q)) => q.insert(k.trim().to_string(), value),
                None => top.insert(k.trim().to_string(), value),
            };
        }
        let quantities = (tables.into_iter())
            .map(|(name, q)| {
                let tolerance = match q.get("tolerance") {
                    Some(Value::Num(x)) => *x,
                    _ => {
                        return Err(format!(
                            "{}: [quantity.{name}] needs a tolerance",
                            path.display()
                        ));
                    }
                };
                let text = |k: &str| match q.get(k) {
                    Some(Value::Str(s)) => s.clone(),
                    _ => String::new(),
                };
                Ok(Quantity {
                    absolute: text("kind") == "absolute",
                    reason: text("reason"),
                    tolerance,
                    name,
                })
            })
            .collect::<Result<_, _>>()?;
        Ok(CaseToml { top, quantities })
    }

    /// `seeds = "7 8 9"`: the case is run once per seed (`--set seed=N`, so the deck says
    /// `seed ${seed}`) and compared on the means; empty when the key is missing.
    pub fn seeds(&self) -> Result<Vec<u64>, String> {
        (self.str("seeds").split_whitespace())
            .map(|s| {
                s.parse()
                    .map_err(|_| format!("case.toml: seeds: `{s}` is not a whole number"))
            })
            .collect()
    }

    /// A top-level string ("" when missing).
    pub fn str(&self, key: &str) -> &str {
        match self.top.get(key) {
            Some(Value::Str(s)) => s,
            _ => "",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> CaseToml {
        let path = std::env::temp_dir().join(format!("case-{}.toml", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let t = CaseToml::read(&path).unwrap();
        std::fs::remove_file(&path).unwrap();
        t
    }

    #[test]
    fn seeds_are_whole_numbers_or_an_error() {
        assert_eq!(
            parse("seeds = \"7 8  9\"\n").seeds().unwrap(),
            vec![7, 8, 9]
        );
        assert!(parse("dump = \"bed\"\n").seeds().unwrap().is_empty());
        let e = parse("seeds = \"7 x\"\n").seeds().unwrap_err();
        assert!(e.contains("`x` is not a whole number"), "{e}");
    }
}
