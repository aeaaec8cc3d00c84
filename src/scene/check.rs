//! `demdeck check`: the resolved scene and plan as text, plus the checks that need a trial
//! insertion (does the region hold the requested particles?).

use super::build::{BYTES_PER_PARTICLE, MAX_STEP_FRACTION, contact_durations};
use super::plan::Plan;
use super::{Amount, MeasureKind, Region, Scene, Side, Stage, WallShape};
use crate::deck::diagnostic::{Diagnostic, Diagnostics};
use crate::deck::source::SourceMap;
use crate::math::{Real, Vec3};
use std::fmt::Write as _;

/// Everything `demdeck check` verifies: the deck itself, trial insertions, and that the
/// dumps can be written under `out_dir`. On success: the scene, particles per insertion,
/// and the warnings.
pub fn diagnose(
    path: &std::path::Path,
    sets: &[String],
    out_dir: &std::path::Path,
) -> (
    SourceMap,
    Result<(super::build::Built, Vec<usize>), Diagnostics>,
) {
    let (sources, built) = super::load(path, sets);
    let mut built = match built {
        Ok(b) => b,
        Err(d) => return (sources, Err(d)),
    };
    let (counts, mut diags) = trial_inserts(&built.scene);
    diags.extend(crate::run::probe_outputs(&built.scene, out_dir));
    if diags.has_errors() {
        return (sources, Err(diags));
    }
    built.warnings.extend(diags);
    (sources, Ok((built, counts)))
}

/// Perform the insertions that happen before the first run (their result is fully
/// determined by the deck), reporting any that cannot place what was asked.
/// Returns the number of particles per insertion (estimated for later ones).
pub fn trial_inserts(scene: &Scene) -> (Vec<usize>, Diagnostics) {
    let mut diags = Diagnostics::default();
    let (mut x, mut r): (Vec<Vec3>, Vec<Real>) = (Vec::new(), Vec::new());
    let mut counts = vec![0; scene.inserts.len()];
    let mut before_run = true;
    for st in &scene.stages {
        match st {
            Stage::Insert(i) if before_run => {
                match crate::engine::insert::place_oriented(scene, *i, &x, &r) {
                    (p, requested) if p.len() == requested => {
                        counts[*i] = p.len();
                        for (t, pos, q) in p {
                            for (y, ry) in crate::engine::insert::spheres_of(scene, t, pos, &q) {
                                x.push(y);
                                r.push(ry);
                            }
                        }
                    }
                    (p, requested) => {
                        let s = crate::engine::InsertShort {
                            placed: p.len(),
                            requested,
                        };
                        let ins = &scene.inserts[*i];
                        counts[*i] = s.placed;
                        diags.push(
                        Diagnostic::error(format!(
                            "insert `{}` cannot place {} particles without overlap: its region holds {} (found by trial placement with the deck seed)",
                            ins.name, s.requested, s.placed
                        ))
                        .at(ins.span, format!("only {} of {} fit", s.placed, s.requested))
                        .help("enlarge the region (random packing fills about 30 % of its volume) or ask for fewer particles"),
                    );
                    }
                }
            }
            Stage::Insert(i) => counts[*i] = estimate(scene, *i),
            _ => before_run = false,
        }
    }
    (counts, diags)
}

fn estimate(scene: &Scene, i: usize) -> usize {
    let ins = &scene.inserts[i];
    match ins.amount {
        Amount::Count(n) => n,
        Amount::Mass(m) => ins
            .mix
            .iter()
            .map(|(t, f)| (f * m / scene.templates[*t as usize].mass).round() as usize)
            .sum(),
    }
}

/// The constants of one contact type and the time step as a fraction of its duration.
fn pair_line(o: &mut String, what: &str, p: &super::PairParams, dt: Real) {
    let _ = writeln!(
        o,
        "  {what:<22} kn {:.3e} N/m, kt {:.3e} N/m, gamma_n {:.3e} kg/s, mu {}, muroll {:.3e} m, m_eff {:.3e} kg, t_n {:.4e} s, dt/t_n {:.4}",
        p.kn,
        p.kt,
        p.gamma_n,
        p.mu,
        p.muroll,
        p.meff,
        p.tn,
        dt / p.tn
    );
}

/// Rayleigh time t_R = pi R sqrt(rho/G) / (0.1631 nu + 0.8766) of a template's material.
fn rayleigh_time(scene: &Scene, t: &super::Template) -> Real {
    let m = &scene.materials[t.material as usize];
    std::f64::consts::PI * t.radius * (m.density / m.shear_modulus()).sqrt()
        / (0.1631 * m.poisson + 0.8766)
}

fn mm(x: Real) -> String {
    format!("{:.4} mm", x * 1e3)
}

fn v3(v: &Vec3) -> String {
    format!("({:.4}, {:.4}, {:.4})", v.x, v.y, v.z)
}

