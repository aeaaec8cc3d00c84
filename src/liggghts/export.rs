//! Export a scene as a LIGGGHTS 3.8 input script (`in.liggghts`) and data file
//! (`particles.data`) that run the same simulation.
//!
//! demdeck performs the insertions itself (the same `engine::place` a run uses, in stage
//! order) and writes the particles with `read_data`, so both codes start from identical
//! particles; demdeck id `k` is LIGGGHTS id `k + 1`, template `t` is atom type `t + 1`, and
//! every wall material gets one more atom type. The contact law maps onto
//! `hooke/stiffness` + `tangential history` + `rolling_friction cdt` with per-type-pair
//! constants taken from the plan (k_n, k_t, gamma_n / m_eff with `absolute_damping off`,
//! mu, mu_roll / R_eff). What LIGGGHTS cannot express is listed in
//! [`ExportReport::warnings`] and as comments at the top of the script.

use super::mesh;
use crate::engine::{InsertShort, place};
use crate::math::{Real, Vec3};
use crate::scene::motion::MotionKind;
use crate::scene::plan::Plan;
use crate::scene::{DumpField, MaterialId, MeasureKind, PairParams, Scene, Stage, WallShape};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Name of the generated script inside the export folder.
pub const SCRIPT: &str = "in.liggghts";
/// Name of the generated data file inside the export folder.
pub const DATA: &str = "particles.data";

/// What [`export`] wrote and what it could not carry over.
#[derive(Clone, Debug)]
pub struct ExportReport {
    pub script: PathBuf,
    pub data: PathBuf,
    /// STL files for walls LIGGGHTS has no primitive for.
    pub meshes: Vec<PathBuf>,
    /// The LIGGGHTS dumps, by demdeck dump.
    pub dumps: Vec<ExportedDump>,
    /// Particles written to the data file.
    pub particles: usize,
    /// Total steps of all `run` commands.
    pub steps: u64,
    /// Things left out or changed, one sentence each.
    pub warnings: Vec<String>,
}

/// A demdeck dump and the LIGGGHTS `dump custom` that mirrors it.
#[derive(Clone, Debug)]
pub struct ExportedDump {
    pub name: String,
    /// File name inside the export folder.
    pub file: String,
    /// Steps between frames.
    pub every_steps: u64,
}

#[derive(thiserror::Error, Debug)]
pub enum ExportError {
    #[error("cannot write `{}`: {reason}", path.display())]
    Write { path: PathBuf, reason: String },
    #[error(
        "insert `{name}` placed only {placed} of {requested} particles; the run would fail the same way"
    )]
    Insert {
        name: String,
        placed: usize,
        requested: usize,
    },
}

/// Contact constants of one LIGGGHTS atom-type pair.
#[derive(Clone, Copy)]
struct TypePair {
    p: PairParams,
    /// R_eff of the rolling torque: R_i R_j / (R_i + R_j), R_i for a wall.
    reff: Real,
}

/// Atom types: templates first, then one per wall material.
struct Types {
    n_templates: usize,
    wall_materials: Vec<MaterialId>,
}

impl Types {
    fn new(scene: &Scene) -> Types {
        let mut wall_materials = Vec::new();
        for w in scene.walls.values() {
            if !wall_materials.contains(&w.material) {
                wall_materials.push(w.material);
            }
        }
        Types {
            n_templates: scene.templates.len(),
            wall_materials,
        }
    }
    fn count(&self) -> usize {
        self.n_templates + self.wall_materials.len()
    }
    /// LIGGGHTS atom type of a wall material.
    fn wall_type(&self, m: MaterialId) -> usize {
        let k = self.wall_materials.iter().position(|&x| x == m);
        self.n_templates + 1 + k.expect("every wall material has a type")
    }
}

