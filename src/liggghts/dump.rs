//! Particle frames from LIGGGHTS `dump custom` text and from demdeck HDF5 dumps, in one
//! owned form so one comparison serves both codes.
//!
//! Ids and types follow demdeck: id from 0 (LIGGGHTS id - 1), type = template index
//! (LIGGGHTS atom type - 1). Rows are sorted by id.

use crate::math::{Real, Vec3};
use std::path::{Path, PathBuf};

/// One snapshot of the particles.
#[derive(Clone, Debug, Default)]
pub struct Frame {
    pub step: u64,
    /// Simulated time, s.
    pub time: Real,
    pub id: Vec<u64>,
    pub kind: Vec<u32>,
    pub x: Vec<Vec3>,
    pub v: Vec<Vec3>,
    pub omega: Vec<Vec3>,
    pub radius: Vec<Real>,
    /// Total force, when the dump has it.
    pub f: Option<Vec<Vec3>>,
}

impl Frame {
    /// Row of particle `id`.
    pub fn row(&self, id: u64) -> Option<usize> {
        self.id.binary_search(&id).ok()
    }

    fn sort_by_id(&mut self) {
        let mut order: Vec<usize> = (0..self.id.len()).collect();
        order.sort_by_key(|&k| self.id[k]);
        fn permute<T: Clone>(a: &mut Vec<T>, order: &[usize]) {
            *a = order.iter().map(|&k| a[k].clone()).collect();
        }
        permute(&mut self.id, &order);
        permute(&mut self.kind, &order);
        permute(&mut self.x, &order);
        permute(&mut self.v, &order);
        permute(&mut self.omega, &order);
        permute(&mut self.radius, &order);
        if let Some(f) = &mut self.f {
            permute(f, &order);
        }
    }
}

#[derive(thiserror::Error, Debug)]
pub enum DumpError {
    #[error("cannot read `{}`: {reason}", path.display())]
    Io { path: PathBuf, reason: String },
    #[error("`{}` line {line}: {reason}", path.display())]
    Format {
        path: PathBuf,
        line: usize,
        reason: String,
    },
}

/// Columns a frame needs, by LIGGGHTS name.
const REQUIRED: [&str; 12] = [
    "id", "type", "x", "y", "z", "vx", "vy", "vz", "omegax", "omegay", "omegaz", "radius",
];

/// Read every frame of a LIGGGHTS `dump custom` file; columns are found by name, in any
/// order; `dt` turns steps into times.
pub fn read_custom(path: &Path, dt: Real) -> Result<Vec<Frame>, DumpError> {
    let text = std::fs::read_to_string(path).map_err(|e| DumpError::Io {
        path: path.to_owned(),
        reason: e.to_string(),
    })?;
    let bad = |line: usize, reason: String| DumpError::Format {
        path: path.to_owned(),
        line: line + 1,
        reason,
    };
    let lines: Vec<&str> = text.lines().collect();
    let mut frames = Vec::new();
    let mut k = 0;
    while k < lines.len() {
        if lines[k].trim().is_empty() {
            k += 1;
            continue;
        }
        let expect = |k: usize, item: &str| {
            (lines.get(k).is_some_and(|l| l.starts_with(item)))
                .then_some(())
                .ok_or_else(|| bad(k, format!("expected `{item}`")))
        };
        let number = |k: usize| -> Result<u64, DumpError> {
            let l = lines
                .get(k)
                .ok_or_else(|| bad(k, "file ends early".into()))?;
            l.trim()
                .parse()
                .map_err(|_| bad(k, format!("expected a whole number, found `{l}`")))
        };
        expect(k, "ITEM: TIMESTEP")?;
        let step = number(k + 1)?;
        expect(k + 2, "ITEM: NUMBER OF ATOMS")?;
        let n = number(k + 3)? as usize;
        expect(k + 4, "ITEM: BOX BOUNDS")?;
        expect(k + 8, "ITEM: ATOMS")?;
        let names: Vec<&str> = lines[k + 8]["ITEM: ATOMS".len()..]
            .split_whitespace()
            .collect();
        let col = |name: &str| names.iter().position(|&c| c == name);
        let mut idx = [0usize; 12];
        for (i, name) in REQUIRED.iter().enumerate() {
            idx[i] = col(name).ok_or_else(|| bad(k + 8, format!("no column `{name}`")))?;
        }
        let force = match (col("fx"), col("fy"), col("fz")) {
            (Some(a), Some(b), Some(c)) => Some([a, b, c]),
            _ => None,
        };
        let mut fr = Frame {
            step,
            time: step as Real * dt,
            f: force.map(|_| Vec::with_capacity(n)),
            ..Frame::default()
        };
        for r in 0..n {
            let line = k + 9 + r;
            let l = lines
                .get(line)
                .ok_or_else(|| bad(line, "file ends early".into()))?;
            let vals: Vec<f64> = l
                .split_whitespace()
                .map(|w| w.parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|e| bad(line, format!("not a number: {e}")))?;
            if vals.len() != names.len() {
                return Err(bad(
                    line,
                    format!("{} values for {} columns", vals.len(), names.len()),
                ));
            }
            let v3 = |a: usize| Vec3::new(vals[idx[a]], vals[idx[a + 1]], vals[idx[a + 2]]);
            fr.id.push(vals[idx[0]] as u64 - 1);
            fr.kind.push(vals[idx[1]] as u32 - 1);
            fr.x.push(v3(2));
            fr.v.push(v3(5));
            fr.omega.push(v3(8));
            fr.radius.push(vals[idx[11]]);
            if let (Some(f), Some([a, b, c])) = (&mut fr.f, force) {
                f.push(Vec3::new(vals[a], vals[b], vals[c]));
            }
        }
        fr.sort_by_id();
        frames.push(fr);
        k += 9 + n;
    }
    Ok(frames)
}