/// The human-readable report of a scene and its plan.
pub fn report(scene: &Scene, plan: &Plan, counts: &[usize]) -> String {
    let mut o = String::new();
    let mats: Vec<_> = scene.materials.keys().collect();
    let _ = writeln!(o, "deck     {}", scene.deck_path);
    let _ = writeln!(o, "title    {}", scene.title);
    let _ = writeln!(o, "seed     {}", scene.seed);
    let _ = writeln!(
        o,
        "domain   {} .. {} m",
        v3(&scene.domain.lo),
        v3(&scene.domain.hi)
    );
    let _ = writeln!(o, "gravity  {} m/s2", v3(&scene.gravity));
    if !scene.variables.is_empty() {
        let vars: Vec<String> = scene
            .variables
            .iter()
            .map(|(k, v)| format!("{k} = {v}"))
            .collect();
        let _ = writeln!(o, "variables {}", vars.join(", "));
    }
    let _ = writeln!(o, "\nmaterials");
    for m in scene.materials.values() {
        let _ = writeln!(
            o,
            "  {:<10} density {} kg/m3, E {:.3e} Pa, nu {}",
            m.name, m.density, m.youngs, m.poisson
        );
    }
    let _ = writeln!(o, "\ntemplates");
    for t in scene.templates.values() {
        let Some(c) = &t.clump else {
            let _ = writeln!(
                o,
                "  {:<10} sphere d {}, mass {:.4e} kg, material {}",
                t.name,
                mm(2.0 * t.radius),
                t.mass,
                mats[t.material as usize]
            );
            continue;
        };
        let p = &c.props;
        let [a, b, cc] = p.axis_lengths;
        let _ = writeln!(
            o,
            "  {:<10} clump of {} spheres (scale {:.4}), mass {:.4e} kg (bound {:.1e} rel), d_eq {}, axes {} / {} / {} (minor/intermediate/major), aspect ratio {:.3}, sphericity {:.3}, material {}",
            t.name,
            c.members.len(),
            c.scale,
            t.mass,
            p.volume_err_bound / p.volume,
            mm(p.d_eq),
            mm(a),
            mm(b),
            mm(cc),
            p.aspect_ratio,
            p.sphericity,
            mats[t.material as usize]
        );
        let _ = writeln!(
            o,
            "             principal moments {:.4e} / {:.4e} / {:.4e} kg m2 (bound {:.1e} rel), bounding radius {}",
            c.moments[0],
            c.moments[1],
            c.moments[2],
            p.inertia_rel_err_bound,
            mm(t.radius)
        );
    }
    let _ = writeln!(o, "\nwalls");
    for w in scene.walls.values() {
        let shape = match &w.shape {
            WallShape::Plane { point, normal } => {
                format!("plane through {} normal {}", v3(point), v3(normal))
            }
            WallShape::Cylinder {
                axis,
                center,
                radius,
                lo,
                hi,
                side,
            } => format!(
                "cylinder along {} centre {} radius {} from {} to {}, particles {}",
                ["x", "y", "z"][*axis],
                v3(center),
                mm(*radius),
                mm(*lo),
                mm(*hi),
                if *side == Side::Inside {
                    "inside"
                } else {
                    "outside"
                }
            ),
            WallShape::Box(b) => format!("box {} .. {}", v3(&b.lo), v3(&b.hi)),
            WallShape::Mesh { mesh, file } => {
                let r = super::stl::check(mesh);
                let bbox = r.bbox.map_or("empty".into(), |b| {
                    format!("{} .. {}", v3(&b.lo), v3(&b.hi))
                });
                let closed = if r.is_closed() { "closed" } else { "open" };
                format!(
                    "mesh {file}: {} triangles, {closed}, bounds {bbox}",
                    r.triangles
                )
            }
        };
        let _ = writeln!(
            o,
            "  {:<10} {shape}, material {}",
            w.name, mats[w.material as usize]
        );
    }
    let _ = writeln!(
        o,
        "\ncontact types (per template pair and template-wall pair)"
    );
    let names: Vec<_> = scene.templates.keys().collect();
    let walls: Vec<_> = scene.walls.keys().collect();
    for i in 0..plan.n_types {
        for j in i..plan.n_types {
            if let Some(p) = plan.pair(i as u16, j as u16) {
                pair_line(
                    &mut o,
                    &format!("{} / {}", names[i], names[j]),
                    p,
                    scene.timestep,
                );
            }
        }
        for (w, wn) in walls.iter().enumerate() {
            if let Some(p) = plan.wall(i as u16, w) {
                pair_line(
                    &mut o,
                    &format!("{} / wall {}", names[i], wn),
                    p,
                    scene.timestep,
                );
            }
        }
    }
    let _ = writeln!(o, "\ninsertions");
    for (k, ins) in scene.inserts.iter().enumerate() {
        let region = match &ins.region {
            Region::Box(b) => format!("box {} .. {}", v3(&b.lo), v3(&b.hi)),
            Region::Cylinder {
                axis,
                radius,
                lo,
                hi,
                ..
            } => {
                format!(
                    "cylinder along {} radius {} from {} to {}",
                    ["x", "y", "z"][*axis],
                    mm(*radius),
                    mm(*lo),
                    mm(*hi)
                )
            }
            Region::Point(p) => format!("exactly at {}", v3(p)),
        };
        let mix: Vec<String> = ins
            .mix
            .iter()
            .map(|(t, f)| format!("{} {:.3}", names[*t as usize], f))
            .collect();
        let _ = writeln!(
            o,
            "  {:<10} {} particles in {region}, mass fractions {}",
            ins.name,
            counts[k],
            mix.join(", ")
        );
    }
    let n: usize = counts.iter().sum();
    let durations = contact_durations(scene);
    let _ = writeln!(o, "\ntime step");
    let _ = writeln!(o, "  dt = {:.4e} s", scene.timestep);
    if let Some(short) = durations.first() {
        let _ = writeln!(
            o,
            "  dt / t_n = {:.4} (shortest contact: t_n = {:.4e} s, {}); largest accepted: t_n/{:.0}",
            scene.timestep / short.tn,
            short.tn,
            short.what,
            1.0 / MAX_STEP_FRACTION
        );
        let _ = writeln!(
            o,
            "  about {:.0} steps per contact",
            short.tn / scene.timestep
        );
    }
    for t in scene.templates.values() {
        let tr = rayleigh_time(scene, t);
        let _ = writeln!(
            o,
            "  Rayleigh time of {}: t_R = {tr:.4e} s, dt/t_R = {:.4} (Hertzian codes ask for 0.1-0.3; with k_n = const the limit is t_n)",
            t.name,
            scene.timestep / tr
        );
    }
    let _ = writeln!(o, "  skin = {}", mm(scene.skin));
    let _ = writeln!(o, "\nstages");
    for st in &scene.stages {
        let line = match st {
            Stage::Insert(i) => format!("insert {}", scene.inserts[*i].name),
            Stage::RemoveWall(w) => format!("remove wall {}", scene.walls[*w].name),
            Stage::Gravity(g) => format!("gravity {} m/s2 from here on", v3(g)),
            Stage::Run { duration, .. } => {
                format!("run {duration} s ({:.0} steps)", duration / scene.timestep)
            }
            Stage::RunUntilRest {
                kinetic, hold, max, ..
            } => format!(
                "run until rest: kinetic energy below {} for {hold} s, at most {max} s ({:.0} steps)",
                kinetic.map_or("the default (mean speed 1 mm/s)".to_string(), |k| format!(
                    "{k:.3e} J"
                )),
                max / scene.timestep
            ),
        };
        let _ = writeln!(o, "  {line}");
    }
    let _ = writeln!(o, "\noutputs");
    for d in &scene.dumps {
        let f: Vec<&str> = d.fields.iter().map(|f| f.name()).collect();
        let _ = writeln!(
            o,
            "  dump {} -> {} every {} s: {}",
            d.name,
            d.file,
            d.every,
            f.join(" ")
        );
    }
    if let Some(r) = &scene.restart {
        let _ = writeln!(
            o,
            "  checkpoint -> {} every {} s (and on Ctrl-C); continue with --restart",
            r.file, r.every
        );
    }
    let _ = writeln!(
        o,
        "  measures: kinetic_energy, max_overlap_ratio, contacts (built in, every 1 ms)"
    );
    for m in &scene.measures {
        let when = match m.every {
            Some(e) => format!("every {e} s from {} s", m.from),
            None => "once, at the end".to_string(),
        };
        let wall = |w: &usize| &scene.walls[*w].name;
        let what = match &m.kind {
            MeasureKind::Kinetic => "kinetic energy".to_string(),
            MeasureKind::MaxOverlap => "max overlap / diameter".to_string(),
            MeasureKind::Contacts => "contact count".to_string(),
            MeasureKind::Rebound => "rebound ratio of particle 0 (watched every step)".to_string(),
            MeasureKind::Repose {
                center,
                sectors,
                fit,
            } => format!(
                "static angle of repose around {} m, {sectors} sectors, fit {:.2}..{:.2} of the pile radius",
                v3(center),
                fit.0,
                fit.1
            ),
            MeasureKind::Drum { wall: w, margin } => {
                format!(
                    "dynamic angle of repose in wall {}, wall margin {}",
                    wall(w),
                    mm(*margin)
                )
            }
            MeasureKind::Bed { plate, count } => {
                format!(
                    "bed Top/Bottom above wall {}, {count} particles averaged",
                    wall(plate)
                )
            }
            MeasureKind::Retained { screen } => {
                format!("mass fraction above wall {}", wall(screen))
            }
        };
        let _ = writeln!(o, "  measure {}: {what}, {when}", m.name);
    }
    let _ = writeln!(o, "\nplan");
    let mut spheres = n;
    if plan.clumps {
        let members: usize = (0..scene.inserts.len())
            .map(|i| {
                let per = crate::engine::insert::counts(scene, i);
                let expected: usize = per.iter().sum();
                let m: usize = (scene.inserts[i].mix.iter().zip(&per))
                    .map(|(&(t, _), c)| {
                        c * scene.templates[t as usize]
                            .clump
                            .as_ref()
                            .map_or(1, |c| c.members.len())
                    })
                    .sum();
                // Scaled to what was (or is expected to be) placed.
                m * counts[i] / expected.max(1)
            })
            .sum();
        spheres = members;
        let _ = writeln!(o, "  particles: {n} bodies, {members} member spheres");
    } else {
        let _ = writeln!(o, "  particles: {n} spheres");
    }
    for note in &plan.notes {
        let _ = writeln!(o, "  {note}");
    }
    let _ = writeln!(o, "  force pass: {}", force_pass(spheres, plan.clumps));
    let _ = writeln!(
        o,
        "  neighbour build: {}",
        neighbour_build(spheres, plan, scene)
    );
    let _ = writeln!(o, "  pair law: {}", crate::engine::lanes::kernel());
    let _ = writeln!(
        o,
        "  memory estimate: {:.1} MiB (about {} bytes per sphere)",
        (spheres * BYTES_PER_PARTICLE) as f64 / (1024.0 * 1024.0),
        BYTES_PER_PARTICLE
    );
    o
}