/// Write `in.liggghts`, `particles.data` (and STL files for tilted planes) into `out`.
pub fn export(scene: &Scene, out: &Path) -> Result<ExportReport, ExportError> {
    let write_err = |path: &Path, e: std::io::Error| ExportError::Write {
        path: path.to_owned(),
        reason: e.to_string(),
    };
    std::fs::create_dir_all(out).map_err(|e| write_err(out, e))?;
    let plan = Plan::from_scene(scene);
    let types = Types::new(scene);
    let mut warnings = Vec::new();
    if scene.has_clumps() {
        warnings.push(
            "clump templates are exported as single spheres of their bounding radius (no \
             LIGGGHTS multisphere mapping yet); the LIGGGHTS run is not comparable"
                .to_string(),
        );
    }

    let particles = initial_particles(scene, &mut warnings)?;
    let data_path = out.join(DATA);
    std::fs::write(&data_path, data_file(scene, &types, &particles))
        .map_err(|e| write_err(&data_path, e))?;

    let table = type_pairs(scene, &plan, &types);
    let mut body = String::new();
    contact_section(scene, &plan, &types, &table, &mut body, &mut warnings);
    let walls = wall_section(scene, &plan, &types, out, &mut body, &mut warnings)
        .map_err(|(p, e)| write_err(&p, e))?;
    let (dumps, steps) = run_section(scene, &walls, &mut body, &mut warnings);

    let mut script = String::new();
    let _ = writeln!(script, "# LIGGGHTS 3.8 input written by `demdeck liggghts`");
    let _ = writeln!(script, "# deck: {}", scene.deck_path);
    let _ = writeln!(script, "# title: {}", scene.title);
    let _ = writeln!(script, "# run from this folder: liggghts -in {SCRIPT}");
    let _ = writeln!(script, "#");
    if warnings.is_empty() {
        let _ = writeln!(script, "# Nothing was left out or changed.");
    } else {
        let _ = writeln!(script, "# Left out or changed by the export:");
        for w in &warnings {
            let _ = writeln!(script, "#  - {w}");
        }
    }
    script.push('\n');
    script.push_str(&body);
    let script_path = out.join(SCRIPT);
    std::fs::write(&script_path, script).map_err(|e| write_err(&script_path, e))?;
    Ok(ExportReport {
        script: script_path,
        data: data_path,
        meshes: walls.meshes,
        dumps,
        particles: particles.len(),
        steps,
        warnings,
    })
}

/// One initial particle: template, position, velocity.
type Particle = (u16, Vec3, Vec3);

/// The insertions before the first run stage, performed as a run performs them.
fn initial_particles(
    scene: &Scene,
    warnings: &mut Vec<String>,
) -> Result<Vec<Particle>, ExportError> {
    let mut out: Vec<Particle> = Vec::new();
    let mut after_run = false;
    for stage in &scene.stages {
        match *stage {
            Stage::Insert(i) if after_run => warnings.push(format!(
                "insert `{}` comes after a run stage: left out (only the particles present \
                 before the first run are exported)",
                scene.inserts[i].name
            )),
            Stage::Insert(i) => {
                let ins = &scene.inserts[i];
                let xs: Vec<Vec3> = out.iter().map(|p| p.1).collect();
                let rs: Vec<Real> = (out.iter())
                    .map(|p| scene.templates[p.0 as usize].radius)
                    .collect();
                let placed =
                    place(scene, i, &xs, &rs).map_err(|InsertShort { placed, requested }| {
                        ExportError::Insert {
                            name: ins.name.clone(),
                            placed,
                            requested,
                        }
                    })?;
                out.extend(placed.into_iter().map(|(t, x)| (t, x, ins.velocity)));
            }
            Stage::Run { .. } | Stage::RunUntilRest { .. } => after_run = true,
            Stage::RemoveWall(_) | Stage::Gravity(_) => {}
        }
    }
    Ok(out)
}

/// LAMMPS data file for atom_style granular (`id type diameter density x y z`).
fn data_file(scene: &Scene, types: &Types, particles: &[Particle]) -> String {
    let d = &scene.domain;
    let mut s = format!(
        "LIGGGHTS data file written by demdeck from {}\n\n{} atoms\n{} atom types\n\n",
        scene.deck_path,
        particles.len(),
        types.count()
    );
    for (a, name) in ["x", "y", "z"].iter().enumerate() {
        let _ = writeln!(s, "{:e} {:e} {name}lo {name}hi", d.lo[a], d.hi[a]);
    }
    if particles.is_empty() {
        return s;
    }
    s.push_str("\nAtoms\n\n");
    for (k, (t, x, _)) in particles.iter().enumerate() {
        let tpl = &scene.templates[*t as usize];
        let rho = scene.materials[tpl.material as usize].density;
        let _ = writeln!(
            s,
            "{} {} {:e} {:e} {:e} {:e} {:e}",
            k + 1,
            *t as usize + 1,
            2.0 * tpl.radius,
            rho,
            x.x,
            x.y,
            x.z
        );
    }
    s.push_str("\nVelocities\n\n");
    for (k, (_, _, v)) in particles.iter().enumerate() {
        let _ = writeln!(s, "{} {:e} {:e} {:e} 0 0 0", k + 1, v.x, v.y, v.z);
    }
    s
}