/// Read every frame of a demdeck HDF5 dump (layout `demdeck-frames-1`); fields the dump
/// lacks are zero (force: `None`).
pub fn read_h5(path: &Path) -> Result<Vec<Frame>, DumpError> {
    let io = |e: hdf5::Error| DumpError::Io {
        path: path.to_owned(),
        reason: e.to_string(),
    };
    let file = hdf5::File::open(path).map_err(io)?;
    let group = file.group("frames").map_err(io)?;
    let mut names = group.member_names().map_err(io)?;
    names.sort();
    let mut frames = Vec::with_capacity(names.len());
    for name in names {
        let g = group.group(&name).map_err(io)?;
        let n = g
            .attr("count")
            .and_then(|a| a.read_scalar::<u64>())
            .map_err(io)? as usize;
        let vec3s = |field: &str| -> Result<Option<Vec<Vec3>>, DumpError> {
            if !g.link_exists(field) {
                return Ok(None);
            }
            let raw: Vec<f64> = g.dataset(field).and_then(|d| d.read_raw()).map_err(io)?;
            Ok(Some(
                raw.chunks_exact(3)
                    .map(|c| Vec3::new(c[0], c[1], c[2]))
                    .collect(),
            ))
        };
        let zeros = || vec![Vec3::zeros(); n];
        let mut fr = Frame {
            step: g.attr("step").and_then(|a| a.read_scalar()).map_err(io)?,
            time: g.attr("time").and_then(|a| a.read_scalar()).map_err(io)?,
            id: if g.link_exists("id") {
                g.dataset("id").and_then(|d| d.read_raw()).map_err(io)?
            } else {
                (0..n as u64).collect()
            },
            kind: if g.link_exists("template") {
                let t: Vec<u16> = g
                    .dataset("template")
                    .and_then(|d| d.read_raw())
                    .map_err(io)?;
                t.into_iter().map(u32::from).collect()
            } else {
                vec![0; n]
            },
            x: vec3s("position")?.unwrap_or_else(zeros),
            v: vec3s("velocity")?.unwrap_or_else(zeros),
            omega: vec3s("omega")?.unwrap_or_else(zeros),
            radius: if g.link_exists("radius") {
                g.dataset("radius").and_then(|d| d.read_raw()).map_err(io)?
            } else {
                vec![0.0; n]
            },
            f: vec3s("force")?,
        };
        fr.sort_by_id();
        frames.push(fr);
    }
    Ok(frames)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_columns_by_name_in_any_order_and_sorts_by_id() {
        let text = "ITEM: TIMESTEP\n10\nITEM: NUMBER OF ATOMS\n2\nITEM: BOX BOUNDS ff ff ff\n\
                    0 1\n0 1\n0 1\nITEM: ATOMS radius id type z y x vx vy vz omegax omegay omegaz fx fy fz\n\
                    0.5 2 1 3 2 1 0 0 0 0 0 0 1 2 3\n0.25 1 2 6 5 4 7 8 9 1 2 3 0 0 0\n";
        let path = std::env::temp_dir().join(format!("demdeck-dump-{}.txt", std::process::id()));
        std::fs::write(&path, text).unwrap();
        let frames = read_custom(&path, 0.5).unwrap();
        std::fs::remove_file(&path).unwrap();
        let f = &frames[0];
        assert_eq!((f.step, f.time), (10, 5.0));
        assert_eq!(f.id, [0, 1]);
        // The second row has the smaller id: it comes first.
        assert_eq!(f.kind, [1, 0]);
        assert_eq!(f.x[0], Vec3::new(4.0, 5.0, 6.0));
        assert_eq!(f.x[1], Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(f.omega[0], Vec3::new(1.0, 2.0, 3.0));
        assert_eq!(f.radius, [0.25, 0.5]);
        assert_eq!(f.f.as_ref().unwrap()[1], Vec3::new(1.0, 2.0, 3.0));
    }
}