/// The candidate test of the neighbour build (see `engine/neighbor.rs`), in words.
fn neighbour_build(spheres: usize, plan: &Plan, scene: &Scene) -> String {
    use crate::engine::REORDER_FROM;
    let (rmin, rmax, skin) = (scene.min_radius(), scene.max_radius(), scene.skin);
    // The engine decides from the particles present at each build; the note, from every
    // template.
    let cells = if let Some(cell) = crate::engine::neighbor::fine_cells(rmin, rmax, skin) {
        format!(
            "cells of the smallest reach r_min + r_max + skin = {:.3} mm (a wide mixture), and \
             of them the later ones within a particle's own reach",
            1e3 * cell
        )
    } else {
        format!(
            "cells of 2 r_max + skin = {:.3} mm, and the later of its 27 cells",
            1e3 * (2.0 * rmax + skin)
        )
    };
    let sorted = format!(
        "the particles visited in cell order, each its own cell's later particles; {cells}; \
         the pairs sorted into rows after"
    );
    if plan.clumps {
        format!("{sorted} (a body's members are not in cell order)")
    } else if spheres < REORDER_FROM {
        format!("{sorted} (below {REORDER_FROM} particles, kept in insertion order)")
    } else {
        let test = if plan.every_pair_has_law() {
            "four candidates at a time"
        } else {
            "each candidate's law looked up (some template pairs have none)"
        };
        format!(
            "cell order: a particle's own cell from itself on; {cells}; as ranges of indices; \
             {test}"
        )
    }
}

