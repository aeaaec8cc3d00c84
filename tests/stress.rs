//! Stress suite, short versions (the long ones: `cargo bench --bench stress`): time steps up
//! to and past the stability limit, very stiff and very soft contacts, 10 m/s impacts, a bed
//! under a heavy lid, a long run of a settled bed, and the study's 5/7/10 mm mixture.

#[path = "common/stress.rs"]
mod cases;
mod common;
use cases::*;
use common::*;

#[test]
fn resting_sphere_is_stable_up_to_the_velocity_verlet_limit_and_stopped_beyond() {
    for en in [1.0, 0.8, 0.3] {
        let l = resting_limit(en, 200_000, 0.002);
        println!(
            "e_n {en}: largest stable dt {:.4} t_n, predicted {:.4} t_n ({:+.2} %)",
            l.found,
            l.predicted,
            100.0 * (l.found / l.predicted - 1.0)
        );
        for (f, o) in &l.runs {
            println!("  dt = {f:.4} t_n: {o}");
        }
        l.check().unwrap_or_else(|e| panic!("e_n {en}: {e}"));
    }
}

#[test]
fn bed_rests_below_its_network_limit_and_the_guard_stops_it_above_the_pair_limit() {
    let s = bed_sweep(
        200,
        &[
            0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.35, 0.4, 0.5, 0.6, 0.7, 0.8, 1.0,
        ],
        10_000,
    );
    println!(
        "{} spheres; linear limit of the contact network {:.4} t_n, of one pair {:.4} t_n",
        s.n, s.network, s.pair
    );
    for (f, o) in &s.runs {
        println!("  dt = {f:.2} t_n: {o}");
    }
    println!("at rest up to {:?} t_n", s.rest_up_to());
    s.check().unwrap();
}

#[test]
fn stiff_soft_and_10_m_s_impacts_keep_restitution_and_peak_overlap() {
    let en = 0.8;
    let m = pom5_mass();
    for (kn, v0) in [(1e7, 1.0), (1e7, 10.0), (1e3, 1.0), (1e5, 10.0)] {
        let i = impact(en, kn, R5, v0, 1.0 / 50.0).unwrap();
        let peak = peak_overlap(v0, m, kn, en);
        println!(
            "k_n {kn:.0e} N/m, {v0} m/s: rebound {:.5} (e_n {en}), peak overlap {:.4e} m \
             (closed form {peak:.4e} m, {:.2} % of d), duration {:.4e} s (t_n {:.4e} s)",
            i.ratio,
            i.max_overlap,
            100.0 * peak / (2.0 * R5),
            i.duration,
            i.tn
        );
        // dt = t_n/50: the restitution is 0.4 % high at this sampling (validation/README);
        // the peak overlap, sampled per step, is off by O((pi/50)^2) = 0.4 %.
        assert!(rel(i.ratio, en) < TOL_IMPACT, "rebound {}", i.ratio);
        assert!(
            rel(i.max_overlap, peak) < TOL_IMPACT,
            "peak overlap {} m",
            i.max_overlap
        );
        assert!(rel(i.duration, i.tn) < 2e-2, "duration {} s", i.duration);
    }
}

#[test]
fn soft_contact_stops_with_a_stiffness_diagnostic_when_the_overlap_passes_10_percent() {
    // k_n 1e3 N/m at 2 m/s: closed-form peak overlap 11 % of the diameter.
    let m = pom5_mass();
    println!(
        "predicted peak {:.1} % of d",
        100.0 * peak_overlap(2.0, m, 1e3, 0.8) / (2.0 * R5)
    );
    let Err(d) = impact(0.8, 1e3, R5, 2.0, 1.0 / 50.0) else {
        panic!("the guard must stop an 11 % overlap");
    };
    let text = format!("{} / {}", d.message, d.help.unwrap_or_default());
    println!("{text}");
    assert!(
        text.contains("overlap") && text.contains("wall floor"),
        "{text}"
    );
    assert!(
        text.contains("stiffness too low") && !text.contains("time step"),
        "{text}"
    );
}

#[test]
fn soft_contact_overlap_above_one_percent_warns_without_stopping() {
    // The drop deck with k_n 1e3 N/m: peak overlap 5.5 % of the diameter at 0.99 m/s.
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let dir = scratch::scratch("stress-soft");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_demdeck"))
        .args([
            "run",
            "decks/drop.deck",
            "--set",
            "kn=1e3 N/m",
            "--quiet",
            "--out",
        ])
        .arg(&dir)
        .current_dir(root)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    println!("{err}");
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(err.contains("during the run, above 1 %"), "{err}");
}

#[test]
fn floor_carries_the_weight_of_a_bed_under_a_heavy_lid() {
    let l = lid(200, 0.05, 2000).unwrap();
    println!(
        "weight {:.5} N (lid {:.4} N), floor force {:.5} N over {} steps ({:+.3} %), max overlap {:.4} % of d \
         (one lid sphere on one contact: {:.4} %)",
        l.weight,
        l.lid_weight,
        l.floor_force,
        l.window,
        100.0 * (l.floor_force / l.weight - 1.0),
        100.0 * l.max_overlap,
        100.0 * l.single_contact
    );
    // At rest (KE below 1 mm/s per sphere) the floor's elastic force balances the weight;
    // 0.5 % leaves room for the residual vibration averaged over the window.
    assert!(rel(l.floor_force, l.weight) < TOL_FORCE);
    assert!(
        l.max_overlap < STUDY_OVERLAP,
        "overlap {} above the study's 0.5 %",
        l.max_overlap
    );
}

#[test]
fn settled_bed_neither_heats_nor_creeps_over_1e5_steps() {
    let c = creep(200, 100_000).unwrap();
    println!(
        "{} spheres, {} steps: KE {:.3e} -> max {:.3e} -> {:.3e} J (rest level {:.3e} J); mean \
         height drift {:.3e} m, top drift {:.3e} m; max overlap {:.4e} -> max {:.4e} -> {:.4e}",
        c.n,
        c.steps,
        c.ke.0,
        c.ke.1,
        c.ke.2,
        c.rest,
        c.mean_drift,
        c.top_drift,
        c.overlap.0,
        c.overlap.1,
        c.overlap.2
    );
    assert!(c.ke.1 < c.rest, "kinetic energy rose above the rest level");
    // 1e-7 m, below the largest contact overlap (about 3e-5 of d = 1.6e-7 m): compaction,
    // lift or a sphere working its way up would move the heights by more.
    assert!(c.mean_drift.abs() < TOL_CREEP && c.top_drift.abs() < TOL_CREEP);
    assert!(c.overlap.1 < 1.5 * c.overlap.0, "overlap crept");
}

#[test]
fn study_mixture_of_5_7_10_mm_settles_with_overlaps_under_half_a_percent() {
    let m = mixed(0.01).unwrap();
    println!(
        "{:?} spheres of 5/7/10 mm: settled {} at {:.3} s, KE {:.3e} J (rest {:.3e} J), peak \
         overlap {:.3} % during the pour, {:.4} % at rest",
        m.counts,
        m.settled,
        m.time,
        m.ke,
        m.rest,
        100.0 * m.peak_overlap,
        100.0 * m.final_overlap
    );
    assert!(m.settled, "the mixture did not come to rest in 2 s");
    assert!(
        m.final_overlap < STUDY_OVERLAP,
        "overlap {}",
        m.final_overlap
    );
}
