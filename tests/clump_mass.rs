//! Clump mass properties through the deck: closed forms for touching and overlapping
//! spheres, the reported error bounds, sizes (`diameter`, `minor`), file errors located.

#[path = "common/clumps.rs"]
mod clumps;
#[path = "common/scratch.rs"]
mod scratch;

use clumps::{GRAVEL10, errors_of, materials, scene_of};
use std::f64::consts::PI;

const RHO: f64 = 2760.0;

fn header() -> String {
    format!(
        "domain -0.1 0.1 -0.1 0.1 -0.1 0.1\n{}",
        materials(0.8, 0.5, 0.4, 0.5)
    )
}

#[test]
fn two_touching_equal_spheres_are_exact() {
    // r = 1 mm, centres 2 mm apart along x: volume 2 (4/3 pi r^3); about the axis
    // I = 2 (2/5 m r^2), across it 2 (2/5 m r^2 + m r^2).
    let deck = format!(
        "{}template d clump spheres 0 0 0 1 mm  2 mm 0 0 1 mm material gravel\n",
        header()
    );
    let (scene, plan) = scene_of("touching", &deck, &[]);
    let t = &scene.templates["d"];
    let c = t.clump.as_ref().unwrap();
    let r: f64 = 1e-3;
    let m1 = RHO * 4.0 / 3.0 * PI * r.powi(3);
    let (ia, ic) = (
        2.0 * 0.4 * m1 * r * r,
        2.0 * (0.4 * m1 * r * r + m1 * r * r),
    );
    println!(
        "mass {:.6e} kg (expected {:.6e}), moments {:?} (expected {ia:.6e}, {ic:.6e}, {ic:.6e}), bounds {:.1e} / {:.1e}",
        t.mass,
        2.0 * m1,
        c.moments,
        c.props.volume_err_bound,
        c.props.inertia_rel_err_bound
    );
    assert!((t.mass - 2.0 * m1).abs() < 1e-12 * m1);
    assert!((c.moments[0] - ia).abs() < 1e-9 * ia);
    assert!((c.moments[1] - ic).abs() < 1e-9 * ic && (c.moments[2] - ic).abs() < 1e-9 * ic);
    assert_eq!(
        c.props.volume_err_bound, 0.0,
        "disjoint spheres: closed form"
    );
    // The pair constants use the body mass: m_eff = M/2 for two equal clumps.
    let p = plan.pair(0, 0).unwrap();
    assert!((p.meff - t.mass / 2.0).abs() < 1e-15);
    assert!(plan.clumps);
    // Members in the principal frame about the centre of mass, x along the axis.
    let xs: Vec<f64> = c.members.iter().map(|m| m.pos.x.abs()).collect();
    assert!(xs.iter().all(|x| (x - 1e-3).abs() < 1e-12), "{xs:?}");
}

#[test]
fn overlapping_spheres_match_the_lens_volume_within_the_reported_bound() {
    // r = 1 mm, centres d = 1 mm apart: V = 2 (4/3 pi r^3) - pi (4r + d)(2r - d)^2 / 12.
    let deck = format!(
        "{}template o clump spheres 0 0 0 1 mm  0.6 mm 0.8 mm 0 1 mm material gravel\n",
        header()
    );
    let (scene, _) = scene_of("lens", &deck, &[]);
    let t = &scene.templates["o"];
    let p = &t.clump.as_ref().unwrap().props;
    let (r, d): (f64, f64) = (1e-3, 1e-3);
    let v = 2.0 * 4.0 / 3.0 * PI * r.powi(3) - PI * (4.0 * r + d) * (2.0 * r - d).powi(2) / 12.0;
    let err = (p.volume - v).abs();
    println!(
        "volume {:.8e} m3, lens formula {v:.8e} m3, error {:.2e} rel, reported bound {:.2e} rel; mass {:.6e} kg (expected {:.6e})",
        p.volume,
        err / v,
        p.volume_err_bound / v,
        t.mass,
        RHO * v
    );
    assert!(
        err <= p.volume_err_bound,
        "error exceeds the reported bound"
    );
    assert!(
        p.volume_err_bound / v <= 1e-4,
        "bound above the 1e-4 tolerance"
    );
    assert!(
        p.volume_err_bound > 0.0,
        "overlap needs the slab integration"
    );
    assert!((t.mass - RHO * p.volume).abs() < 1e-12 * t.mass);
    // Axisymmetric about the centre line: the two larger moments agree within the bound.
    let m = t.clump.as_ref().unwrap().moments;
    assert!((m[2] - m[1]).abs() <= 2.0 * p.inertia_rel_err_bound * m[0]);
}

#[test]
fn sizes_scale_to_equivalent_and_minor_diameter() {
    let deck = format!(
        "{}template a clump file g.txt diameter 5 mm material gravel\n\
         template b clump file g.txt minor 4 mm material gravel\n\
         template c clump file g.txt material gravel\n",
        header()
    );
    let (scene, _) = scene_of("sizes", &deck, &[("g.txt", GRAVEL10)]);
    let (a, b, c) = (
        scene.templates["a"].clump.clone().unwrap(),
        scene.templates["b"].clump.clone().unwrap(),
        scene.templates["c"].clump.clone().unwrap(),
    );
    println!(
        "d_eq {:.5} mm (expected 5), minor axis {:.5} mm (expected 4); shipped file: d_eq {:.4} mm (4.400), aspect {:.3} (1.490), sphericity {:.3} (0.750)",
        a.props.d_eq * 1e3,
        b.props.axis_lengths[0] * 1e3,
        c.props.d_eq * 1e3,
        c.props.aspect_ratio,
        c.props.sphericity
    );
    assert!((a.props.d_eq - 5e-3).abs() < 5e-3 * 1e-4);
    assert!((b.props.axis_lengths[0] - 4e-3).abs() < 4e-3 * 1e-4);
    assert!((c.props.d_eq - 4.4e-3).abs() < 1e-6);
    assert!((c.props.aspect_ratio - 1.49).abs() < 1e-3);
    // Scaling by s scales mass by s^3.
    let s = a.scale;
    let (ma, mc) = (scene.templates["a"].mass, scene.templates["c"].mass);
    assert!((ma / mc - s.powi(3)).abs() < 2e-4 * s.powi(3));
    // Member mass shares sum to the body mass.
    let sum: f64 = a.member_mass.iter().sum();
    assert!((sum - ma).abs() < 1e-12 * ma);
}

#[test]
fn template_file_errors_point_at_the_path_with_the_files_position() {
    let deck = format!(
        "{}template g clump file bad.txt material gravel\n",
        header()
    );
    let text = errors_of(
        "badfile",
        &deck,
        &[("bad.txt", "# units mm\n0 0 0 1\n0 0 x 1\n")],
    );
    println!("{text}");
    assert!(text.contains("bad.txt:3:"), "file line:col in the message");
    assert!(text.contains("badfile.deck:"), "located in the deck");
    let text = errors_of(
        "twosizes",
        &format!(
            "{}template g clump file g.txt scale 2 minor 4 mm material gravel\n",
            header()
        ),
        &[("g.txt", GRAVEL10)],
    );
    assert!(text.contains("both set the clump's size"), "{text}");
}