/// Constants per atom-type pair (row-major, 0-based types); `None` where nothing can touch.
fn type_pairs(scene: &Scene, plan: &Plan, types: &Types) -> Vec<Option<TypePair>> {
    let n = types.count();
    let mut t = vec![None; n * n];
    let tpl: Vec<_> = scene.templates.values().collect();
    for (i, ti) in tpl.iter().enumerate() {
        for (j, tj) in tpl.iter().enumerate() {
            if let Some(p) = plan.pair(i as u16, j as u16) {
                let reff = ti.radius * tj.radius / (ti.radius + tj.radius);
                t[i * n + j] = Some(TypePair { p: *p, reff });
            }
        }
        for (w, wall) in scene.walls.values().enumerate() {
            if let Some(p) = plan.wall(i as u16, w) {
                let k = types.wall_type(wall.material) - 1;
                let tp = Some(TypePair {
                    p: *p,
                    reff: ti.radius,
                });
                t[i * n + k] = tp;
                t[k * n + i] = tp;
            }
        }
    }
    t
}

/// The value of a setting that LIGGGHTS holds once per pair style or wall fix but demdeck
/// holds per pair: the first pair's, with a warning when the pairs disagree.
fn one_setting(
    values: &[(String, bool)],
    what: &str,
    scope: &str,
    warnings: &mut Vec<String>,
) -> bool {
    let first = values.first().is_some_and(|v| v.1);
    if values.iter().any(|v| v.1 != first) {
        warnings.push(format!(
            "{what} differs between the pairs of {scope}; LIGGGHTS has one setting there: \
             used `{}` from {}",
            if first { "on" } else { "off" },
            values[0].0
        ));
    }
    first
}

fn material_pair(scene: &Scene, a: MaterialId, b: MaterialId) -> String {
    let name = |m: MaterialId| {
        scene
            .materials
            .get_index(m as usize)
            .map_or("?", |(n, _)| n)
    };
    format!("{}-{}", name(a), name(b))
}

fn on_off(b: bool) -> &'static str {
    if b { "on" } else { "off" }
}

/// Model keywords of the pair style and wall fixes.
fn model(plan: &Plan) -> String {
    let roll = if plan.rolling {
        " rolling_friction cdt"
    } else {
        ""
    };
    format!("model hooke/stiffness tangential history{roll}")
}