/// The force pass `spheres` particles get (see `engine/forces.rs`), in words.
fn force_pass(spheres: usize, clumps: bool) -> String {
    use crate::engine::neighbor::{CROSS_SHARE, ZONED_FROM, zone_count};
    let finish = if clumps {
        "walls and gravity, then the bodies sum their members and kick"
    } else {
        "walls, gravity, second half kick"
    };
    if spheres < ZONED_FROM {
        format!(
            "sequential, each particle finished ({finish}) once its pair row is applied \
             (below {ZONED_FROM} particles)"
        )
    } else {
        let order = if clumps {
            "bodies kept in grid-cell order of their centres, each body's members together \
             (re-sorted at each neighbour build)"
        } else {
            "particles kept in grid-cell order (re-sorted at each neighbour build)"
        };
        let zones = match zone_count(spheres) {
            2 => "2 zones".to_string(),
            z => format!(
                "{z} zones (2 while over {:.0} % of the pair slots would cross {z})",
                100.0 * CROSS_SHARE
            ),
        };
        // Clump scenes drift their bodies in the bodies' own pass.
        let ahead = if clumps {
            ""
        } else {
            "; in parallel, where no output is due after a step, the finishing chunks also \
             make the next step's first half kick and drift while they are in cache"
        };
        format!(
            "zoned: {order}; {zones} run in parallel with --threads > 1, else one \
             sequential pass, the same numbers either way ({finish}){ahead}"
        )
    }
}
