//! Stress suite, long runs: the cases of `tests/stress.rs` with finer sweeps and longer runs
//! (the settled bed over 1e6 steps), as a Markdown table on stdout and in
//! `target/stress.md` (benches/README.md, "Stress suite"). About 2 minutes on one core:
//! `nice -n 15 cargo bench --bench stress`.

#![allow(clippy::result_large_err)] // Diagnostic is the project's error type (src/lib.rs)

#[path = "../tests/common/stress.rs"]
mod cases;
#[path = "../tests/common/mod.rs"]
mod common;
use cases::*;
use common::*;
use demdeck::math::Real;
use std::time::Instant;

struct Table(Vec<[String; 5]>);

impl Table {
    fn row(&mut self, case: &str, measured: String, predicted: String, tol: &str, pass: bool) {
        let pass = if pass { "pass" } else { "FAIL" };
        println!("{case}: {measured} | {predicted} | {tol} | {pass}");
        self.0
            .push([case.into(), measured, predicted, tol.into(), pass.into()]);
    }
}

fn main() {
    // Small scenes never split across threads anyway; one thread keeps the machine shared.
    rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build_global()
        .unwrap();
    let started = Instant::now();
    let mut t = Table(Vec::new());
    for en in [1.0, 0.8, 0.3] {
        let l = resting_limit(en, 1_000_000, 0.0005);
        let mut chatter: Vec<Real> = (l.runs.iter())
            .filter(|r| matches!(r.1, Outcome::Moving(_)))
            .map(|r| r.0)
            .collect();
        chatter.sort_by(Real::total_cmp);
        let chatter: Vec<String> = chatter.iter().map(|f| format!("{f:.4}")).collect();
        t.row(
            &format!("dt limit, sphere resting on a floor, e_n {en} (1e6 steps per run)"),
            format!(
                "{:.4} t_n; above it: guard stop{}",
                l.found,
                if chatter.is_empty() {
                    String::new()
                } else {
                    format!(", chatter without stop at {}", chatter.join(", "))
                }
            ),
            format!("{:.4} t_n (velocity Verlet)", l.predicted),
            "1 %; chatter within 5 % above",
            l.check().is_ok(),
        );
    }
    let fractions: Vec<Real> = (1..=20).map(|k| 0.05 * k as Real).collect();
    let s = bed_sweep(200, &fractions, 50_000);
    let first_stop = s.runs.iter().find(|r| matches!(r.1, Outcome::Stopped(_)));
    let heated: Vec<String> = (s.runs.iter())
        .filter(|r| matches!(r.1, Outcome::Moving(_)))
        .map(|r| format!("{:.2}", r.0))
        .collect();
    t.row(
        "dt sweep, 200 frictionless spheres settled in a box, undamped (5e4 steps per run)",
        format!(
            "at rest up to {:.2} t_n; heats without stop at {}; guard stops from {:.2} t_n",
            s.rest_up_to().unwrap_or(0.0),
            heated.join(", "),
            first_stop.map_or(Real::NAN, |r| r.0)
        ),
        format!(
            "rest <= {:.3} t_n (network), stop above {:.3} t_n (one contact)",
            s.network, s.pair
        ),
        "rest at 0.1 t_n (the deck cap)",
        s.check().is_ok(),
    );
    let en = 0.8;
    for (kn, v0) in [(1e7, 1.0), (1e7, 10.0), (1e3, 1.0), (1e5, 10.0)] {
        let i = impact(en, kn, R5, v0, 1.0 / 50.0).unwrap();
        let peak = peak_overlap(v0, pom5_mass(), kn, en);
        t.row(
            &format!("impact on steel, k_n {kn:.0e} N/m, {v0} m/s, dt t_n/50"),
            format!(
                "e {:.4}, peak overlap {:.4e} m ({:.2} % of d)",
                i.ratio,
                i.max_overlap,
                50.0 * i.max_overlap / R5
            ),
            format!("e {en}, {peak:.4e} m"),
            "1 %",
            rel(i.ratio, en) < TOL_IMPACT && rel(i.max_overlap, peak) < TOL_IMPACT,
        );
    }
    let soft = impact(en, 1e3, R5, 2.0, 1.0 / 50.0);
    t.row(
        "impact, k_n 1e3 N/m, 2 m/s",
        match &soft {
            Ok(i) => format!("no stop, overlap {:.2} % of d", 50.0 * i.max_overlap / R5),
            Err(d) => format!("guard stop: {}", d.help.clone().unwrap_or_default()),
        },
        format!(
            "overlap {:.1} % of d > 10 %",
            50.0 * peak_overlap(2.0, pom5_mass(), 1e3, en) / R5
        ),
        "stop, stiffness named",
        soft.as_ref()
            .err()
            .and_then(|d| d.help.as_ref())
            .is_some_and(|h| h.contains("stiffness too low")),
    );
    let l = lid(200, 0.05, 20_000).unwrap();
    t.row(
        "200 POM spheres under 9 lid spheres of 50 g, periodic x y",
        format!(
            "floor force {:.5} N ({:+.4} %), max overlap {:.4} % of d",
            l.floor_force,
            100.0 * (l.floor_force / l.weight - 1.0),
            100.0 * l.max_overlap
        ),
        format!(
            "weight {:.5} N (lid {:.3} N); one lid sphere on one contact {:.4} % of d",
            l.weight,
            l.lid_weight,
            100.0 * l.single_contact
        ),
        "0.5 %; overlap < 0.5 % of d",
        rel(l.floor_force, l.weight) < TOL_FORCE && l.max_overlap < STUDY_OVERLAP,
    );
    let c = creep(200, 1_000_000).unwrap();
    t.row(
        "settled bed, 200 POM spheres, study contact laws, 1e6 steps at t_n/20",
        format!(
            "KE {:.2e} -> max {:.2e} -> {:.2e} J; height drift mean {:.1e} m, top {:.1e} m; \
             max overlap {:.4e} -> {:.4e}",
            c.ke.0, c.ke.1, c.ke.2, c.mean_drift, c.top_drift, c.overlap.0, c.overlap.2
        ),
        format!("KE < {:.2e} J (1 mm/s), no drift", c.rest),
        "drift < 1e-7 m",
        c.ke.1 < c.rest
            && c.mean_drift.abs() < TOL_CREEP
            && c.top_drift.abs() < TOL_CREEP
            && c.overlap.1 < 1.5 * c.overlap.0,
    );
    let m = mixed(0.02).unwrap();
    t.row(
        "study mixture 5/7/10 mm, 20 g each, poured into an acrylic box",
        format!(
            "{:?} spheres at rest at {:.3} s; overlap {:.3} % of d at the pour, {:.4} % at rest",
            m.counts,
            m.time,
            100.0 * m.peak_overlap,
            100.0 * m.final_overlap
        ),
        "at rest, overlap < 0.5 % (study)".into(),
        "0.5 % of d",
        m.settled && m.final_overlap < STUDY_OVERLAP,
    );
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|c| {
            let line = c.lines().find(|l| l.starts_with("model name"))?;
            Some(line.split(':').nth(1)?.trim().to_string())
        })
        .unwrap_or_default();
    let mut md = format!(
        "`nice -n 15 cargo bench --bench stress`, {cpu}, one thread, {:.0} s\n\n\
         | case | measured | predicted | tolerance | result |\n|---|---|---|---|---|\n",
        started.elapsed().as_secs_f64()
    );
    for r in &t.0 {
        md += &format!("| {} |\n", r.join(" | "));
    }
    println!("\n{md}");
    let out = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("target/stress.md");
    std::fs::write(&out, md).expect("write target/stress.md");
    if t.0.iter().any(|r| r[4] == "FAIL") {
        std::process::exit(1);
    }
}