/// Units, box, particles, neighbour settings, per-type-pair properties and the pair style.
fn contact_section(
    scene: &Scene,
    plan: &Plan,
    types: &Types,
    table: &[Option<TypePair>],
    s: &mut String,
    warnings: &mut Vec<String>,
) {
    let _ = writeln!(
        s,
        "units si\natom_style granular\natom_modify map array\nboundary {}\nnewton off\n\
         communicate single vel yes\nprocessors * * 1\nread_data {DATA}\n\
         neighbor {:e} bin\nneigh_modify delay 0\n",
        scene.periodic.map(|p| if p { "p" } else { "f" }).join(" "),
        scene.skin
    );
    let _ = writeln!(s, "# Atom types:");
    for (i, (name, t)) in scene.templates.iter().enumerate() {
        let mat = scene
            .materials
            .get_index(t.material as usize)
            .map_or("?", |m| m.0);
        let _ = writeln!(
            s,
            "#   {} = template {name} ({mat}, diameter {:e} m, mass {:e} kg)",
            i + 1,
            2.0 * t.radius,
            t.mass
        );
    }
    for &m in &types.wall_materials {
        let mat = scene.materials.get_index(m as usize).map_or("?", |m| m.0);
        let _ = writeln!(s, "#   {} = wall material {mat}", types.wall_type(m));
    }
    let _ = writeln!(
        s,
        "# Per type pair, from demdeck's plan: gamman = gamma_n / m_eff (absolute_damping off\n\
         # multiplies it by m_eff again, so the restitution is exactly e_n), gammat 0,\n\
         # coefficientRollingFriction = mu_roll / R_eff. Pairs that never touch get placeholders."
    );
    let n = types.count();
    let column = |f: &dyn Fn(&TypePair) -> Real, placeholder: Real| -> String {
        (0..n * n)
            .map(|k| format!("{:e}", table[k].as_ref().map_or(placeholder, f)))
            .collect::<Vec<_>>()
            .join(" ")
    };
    let props: [(&str, String); 6] = [
        ("kn", column(&|t| t.p.kn, 1.0)),
        ("kt", column(&|t| t.p.kt, 1.0)),
        ("gamman", column(&|t| t.p.gamma_n / t.p.meff, 0.0)),
        ("gammat", column(&|_| 0.0, 0.0)),
        ("coefficientFriction", column(&|t| t.p.mu, 0.0)),
        (
            "coefficientRollingFriction",
            column(&|t| t.p.muroll / t.reff, 0.0),
        ),
    ];
    for (k, (name, values)) in props.iter().enumerate() {
        let _ = writeln!(
            s,
            "fix m{} all property/global {name} peratomtypepair {n} {values}",
            k + 1
        );
    }

    // Settings LIGGGHTS holds once per pair style, demdeck per pair.
    let tpl: Vec<_> = scene.templates.values().collect();
    let mut pair_limit = Vec::new();
    // Every contact type with its material-pair name: particle pairs, then particle-wall.
    let mut laws = Vec::new();
    for (i, ti) in tpl.iter().enumerate() {
        for (j, tj) in tpl.iter().enumerate().skip(i) {
            if let Some(p) = plan.pair(i as u16, j as u16) {
                let name = material_pair(scene, ti.material, tj.material);
                pair_limit.push((name.clone(), p.limit_force));
                laws.push((name, p));
            }
        }
        for (w, wall) in scene.walls.values().enumerate() {
            if let Some(p) = plan.wall(i as u16, w) {
                laws.push((material_pair(scene, ti.material, wall.material), p));
            }
        }
    }
    let rolling = || laws.iter().filter(|(_, p)| p.muroll > 0.0);
    let capped = rolling().any(|(_, p)| p.rolling_cap);
    let torsion = rolling().any(|(_, p)| p.rolling_torsion);
    let mut total_rolling: Vec<String> = Vec::new();
    for (name, _) in rolling().filter(|(_, p)| !p.rolling_elastic) {
        if !total_rolling.contains(name) {
            total_rolling.push(name.clone());
        }
    }
    if !total_rolling.is_empty() {
        warnings.push(format!(
            "rolling friction of {}: demdeck's `rolling_force total` uses |F_n| (spring + \
             dashpot), LIGGGHTS cdt uses the elastic k_n delta; they differ while the dashpot \
             acts (use `rolling_force elastic` in the deck for an exact match)",
            total_rolling.join(", ")
        ));
    }
    if torsion {
        warnings.push(
            "demdeck's rolling torque opposes the whole relative rotation (the study's); \
             LIGGGHTS cdt removes its part along the contact normal, so twisting contacts \
             differ (use `rolling_torsion off` in the deck for an exact match)"
                .into(),
        );
    }
    if capped {
        warnings.push(
            "demdeck caps the rolling torque so one step cannot reverse the relative rotation; \
             LIGGGHTS has no cap, so a sphere at rest chatters there (rolling phases agree; use \
             `rolling_cap off` in the deck for an exact match)"
                .into(),
        );
    }
    let limit = one_setting(&pair_limit, "limit_force", "particle pairs", warnings);
    let _ = writeln!(
        s,
        "\npair_style gran {} absolute_damping off limitForce {} tangential_damping off\n\
         pair_coeff * *\n",
        model(plan),
        on_off(limit)
    );
    let _ = writeln!(s, "timestep {:e}\n", scene.timestep);
}

/// A `fix move/mesh` and the window of its motion, issued by [`run_section`] between runs.
struct MoveFix {
    wall: usize,
    id: String,
    line: String,
    start: Real,
    stop: Real,
}

/// What [`wall_section`] produced besides the script lines.
struct Walls {
    meshes: Vec<PathBuf>,
    moves: Vec<MoveFix>,
    /// Per wall: the fixes `remove wall` unfixes (its wall/gran fixes, or its mesh/surface).
    fixes: Vec<Vec<String>>,
    /// LIGGGHTS 3.8 allows one `wall/gran` of style mesh: all mesh walls are in it.
    mesh_walls: Vec<(usize, String)>,
    /// That fix's line up to `meshes` (the model and its settings come after the list).
    mesh_fix: (String, String),
}

/// The id of the one `fix wall/gran` holding every mesh.
const MESH_FIX: &str = "wall_meshes";

impl Walls {
    /// The `fix wall/gran` line over the meshes of the walls not in `removed`.
    fn mesh_line(&self, removed: &[bool]) -> Option<String> {
        let ids: Vec<&str> = (self.mesh_walls.iter())
            .filter(|(w, _)| !removed[*w])
            .map(|(_, id)| id.as_str())
            .collect();
        (!ids.is_empty()).then(|| {
            format!(
                "{} mesh n_meshes {} meshes {} {}",
                self.mesh_fix.0,
                ids.len(),
                ids.join(" "),
                self.mesh_fix.1
            )
        })
    }
}

