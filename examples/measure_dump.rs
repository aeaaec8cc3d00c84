//! The measured quantity of a run, computed from a LIGGGHTS `dump custom` file with
//! demdeck's own measure code, so a LIGGGHTS run can be scored like a demdeck run
//! (benches/accuracy.py uses it).
//!
//!   measure_dump rebound DUMP            first-impact rebound ratio of particle 0 on the
//!                                        plane z = 0 (dump every step for a sharp value)
//!   measure_dump repose DUMP             static angle of repose of the last frame, heap
//!                                        around the z axis through the origin
//!   measure_dump drum DUMP AXIS RADIUS FROM EVERY
//!                                        dynamic angle, mean over samples at FROM,
//!                                        FROM + EVERY, ... (the frame nearest each time),
//!                                        drum along axis AXIS (0/1/2) through the origin
//!
//! Frame times come from step * DT; DT is read from the environment variable DT (s).
//! Prints one JSON object: {"value": .., "std": .., "n": ..}.
//!
//! The logic mirrors src/measure/probe.rs: `rebound` is |v_n after| / |v_n before| of the
//! first wall contact (contact = the sphere overlaps the plane), `repose` and `drum` call
//! `measure::repose::static_angle` and `measure::drum::dynamic_angle` with the deck's
//! defaults (8 sectors, fit 0.2-0.8; bins of one radius, at least 3 particles, margin 0),
//! `up` = +z (gravity along -z in the benchmark decks).

use demdeck::liggghts::{Frame, read_custom};
use demdeck::math::Vec3;
use demdeck::measure::{Particles, Stat, drum, repose};
use std::path::Path;
use std::process::ExitCode;

fn particles(f: &Frame) -> (Vec<f64>, Vec<Vec3>, Vec<f64>) {
    // Masses are not used by the angle measures; r^3 keeps them proportional anyway.
    let mass = f.radius.iter().map(|r| r * r * r).collect();
    (f.radius.clone(), f.x.clone(), mass)
}

fn rebound(frames: &[Frame]) -> Result<Stat, String> {
    let mut before: Option<Vec3> = None;
    let mut in_contact = false;
    for f in frames {
        let k = f.row(0).ok_or("particle 0 missing from a frame")?;
        let (z, r, v) = (f.x[k].z, f.radius[k], f.v[k]);
        let touches = z - r < 0.0;
        match (in_contact, touches) {
            (false, false) => before = Some(v),
            (false, true) => in_contact = true,
            (true, false) => {
                let v_in = before.unwrap_or(v);
                let (a, b) = (v_in.z.abs(), v.z.abs());
                return Ok(Stat::from_samples(&[b / a]));
            }
            (true, true) => {}
        }
    }
    Err("no completed wall contact in the dump".into())
}

fn repose_last(frames: &[Frame]) -> Result<Stat, String> {
    let f = frames.last().ok_or("empty dump")?;
    let (r, x, mass) = particles(f);
    let p = Particles {
        x: &x,
        r: &r,
        mass: &mass,
    };
    let res = repose::static_angle(
        &p,
        Vec3::zeros(),
        Vec3::z(),
        &repose::ReposeOptions::default(),
    )
    .map_err(|e| e.to_string())?;
    Ok(res.angle)
}

fn drum_mean(
    frames: &[Frame],
    axis: usize,
    radius: f64,
    from: f64,
    every: f64,
) -> Result<Stat, String> {
    let end = frames.last().ok_or("empty dump")?.time;
    let mut values = Vec::new();
    let mut t = from;
    while t <= end + 1e-9 {
        let f = frames
            .iter()
            .min_by(|a, b| (a.time - t).abs().total_cmp(&(b.time - t).abs()))
            .unwrap();
        let (r, x, mass) = particles(f);
        let p = Particles {
            x: &x,
            r: &r,
            mass: &mass,
        };
        let res = drum::dynamic_angle(
            &p,
            axis,
            Vec3::zeros(),
            radius,
            Vec3::z(),
            &drum::DrumOptions::default(),
        )
        .map_err(|e| format!("at t = {:.4} s: {e}", f.time))?;
        values.push(res.angle);
        t += every;
    }
    Ok(Stat::from_samples(&values))
}

fn main() -> ExitCode {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let dt: f64 = std::env::var("DT")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(1.0);
    let usage =
        "usage: DT=STEP measure_dump rebound|repose DUMP | drum DUMP AXIS RADIUS FROM EVERY";
    if args.len() < 2 {
        eprintln!("{usage}");
        return ExitCode::from(2);
    }
    let frames = match read_custom(Path::new(&args[1]), dt) {
        Ok(f) => f,
        Err(e) => {
            eprintln!("error: {e}");
            return ExitCode::from(1);
        }
    };
    let num = |k: usize| args.get(k).and_then(|s| s.parse::<f64>().ok());
    let res = match args[0].as_str() {
        "rebound" => rebound(&frames),
        "repose" => repose_last(&frames),
        "drum" => match (num(2), num(3), num(4), num(5)) {
            (Some(a), Some(r), Some(from), Some(every)) => {
                drum_mean(&frames, a as usize, r, from, every)
            }
            _ => Err(usage.into()),
        },
        _ => Err(usage.into()),
    };
    match res {
        Ok(s) => {
            println!(
                "{{\"value\": {}, \"std\": {}, \"n\": {}, \"frames\": {}}}",
                s.mean,
                s.std,
                s.n,
                frames.len()
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::from(1)
        }
    }
}
