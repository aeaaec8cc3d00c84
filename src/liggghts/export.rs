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

use crate::engine::{InsertShort, place};
use crate::math::{Real, Vec3};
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
    let meshes = wall_section(scene, &plan, &types, out, &mut body, &mut warnings)
        .map_err(|(p, e)| write_err(&p, e))?;
    let (dumps, steps) = run_section(scene, &mut body, &mut warnings);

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
        meshes,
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
            Stage::RemoveWall(_) => {}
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
        "units si\natom_style granular\natom_modify map array\nboundary f f f\nnewton off\n\
         communicate single vel yes\nprocessors * * 1\nread_data {DATA}\n\
         neighbor {:e} bin\nneigh_modify delay 0\n",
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
    let mut total_rolling = Vec::new();
    for (i, ti) in tpl.iter().enumerate() {
        for (j, tj) in tpl.iter().enumerate().skip(i) {
            if let Some(p) = plan.pair(i as u16, j as u16) {
                let name = material_pair(scene, ti.material, tj.material);
                pair_limit.push((name.clone(), p.limit_force));
                if p.muroll > 0.0 && !p.rolling_elastic && !total_rolling.contains(&name) {
                    total_rolling.push(name);
                }
            }
        }
        for (w, wall) in scene.walls.values().enumerate() {
            if let Some(p) = plan.wall(i as u16, w) {
                let name = material_pair(scene, ti.material, wall.material);
                if p.muroll > 0.0 && !p.rolling_elastic && !total_rolling.contains(&name) {
                    total_rolling.push(name);
                }
            }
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
    if plan.rolling {
        warnings.push(
            "demdeck caps the rolling torque so one step cannot reverse the relative rotation; \
             LIGGGHTS has no cap, so a sphere at rest chatters there (rolling phases agree)"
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

/// One `fix wall/gran` per wall (six for a box), STL meshes for tilted planes; then gravity.
fn wall_section(
    scene: &Scene,
    plan: &Plan,
    types: &Types,
    out: &Path,
    s: &mut String,
    warnings: &mut Vec<String>,
) -> Result<Vec<PathBuf>, (PathBuf, std::io::Error)> {
    let mut meshes = Vec::new();
    let axes = ["x", "y", "z"];
    for (w, (name, wall)) in scene.walls.iter().enumerate() {
        if !wall.motions.is_empty() && !matches!(wall.shape, WallShape::Mesh { .. }) {
            warnings.push(format!(
                "wall {name}: its motion is left out (LIGGGHTS moves only mesh walls, with \
                 `move/mesh`; this primitive wall stays in place)"
            ));
        }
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
        };
        match wall.shape {
            WallShape::Plane { point, normal } => {
                let n = normal.normalize();
                match (0..3).find(|&a| n[a].abs() == 1.0) {
                    Some(a) => prim(s, "", format!("{}plane {:e}", axes[a], point[a])),
                    None => meshes.push(mesh_wall(
                        s,
                        out,
                        &id,
                        ty,
                        &settings,
                        plan,
                        plane_stl(scene, point, n),
                    )?),
                }
            }
            WallShape::Mesh { ref mesh, .. } => {
                meshes.push(mesh_wall(
                    s,
                    out,
                    &id,
                    ty,
                    &settings,
                    plan,
                    crate::scene::stl::write_stl_ascii(mesh, &id),
                )?);
                move_mesh(s, &id, &wall.motions, name, warnings);
            }
            WallShape::Cylinder {
                axis,
                center,
                radius,
                lo,
                hi,
                ..
            } => {
                let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
                let (c1, c2) = if a < b {
                    (center[a], center[b])
                } else {
                    (center[b], center[a])
                };
                prim(
                    s,
                    "",
                    format!("{}cylinder {radius:e} {c1:e} {c2:e}", axes[axis]),
                );
                let d = &scene.domain;
                if lo > d.lo[axis] || hi < d.hi[axis] {
                    warnings.push(format!(
                        "wall {name}: LIGGGHTS's primitive cylinder is infinite; demdeck's \
                         extent {lo:e}..{hi:e} m along {} is lost (particles beyond it touch \
                         the cylinder in LIGGGHTS)",
                        axes[axis]
                    ));
                }
            }
            WallShape::Box(bx) => {
                for (a, ax) in axes.iter().enumerate() {
                    prim(s, &format!("_{ax}lo"), format!("{ax}plane {:e}", bx.lo[a]));
                    prim(s, &format!("_{ax}hi"), format!("{ax}plane {:e}", bx.hi[a]));
                }
            }
        }
    }
    let g = scene.gravity;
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
    let _ = writeln!(s, "fix integrate all nve/sphere\n");
    Ok(meshes)
}

/// Write an STL file for wall `id` and the `fix mesh/surface` + `fix wall/gran` lines using it.
fn mesh_wall(
    s: &mut String,
    out: &Path,
    id: &str,
    ty: usize,
    settings: &str,
    plan: &Plan,
    stl: String,
) -> Result<PathBuf, (PathBuf, std::io::Error)> {
    let file = format!("{id}.stl");
    let path = out.join(&file);
    std::fs::write(&path, stl).map_err(|e| (path.clone(), e))?;
    let _ = writeln!(
        s,
        "fix mesh_{id} all mesh/surface file {file} type {ty}\n\
         fix wall_{id} all wall/gran {} mesh n_meshes 1 meshes mesh_{id} {settings}",
        model(plan)
    );
    Ok(path)
}

/// `fix move/mesh` for the motions of mesh wall `id`. LIGGGHTS's `wiggle` is x = A sin(w t)
/// from the rest position, demdeck's `phase sin`; motions with a start or stop time, and
/// `phase one_minus_cos`, have no `move/mesh` equivalent and are left out with a warning.
fn move_mesh(
    s: &mut String,
    id: &str,
    motions: &[crate::scene::motion::Motion],
    name: &str,
    warnings: &mut Vec<String>,
) {
    use crate::scene::motion::{MotionKind, WigglePhase};
    for (k, m) in motions.iter().enumerate() {
        let always = m.start == 0.0 && m.stop == Real::INFINITY;
        let what = match m.kind {
            MotionKind::Linear { velocity: v } if always => {
                Some(format!("linear {:e} {:e} {:e}", v.x, v.y, v.z))
            }
            MotionKind::Rotate { axis, point, omega } if always && omega != 0.0 => {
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
            MotionKind::Wiggle {
                direction: d,
                amplitude,
                frequency,
                phase: WigglePhase::Sin,
            } if always => Some(format!(
                "wiggle amplitude {:e} {:e} {:e} period {:e}",
                amplitude * d.x,
                amplitude * d.y,
                amplitude * d.z,
                1.0 / frequency
            )),
            _ => None,
        };
        match what {
            Some(w) => {
                let _ = writeln!(s, "fix move_{id}_{k} all move/mesh mesh mesh_{id} {w}");
            }
            None => warnings.push(format!(
                "wall {name}: motion `{}` left out (it has a start/stop time or the one_minus_cos phase, which `move/mesh` cannot express)",
                m.name
            )),
        }
    }
}

/// The ids of the `fix wall/gran` lines written for a wall (six for a box).
fn wall_fixes(name: &str, shape: &WallShape) -> Vec<String> {
    let id = ident(name);
    match shape {
        WallShape::Box(_) => ["x", "y", "z"]
            .iter()
            .flat_map(|a| [format!("wall_{id}_{a}lo"), format!("wall_{id}_{a}hi")])
            .collect(),
        _ => vec![format!("wall_{id}")],
    }
}

/// The plane clipped to the domain (LIGGGHTS drops mesh elements outside it): the convex
/// polygon where the plane cuts the box, pulled 1e-6 towards its centre so no vertex lies
/// on the boundary, as a triangle fan.
fn plane_stl(scene: &Scene, point: Vec3, n: Vec3) -> String {
    let d = &scene.domain;
    let corner = |k: usize| Vec3::from_fn(|a, _| if k >> a & 1 == 1 { d.hi[a] } else { d.lo[a] });
    let mut pts: Vec<Vec3> = Vec::new();
    for k in 0..8 {
        for a in 0..3 {
            if k >> a & 1 == 0 {
                let (p, q) = (corner(k), corner(k | 1 << a));
                let (sp, sq) = ((p - point).dot(&n), (q - point).dot(&n));
                if (sp <= 0.0) != (sq <= 0.0) {
                    pts.push(p + (q - p) * (sp / (sp - sq)));
                }
            }
        }
    }
    let c = pts.iter().sum::<Vec3>() / pts.len().max(1) as Real;
    let helper = if n.x.abs() < 0.9 {
        Vec3::x()
    } else {
        Vec3::y()
    };
    let u = n.cross(&helper).normalize();
    let v = n.cross(&u);
    let angle = |p: &Vec3| (p - c).dot(&v).atan2((p - c).dot(&u));
    pts.sort_by(|a, b| angle(a).total_cmp(&angle(b)));
    let mut s = String::from("solid plane\n");
    for k in 1..pts.len().saturating_sub(1) {
        let _ = writeln!(
            s,
            "  facet normal {:e} {:e} {:e}\n    outer loop",
            n.x, n.y, n.z
        );
        for p in [pts[0], pts[k], pts[k + 1]] {
            let p = c + (p - c) * (1.0 - 1e-6);
            let _ = writeln!(s, "      vertex {:e} {:e} {:e}", p.x, p.y, p.z);
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    s.push_str("endsolid plane\n");
    s
}

/// Dumps, thermo and the run commands. Returns the dumps and the total step count.
fn run_section(
    scene: &Scene,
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
    // Cumulative rounding, as demdeck steps until t_end - dt/2 at every stage.
    let (mut t_end, mut steps) = (0.0, 0u64);
    for stage in &scene.stages {
        match *stage {
            Stage::Insert(_) => {}
            Stage::RemoveWall(w) => {
                let (name, wall) = scene.walls.get_index(w).expect("a wall of the scene");
                for f in wall_fixes(name, &wall.shape) {
                    let _ = writeln!(s, "unfix {f}");
                }
            }
            Stage::Run { duration, .. } => {
                t_end += duration;
                let n = ((t_end / dt).round() as u64).saturating_sub(steps);
                let _ = writeln!(s, "run {n}");
                steps += n;
            }
            Stage::RunUntilRest { max, .. } => {
                t_end += max;
                let n = ((t_end / dt).round() as u64).saturating_sub(steps);
                let _ = writeln!(
                    s,
                    "# demdeck `run until rest max {max:e} s` stops at rest; LIGGGHTS runs the maximum\nrun {n}"
                );
                warnings.push(format!(
                    "`run until rest`: LIGGGHTS runs the full {max:e} s ({n} steps); demdeck may \
                     stop earlier, at rest"
                ));
                steps += n;
            }
        }
    }
    (dumps, steps)
}

/// A LIGGGHTS id (letters, digits, underscores) from a demdeck name.
fn ident(name: &str) -> String {
    name.chars()
        .map(|c| if c.is_ascii_alphanumeric() { c } else { '_' })
        .collect()
}