/// One `fix wall/gran` per wall (six for a box); then gravity and the integrator.
///
/// Axis-aligned static planes, boxes and static cylinders covering the domain along their
/// axis are LIGGGHTS primitives. Every other wall is a mesh (`fix mesh/surface` on a generated STL) moved by `fix move/mesh`: tilted or moving
/// planes clipped to the domain, finite or moving cylinders as open tubes.
fn wall_section(
    scene: &Scene,
    plan: &Plan,
    types: &Types,
    out: &Path,
    s: &mut String,
    warnings: &mut Vec<String>,
) -> Result<Walls, (PathBuf, std::io::Error)> {
    let mut walls = Walls {
        meshes: Vec::new(),
        moves: Vec::new(),
        fixes: Vec::new(),
        mesh_walls: Vec::new(),
        mesh_fix: Default::default(),
    };
    let mut mesh_limits = Vec::new();
    let axes = ["x", "y", "z"];
    let d = &scene.domain;
    let t_total = stage_duration(&scene.stages);
    for (w, (name, wall)) in scene.walls.iter().enumerate() {
        let id = ident(name);
        let ty = types.wall_type(wall.material);
        let limits: Vec<(String, bool)> = (0..scene.templates.len())
            .filter_map(|t| plan.wall(t as u16, w))
            .map(|p| (format!("wall {name}"), p.limit_force))
            .collect();
        let limit = one_setting(&limits, "limit_force", &format!("wall {name}"), warnings);
        let settings = format!(
            "absolute_damping off limitForce {} tangential_damping off",
            on_off(limit)
        );
        let prim = |s: &mut String, suffix: &str, what: String| {
            let _ = writeln!(
                s,
                "fix wall_{id}{suffix} all wall/gran {} primitive type {ty} {what} {settings}",
                model(plan)
            );
            format!("wall_{id}{suffix}")
        };
        // The box a mesh must stay in: the domain shrunk by the wall's travel until the
        // run ends or the wall is removed.
        let t_end = removal_time(scene, w).unwrap_or(t_total);
        let (neg, pos) = motion_travel(&wall.motions, t_end);
        let (lo, hi) = (d.lo + neg, d.hi - pos);
        let moving = !wall.motions.is_empty();
        let stl = match wall.shape {
            WallShape::Plane { point, normal } => {
                let n = normal.normalize();
                match (0..3).find(|&a| n[a].abs() == 1.0) {
                    Some(a) if !moving => {
                        let f = prim(s, "", format!("{}plane {:e}", axes[a], point[a]));
                        walls.fixes.push(vec![f]);
                        None
                    }
                    _ => Some(mesh::plane_stl(lo, hi, point, n)),
                }
            }
            WallShape::Cylinder {
                axis,
                center,
                radius,
                lo: c_lo,
                hi: c_hi,
                ..
            } => {
                // A moving cylinder is a mesh even when it only spins about its own axis:
                // LIGGGHTS 3.8's `shear` on a primitive cylinder moves it along its axis
                // only (a spinning one exerts no tangential drag; measured).
                if c_lo <= d.lo[axis] && c_hi >= d.hi[axis] && !moving {
                    let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
                    let (c1, c2) = if a < b {
                        (center[a], center[b])
                    } else {
                        (center[b], center[a])
                    };
                    let what = format!("{}cylinder {radius:e} {c1:e} {c2:e}", axes[axis]);
                    walls.fixes.push(vec![prim(s, "", what)]);
                    None
                } else {
                    let (m_lo, m_hi) = (c_lo.max(lo[axis] + 1e-6), c_hi.min(hi[axis] - 1e-6));
                    if m_lo > c_lo.max(d.lo[axis]) + 1e-6 || m_hi < c_hi.min(d.hi[axis]) - 1e-6 {
                        warnings.push(format!(
                            "wall {name}: the cylinder is cut to {m_lo:e}..{m_hi:e} m along {} \
                             so its mesh stays inside the domain while it moves",
                            axes[axis]
                        ));
                    }
                    Some(mesh::tube_stl(axis, center, radius, m_lo, m_hi))
                }
            }
            WallShape::Box(bx) => {
                if moving {
                    warnings.push(format!(
                        "wall {name}: its motion is left out (a moving box is not exported; \
                         use six planes)"
                    ));
                }
                let mut f = Vec::new();
                for (a, ax) in axes.iter().enumerate() {
                    f.push(prim(
                        s,
                        &format!("_{ax}lo"),
                        format!("{ax}plane {:e}", bx.lo[a]),
                    ));
                    f.push(prim(
                        s,
                        &format!("_{ax}hi"),
                        format!("{ax}plane {:e}", bx.hi[a]),
                    ));
                }
                walls.fixes.push(f);
                None
            }
            WallShape::Mesh { ref mesh, .. } => Some(crate::scene::stl::write_stl_ascii(mesh, &id)),
        };
        let Some(stl) = stl else {
            continue;
        };
        let file = format!("{id}.stl");
        let path = out.join(&file);
        std::fs::write(&path, stl).map_err(|e| (path.clone(), e))?;
        walls.meshes.push(path);
        let _ = writeln!(s, "fix mesh_{id} all mesh/surface file {file} type {ty}");
        walls.fixes.push(vec![format!("mesh_{id}")]);
        walls.mesh_walls.push((w, format!("mesh_{id}")));
        mesh_limits.extend(limits);
        move_mesh(w, &id, wall, &mut walls.moves, warnings);
    }
    let limit = one_setting(&mesh_limits, "limit_force", "the mesh walls", warnings);
    walls.mesh_fix = (
        format!("fix {MESH_FIX} all wall/gran {}", model(plan)),
        format!(
            "absolute_damping off limitForce {} tangential_damping off",
            on_off(limit)
        ),
    );
    if let Some(line) = walls.mesh_line(&vec![false; scene.walls.len()]) {
        let _ = writeln!(s, "{line}");
    }
    let rotating = |w: &crate::scene::Wall| {
        (w.motions.iter()).any(|m| matches!(m.kind, MotionKind::Rotate { .. }))
    };
    let relative_spin = (scene.walls.values().enumerate()).any(|(wi, w)| {
        rotating(w)
            && (0..scene.templates.len()).any(|t| {
                (plan.wall(t as u16, wi)).is_some_and(|p| p.muroll > 0.0 && !p.rolling_wall_own)
            })
    });
    if relative_spin {
        warnings.push(
            "rolling friction at rotating walls: demdeck uses the particle's spin relative \
             to the wall's, LIGGGHTS cdt the particle's own spin (use `rolling_wall_spin own` \
             in the deck for an exact match)"
                .into(),
        );
    }
    gravity_fix(s, scene.gravity);
    let _ = writeln!(s, "fix integrate all nve/sphere\n");
    Ok(walls)
}

/// Per axis, how far `motions` can carry a wall from its deck pose within `0..t_end`, as
/// (largest move towards -axis, largest towards +axis), both >= 0: |v| times the active time
/// for a linear motion, the amplitude for a vibration (`one_minus_cos` reaches 2 A on one
/// side). Rotations are left out: the walls that rotate as meshes are cylinders turning
/// about their own axis.
fn motion_travel(motions: &[crate::scene::motion::Motion], t_end: Real) -> (Vec3, Vec3) {
    use crate::scene::motion::WigglePhase;
    let (mut neg, mut pos) = (Vec3::zeros(), Vec3::zeros());
    for m in motions {
        let active = (m.stop.min(t_end) - m.start).max(0.0);
        let (lo, hi) = match m.kind {
            MotionKind::Linear { velocity } => {
                let d = velocity * active;
                (-d, d)
            }
            MotionKind::Wiggle {
                direction,
                amplitude,
                phase,
                ..
            } => {
                let d = direction * amplitude;
                match phase {
                    WigglePhase::Sin => (d.abs(), d.abs()),
                    WigglePhase::OneMinusCos => (-2.0 * d, 2.0 * d),
                }
            }
            MotionKind::Rotate { .. } => (Vec3::zeros(), Vec3::zeros()),
        };
        neg += lo.map(|x| x.max(0.0));
        pos += hi.map(|x| x.max(0.0));
    }
    (neg, pos)
}

/// The `fix move/mesh` of each motion of mesh wall `w`, issued at the motion's start (and
/// unfixed at its stop) by [`run_section`]. LIGGGHTS measures a motion's time from the
/// fix's creation, as demdeck measures it from `start`; its `wiggle` is x = A sin(w t),
/// demdeck's `phase sin`. `phase one_minus_cos` has no `move/mesh` equivalent and is left
/// out with a warning.
fn move_mesh(
    w: usize,
    id: &str,
    wall: &crate::scene::Wall,
    moves: &mut Vec<MoveFix>,
    warnings: &mut Vec<String>,
) {
    use crate::scene::motion::WigglePhase;
    for (k, m) in wall.motions.iter().enumerate() {
        let what = match m.kind {
            MotionKind::Linear { velocity: v } => {
                Some(format!("linear {:e} {:e} {:e}", v.x, v.y, v.z))
            }
            MotionKind::Rotate { axis, point, omega } if omega != 0.0 => {
                let (a, period) = if omega > 0.0 {
                    (axis, std::f64::consts::TAU / omega)
                } else {
                    (-axis, -std::f64::consts::TAU / omega)
                };
                Some(format!(
                    "rotate origin {:e} {:e} {:e} axis {:e} {:e} {:e} period {period:e}",
                    point.x, point.y, point.z, a.x, a.y, a.z
                ))
            }
            MotionKind::Rotate { .. } => None,
            MotionKind::Wiggle {
                direction: d,
                amplitude,
                frequency,
                phase: WigglePhase::Sin,
            } => Some(format!(
                "wiggle amplitude {:e} {:e} {:e} period {:e}",
                amplitude * d.x,
                amplitude * d.y,
                amplitude * d.z,
                1.0 / frequency
            )),
            MotionKind::Wiggle { .. } => {
                warnings.push(format!(
                    "wall {}: motion `{}` left out (phase one_minus_cos has no `move/mesh` \
                     equivalent)",
                    wall.name, m.name
                ));
                None
            }
        };
        if let Some(what) = what {
            let fix = format!("move_{id}_{k}");
            moves.push(MoveFix {
                wall: w,
                line: format!("fix {fix} all move/mesh mesh mesh_{id} {what}"),
                id: fix,
                start: m.start,
                stop: m.stop,
            });
        }
    }
}

/// Dumps, thermo and the run commands. Returns the dumps and the total step count.
fn run_section(
    scene: &Scene,
    walls: &Walls,
    s: &mut String,
    warnings: &mut Vec<String>,
) -> (Vec<ExportedDump>, u64) {
    let dt = scene.timestep;
    let mut dumps = Vec::new();
    for d in &scene.dumps {
        let every_steps = ((d.every / dt).round() as u64).max(1);
        let exact = every_steps as Real * dt;
        if (exact - d.every).abs() > 1e-9 * d.every {
            warnings.push(format!(
                "dump {}: every {:e} s is not a whole number of steps; LIGGGHTS writes every \
                 {every_steps} steps ({exact:e} s), demdeck rounds each frame to the nearest step",
                d.name, d.every
            ));
        }
        let id = ident(&d.name);
        let file = format!("{id}.dump");
        let mut cols = String::from("id type x y z vx vy vz omegax omegay omegaz radius");
        let mut n_float = 10;
        if d.fields.contains(&DumpField::Force) {
            cols.push_str(" fx fy fz");
            n_float += 3;
        }
        let format = format!("%d %d{}", " %.17g".repeat(n_float));
        let _ = writeln!(
            s,
            "# demdeck dump `{}`: every {:e} s\ndump {id} all custom {every_steps} {file} {cols}\n\
             dump_modify {id} sort id format \"{format}\"",
            d.name, d.every
        );
        dumps.push(ExportedDump {
            name: d.name.clone(),
            file,
            every_steps,
        });
    }
    for m in &scene.measures {
        let what = match m.kind {
            MeasureKind::Rebound => "rebound ratio",
            MeasureKind::Kinetic => "kinetic energy",
            MeasureKind::MaxOverlap => "max overlap ratio",
            MeasureKind::Contacts => "contact count",
            MeasureKind::Repose { .. } => "static angle of repose",
            MeasureKind::Drum { .. } => "dynamic angle of repose",
            MeasureKind::Bed { .. } => "bed height",
            MeasureKind::Retained { .. } => "mass retained",
        };
        warnings.push(format!(
            "measure {} ({what}) left out: LIGGGHTS has no equivalent; compute it from the dumps",
            m.name
        ));
    }
    let thermo = ((1e-2 / dt).round() as u64).max(1);
    let _ = writeln!(
        s,
        "\nthermo_style custom step atoms ke\nthermo {thermo}\nthermo_modify lost ignore norm no\n"
    );
    // Runs are split where a motion starts or stops, so its `move/mesh` is created (and
    // unfixed) at that time; steps round cumulatively, as demdeck steps until t - dt/2.
    let mut live = vec![Live::Pending; walls.moves.len()];
    let mut removed = vec![false; walls.fixes.len()];
    let (mut t, mut steps) = (0.0, 0u64);
    let run_to = |s: &mut String, t_end: Real, steps: &mut u64| {
        let n = ((t_end / dt).round() as u64).saturating_sub(*steps);
        let _ = writeln!(s, "run {n}");
        *steps += n;
    };
    for (at, stage) in scene.stages.iter().enumerate() {
        let t_end = match *stage {
            Stage::Insert(_) => continue,
            Stage::Gravity(g) => {
                if scene.gravity_at(at).norm() > 0.0 {
                    let _ = writeln!(s, "unfix gravity");
                }
                gravity_fix(s, g);
                continue;
            }
            Stage::RemoveWall(w) => {
                for (k, m) in walls.moves.iter().enumerate() {
                    if m.wall == w && live[k] == Live::Moving {
                        let _ = writeln!(s, "unfix {}", m.id);
                        live[k] = Live::Done;
                    }
                }
                let mesh = walls.mesh_walls.iter().any(|(x, _)| *x == w);
                if mesh {
                    let _ = writeln!(s, "unfix {MESH_FIX}");
                }
                for f in &walls.fixes[w] {
                    let _ = writeln!(s, "unfix {f}");
                }
                removed[w] = true;
                if let Some(line) = walls.mesh_line(&removed).filter(|_| mesh) {
                    // The other meshes' wall contacts start afresh (their tangential
                    // history is lost); demdeck keeps it.
                    let _ = writeln!(s, "{line}");
                    warnings.push(format!(
                        "remove wall {}: LIGGGHTS has one wall/gran fix for all meshes, \
                         re-created without it, so the other mesh walls' contacts lose their \
                         tangential history there",
                        scene.walls.get_index(w).map_or("?", |x| x.0)
                    ));
                }
                continue;
            }
            Stage::Run { duration, .. } => t + duration,
            Stage::RunUntilRest { max, .. } => {
                let _ = writeln!(
                    s,
                    "# demdeck `run until rest max {max:e} s` stops at rest; LIGGGHTS runs the maximum"
                );
                warnings.push(format!(
                    "`run until rest`: LIGGGHTS runs the full {max:e} s; demdeck may stop \
                     earlier, at rest (later stages then start earlier in demdeck)"
                ));
                t + max
            }
        };
        loop {
            motion_events(s, &walls.moves, &mut live, &removed, t, dt);
            let next = (walls.moves.iter())
                .filter(|m| !removed[m.wall])
                .flat_map(|m| [m.start, m.stop])
                .filter(|&e| e > t + 0.5 * dt && e < t_end - 0.5 * dt)
                .fold(Real::INFINITY, Real::min);
            if next.is_finite() {
                run_to(s, next, &mut steps);
                t = next;
            } else {
                run_to(s, t_end, &mut steps);
                t = t_end;
                break;
            }
        }
    }
    (dumps, steps)
}

/// Simulated time of `stages` (a `run until rest` counts its maximum).
fn stage_duration(stages: &[Stage]) -> Real {
    (stages.iter())
        .map(|st| match *st {
            Stage::Run { duration, .. } => duration,
            Stage::RunUntilRest { max, .. } => max,
            Stage::Insert(_) | Stage::RemoveWall(_) | Stage::Gravity(_) => 0.0,
        })
        .sum()
}

/// `fix gravity` for `g` (none for zero gravity).
fn gravity_fix(s: &mut String, g: Vec3) {
    if g.norm() > 0.0 {
        let u = g / g.norm();
        let _ = writeln!(
            s,
            "fix gravity all gravity {:e} vector {:e} {:e} {:e}",
            g.norm(),
            u.x,
            u.y,
            u.z
        );
    }
}

/// When wall `w` is removed, if it is.
fn removal_time(scene: &Scene, w: usize) -> Option<Real> {
    let k = (scene.stages.iter()).position(|st| matches!(*st, Stage::RemoveWall(x) if x == w))?;
    Some(stage_duration(&scene.stages[..k]))
}

/// Where a `fix move/mesh` is in its life.
#[derive(Clone, Copy, PartialEq)]
enum Live {
    Pending,
    Moving,
    Done,
}

/// Create the move fixes due at `t` and unfix those whose motion stops at `t`.
fn motion_events(
    s: &mut String,
    moves: &[MoveFix],
    live: &mut [Live],
    removed: &[bool],
    t: Real,
    dt: Real,
) {
    for (m, l) in moves.iter().zip(live.iter_mut()) {
        if removed[m.wall] {
            continue;
        }
        if *l == Live::Pending && m.start <= t + 0.5 * dt {
            let _ = writeln!(s, "{}", m.line);
            *l = Live::Moving;
        }
        if *l == Live::Moving && m.stop <= t + 0.5 * dt {
            let _ = writeln!(s, "unfix {}", m.id);
            *l = Live::Done;
        }
    }
}

/// A LIGGGHTS id (letters, digits, underscores) from a demdeck name.
fn ident(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}
