//! Deck -> Scene: runs the commands in order through the registry, evaluates variables and
//! units, resolves names, and validates the whole scene. Also derives the Plan.

use super::args::Args;
use super::contact::{ContactTable, PairLaw, PairParams, kappa};
use super::motion::{Motion, MotionKind};
use super::plan::{OneSize, Plan};
use super::registry::{self, COMMANDS};
use super::{
    Aabb, Amount, Dump, Insert, Material, MaterialId, Measure, Restart, Scene, Stage, Template,
    TemplateId, TimestepSpec, Wall, WallShape,
};
use crate::deck::ast::{Command, Deck, Token, TokenKind};
use crate::deck::diagnostic::{Diagnostic, Diagnostics, did_you_mean};
use crate::deck::expr;
use crate::deck::source::{SourceMap, Span, Spanned};
use crate::deck::units::{self, Dim, Quantity};
use crate::math::{Real, Vec3, vec3};
use indexmap::IndexMap;

/// Scene under construction; the registry's builders fill it in deck order.
pub struct Builder<'s> {
    pub sources: &'s SourceMap,
    pub diags: Diagnostics,
    pub vars: IndexMap<String, Quantity>,
    overrides: IndexMap<String, (Token, bool)>,
    pub title: Option<String>,
    pub seed: Option<u64>,
    pub domain: Option<(Aabb, Span)>,
    pub gravity: Vec3,
    pub materials: Vec<Material>,
    material_names: IndexMap<String, Span>,
    contacts: Vec<(MaterialId, MaterialId, PairLaw)>,
    default_contact: Option<PairLaw>,
    templates: IndexMap<String, Template>,
    walls: IndexMap<String, Wall>,
    pub inserts: Vec<Insert>,
    pub dumps: Vec<Dump>,
    pub measures: Vec<Measure>,
    pub stages: Vec<Stage>,
    pub restart: Option<Restart>,
    pub timestep: Option<(TimestepSpec, Span)>,
    pub skin: Option<Real>,
    pub periodic: [bool; 3],
    /// Some `contact` line had an error (then missing pair laws are not reported).
    pub contact_failed: bool,
    /// Clump mass properties integrated so far, by member list and density: templates
    /// from one file differ only in scale, and the integration is the slow part of a load.
    pub clump_props: Vec<(Vec<super::clump::Member>, Real, super::clump::MassProps)>,
}

/// A built scene and the warnings found on the way.
pub struct Built {
    pub scene: Scene,
    pub warnings: Diagnostics,
}

/// Build and validate a scene. `overrides` are `--set NAME=VALUE` values, already parsed
/// (their spans point into the sources named after the flag). Errors are all collected.
pub fn from_deck(
    deck: &Deck,
    sources: &SourceMap,
    deck_path: &str,
    overrides: Vec<(Spanned<String>, Token)>,
) -> Result<Built, Diagnostics> {
    let mut b = Builder {
        sources,
        diags: Diagnostics::default(),
        vars: IndexMap::new(),
        overrides: overrides
            .into_iter()
            .map(|(n, t)| (n.node, (t, false)))
            .collect(),
        title: None,
        seed: None,
        domain: None,
        gravity: vec3(0.0, 0.0, -9.81),
        materials: Vec::new(),
        material_names: IndexMap::new(),
        contacts: Vec::new(),
        default_contact: None,
        templates: IndexMap::new(),
        walls: IndexMap::new(),
        inserts: Vec::new(),
        dumps: Vec::new(),
        measures: Vec::new(),
        stages: Vec::new(),
        restart: None,
        timestep: None,
        skin: None,
        contact_failed: false,
        clump_props: Vec::new(),
        periodic: [false; 3],
    };
    for cmd in &deck.commands {
        match registry::find(&cmd.name.node) {
            Some(spec) => (spec.build)(&mut b, cmd),
            None => {
                let mut d = Diagnostic::error(format!("unknown command `{}`", cmd.name.node))
                    .at(cmd.name.span, "not a deck command");
                d = match did_you_mean(&cmd.name.node, COMMANDS.iter().map(|c| c.name)) {
                    Some(s) => d.help(format!("did you mean `{s}`?")),
                    None => d.help("`demdeck help` lists the commands"),
                };
                b.diags.push(d);
            }
        }
    }
    for (name, (tok, used)) in &b.overrides {
        if !used {
            let names: Vec<&str> = b.vars.keys().map(String::as_str).collect();
            let mut d =
                Diagnostic::error(format!("--set {name}: the deck has no variable `{name}`"))
                    .at(tok.span, "value given here");
            if let Some(s) = did_you_mean(name, names.iter().copied()) {
                d = d.help(format!("did you mean `{s}`?"));
            }
            b.diags.push(d);
        }
    }
    let scene = b.finish(deck_path);
    let Some(scene) = scene else {
        return Err(b.diags);
    };
    // Whole-scene checks run even after errors, so one `check` lists every problem.
    let (errors, warnings) = validate(&scene, !b.contact_failed);
    let mut diags = b.diags;
    diags.extend(errors);
    if diags.has_errors() {
        return Err(diags);
    }
    diags.extend(warnings);
    Ok(Built {
        scene,
        warnings: diags,
    })
}

impl Builder<'_> {
    /// `variable NAME VALUE`, with `--set NAME=...` taking the place of VALUE.
    pub fn define_variable(&mut self, c: &Command) {
        let mut a = Args::new(c, &self.vars, &mut self.diags);
        let Some(name) = a.word("a variable name") else {
            return;
        };
        if a.at_end() {
            a.word("a value");
            return;
        }
        let idx = a.position();
        a.skip(1);
        a.finish();
        let deck_tok = &c.args[idx];
        let tok = match self.overrides.get_mut(&name.node) {
            Some((t, used)) => {
                *used = true;
                t.clone()
            }
            None => deck_tok.clone(),
        };
        let TokenKind::Num { expr, unit } = &tok.kind else {
            self.diags.push(
                Diagnostic::error(format!(
                    "variable `{}` needs a number, found a word",
                    name.node
                ))
                .at(
                    tok.span,
                    "expected a number (with optional unit) or ${expression}",
                ),
            );
            return;
        };
        let names: Vec<&str> = self.vars.keys().map(String::as_str).collect();
        let q = match expr::eval(expr, &|n| self.vars.get(n).copied(), &names) {
            Ok(q) => q,
            Err(d) => {
                let d = if d.primary.is_none() {
                    d.at(tok.span, "while evaluating this value")
                } else {
                    d
                };
                self.diags.push(d);
                return;
            }
        };
        // A variable keeps the dimension of its unit (or of its expression).
        let value = match unit {
            Some(u) if q.dim.is_some_and(|d| d != Dim::NONE) => {
                self.diags.push(
                    Diagnostic::error("a unit after a value that already has one")
                        .at(u.span, "second unit"),
                );
                return;
            }
            Some(u) => {
                let (f, d) = units::lookup(&u.node).expect("grammar only admits known units");
                Quantity::with(q.value * f, d)
            }
            None => q,
        };
        self.vars.insert(name.node, value);
    }

    pub fn declare_material(&mut self, name: Spanned<String>, m: Material) {
        if let Some(prev) = self.material_names.get(&name.node) {
            self.diags.push(
                Diagnostic::error(format!("material `{}` is declared twice", name.node))
                    .at(name.span, "declared again here")
                    .also(*prev, "first declared here"),
            );
            return;
        }
        self.material_names.insert(name.node, name.span);
        self.materials.push(m);
    }

    /// Resolve a material name, reporting unknown names with a suggestion.
    pub fn material_id(&mut self, name: &Spanned<String>) -> Option<MaterialId> {
        if let Some(i) = self.material_names.get_index_of(&name.node) {
            return Some(i as MaterialId);
        }
        let mut d = Diagnostic::error(format!("unknown material `{}`", name.node))
            .at(name.span, "not declared");
        d = match did_you_mean(&name.node, self.material_names.keys().map(String::as_str)) {
            Some(s) => d.help(format!("did you mean `{s}`?")),
            None => d.help(format!(
                "declare it first: `material {} density .. youngs .. poisson ..`",
                name.node
            )),
        };
        self.diags.push(d);
        None
    }

    pub fn contact_default(&mut self, law: PairLaw, span: Span) {
        if let Some(prev) = &self.default_contact {
            self.diags.push(
                Diagnostic::error("`contact default` is given twice")
                    .at(span, "again here")
                    .also(prev.span, "first here"),
            );
        }
        self.default_contact = Some(law);
    }

    pub fn contact_pair(&mut self, i: MaterialId, j: MaterialId, law: PairLaw, span: Span) {
        if let Some((_, _, prev)) = self
            .contacts
            .iter()
            .find(|(a, b, _)| (a.min(b), a.max(b)) == (&i.min(j), &i.max(j)))
        {
            self.diags.push(
                Diagnostic::error(format!(
                    "the contact law of `{}` and `{}` is given twice",
                    self.materials[i as usize].name, self.materials[j as usize].name
                ))
                .at(span, "again here")
                .also(prev.span, "first here"),
            );
            return;
        }
        self.contacts.push((i, j, law));
    }

    pub fn declare_template(&mut self, name: Spanned<String>, t: Template) {
        if let Some(prev) = self.templates.get(&name.node) {
            self.diags.push(
                Diagnostic::error(format!("template `{}` is declared twice", name.node))
                    .at(name.span, "declared again here")
                    .also(prev.span, "first declared here"),
            );
            return;
        }
        self.templates.insert(name.node, t);
    }

    pub fn template_id(&mut self, name: &Spanned<String>) -> Option<TemplateId> {
        if let Some(i) = self.templates.get_index_of(&name.node) {
            return Some(i as TemplateId);
        }
        let mut d = Diagnostic::error(format!("unknown template `{}`", name.node))
            .at(name.span, "not declared");
        d = match did_you_mean(&name.node, self.templates.keys().map(String::as_str)) {
            Some(s) => d.help(format!("did you mean `{s}`?")),
            None => d.help(format!(
                "declare it first: `template {} sphere diameter .. material ..`",
                name.node
            )),
        };
        self.diags.push(d);
        None
    }

    pub fn declare_wall(&mut self, name: Spanned<String>, w: Wall) {
        if let Some(prev) = self.walls.get(&name.node) {
            self.diags.push(
                Diagnostic::error(format!("wall `{}` is declared twice", name.node))
                    .at(name.span, "declared again here")
                    .also(prev.span, "first declared here"),
            );
            return;
        }
        self.walls.insert(name.node, w);
    }

    /// Resolve a wall name, reporting unknown names with a suggestion.
    pub fn wall_index(&mut self, name: &Spanned<String>) -> Option<usize> {
        if let Some(i) = self.walls.get_index_of(&name.node) {
            return Some(i);
        }
        let mut d = Diagnostic::error(format!("unknown wall `{}`", name.node))
            .at(name.span, "not declared");
        if let Some(s) = did_you_mean(&name.node, self.walls.keys().map(String::as_str)) {
            d = d.help(format!("did you mean `{s}`?"));
        }
        self.diags.push(d);
        None
    }

    /// Whether wall `w` has a shape accepted by `ok`; reports `want` ("a plane") otherwise.
    pub fn wall_is(
        &mut self,
        w: usize,
        ok: impl Fn(&WallShape) -> bool,
        name: &Spanned<String>,
        want: &str,
    ) -> bool {
        if ok(&self.walls[w].shape) {
            return true;
        }
        self.diags.push(
            Diagnostic::error(format!("wall `{}` is not {want}", name.node))
                .at(name.span, format!("expected {want} wall")),
        );
        false
    }

    /// Attach a motion law to wall `w`; a wall may rotate about one axis only.
    pub fn add_motion(&mut self, w: usize, m: Motion, span: Span) {
        let wall = &mut self.walls[w];
        let rotates = |m: &Motion| matches!(m.kind, MotionKind::Rotate { .. });
        if rotates(&m) && wall.motions.iter().any(rotates) {
            self.diags.push(
                Diagnostic::error(format!("wall `{}` already rotates: one rotation per wall", wall.name))
                    .at(span, "second rotation")
                    .help("translations (linear, wiggle) may be added to a rotation, but not a second rotation"),
            );
            return;
        }
        wall.motions.push(m);
    }

    /// Assemble the scene (None if a required piece is missing; reported).
    fn finish(&mut self, deck_path: &str) -> Option<Scene> {
        let main = self.sources.files.first();
        let Some((domain, _)) = self.domain else {
            self.diags.push(
                Diagnostic::error("the deck has no `domain`")
                    .help("add e.g. `domain -0.05 0.05 -0.05 0.05 0 0.2` (bounds in m); particles leaving it are removed"),
            );
            return None;
        };
        let mut contacts = ContactTable::new(self.materials.len());
        for (i, j, law) in &self.contacts {
            contacts.set(*i, *j, law.clone());
        }
        contacts.default = self.default_contact.clone();
        let skin = self.skin.unwrap_or_else(|| {
            0.1 * 2.0
                * self
                    .templates
                    .values()
                    .map(|t| t.radius)
                    .fold(0.0, Real::max)
        });
        let mut scene = Scene {
            title: self.title.clone().unwrap_or_else(|| deck_path.to_string()),
            seed: self.seed.unwrap_or(1),
            domain,
            gravity: self.gravity,
            materials: self
                .materials
                .iter()
                .map(|m| (m.name.clone(), m.clone()))
                .collect(),
            contacts,
            templates: self.templates.clone(),
            walls: self.walls.clone(),
            inserts: self.inserts.clone(),
            dumps: self.dumps.clone(),
            measures: self.measures.clone(),
            stages: self.stages.clone(),
            restart: self.restart.clone(),
            timestep_spec: self
                .timestep
                .map(|t| t.0)
                .unwrap_or(TimestepSpec::Auto { fraction: 0.05 }),
            periodic: self.periodic,
            timestep: 0.0,
            timestep_span: self.timestep.map(|t| t.1),
            skin,
            variables: self
                .vars
                .iter()
                .map(|(k, v)| (k.clone(), v.value))
                .collect(),
            deck_path: deck_path.to_string(),
            deck_text: main.map(|f| f.text.clone()).unwrap_or_default(),
        };
        scene.timestep = match scene.timestep_spec {
            TimestepSpec::Fixed(dt) => dt,
            TimestepSpec::Auto { fraction } => match contact_durations(&scene).first() {
                Some(short) => fraction * short.tn,
                None => {
                    if !self.diags.has_errors() {
                        self.diags.push(Diagnostic::warning(format!(
                        "no contact can occur (no inserted particles with a contact law): `timestep auto` uses {FREE_FLIGHT_STEP} s"
                    )));
                    }
                    FREE_FLIGHT_STEP
                }
            },
        };
        Some(scene)
    }
}

/// Time step of `timestep auto` when no contact can occur, s.
const FREE_FLIGHT_STEP: Real = 1e-5;

/// The contact duration of one pair type that can occur in the scene.
#[derive(Clone, Debug)]
pub struct Duration {
    pub tn: Real,
    /// "template `pom5` / template `pom5`" or "template `pom5` / wall `floor`"
    pub what: String,
}

/// Templates that some insertion places.
pub fn inserted_templates(scene: &Scene) -> Vec<TemplateId> {
    let mut v: Vec<TemplateId> = scene
        .inserts
        .iter()
        .flat_map(|i| i.mix.iter().map(|m| m.0))
        .collect();
    v.sort_unstable();
    v.dedup();
    v
}

/// Whether the deck inserts at most one particle of template `t` (it cannot touch itself).
fn at_most_one(scene: &Scene, t: TemplateId) -> bool {
    let n: usize = scene
        .inserts
        .iter()
        .filter(|i| i.mix.iter().any(|m| m.0 == t))
        .map(|i| match (i.amount, i.mix.len()) {
            (Amount::Count(n), 1) => n,
            _ => 2,
        })
        .sum();
    n <= 1
}

/// Contact durations of all pair types that can touch, shortest first.
pub fn contact_durations(scene: &Scene) -> Vec<Duration> {
    let mats: Vec<_> = scene.materials.values().collect();
    let ts = inserted_templates(scene);
    let tpl: Vec<_> = scene.templates.values().collect();
    let mut out = Vec::new();
    for (k, &i) in ts.iter().enumerate() {
        let ti = tpl[i as usize];
        for &j in &ts[k..] {
            let tj = tpl[j as usize];
            if i == j && at_most_one(scene, i) {
                continue;
            }
            if let Some(law) = scene.contacts.get(ti.material, tj.material) {
                let p = PairParams::derive(
                    law,
                    kappa(mats[ti.material as usize], mats[tj.material as usize]),
                    ti.mass * tj.mass / (ti.mass + tj.mass),
                );
                out.push(Duration {
                    tn: p.tn,
                    what: format!("template `{}` / template `{}`", ti.name, tj.name),
                });
            }
        }
        for w in scene.walls.values() {
            if let Some(law) = scene.contacts.get(ti.material, w.material) {
                let p = PairParams::derive(
                    law,
                    kappa(mats[ti.material as usize], mats[w.material as usize]),
                    ti.mass,
                );
                out.push(Duration {
                    tn: p.tn,
                    what: format!("template `{}` / wall `{}`", ti.name, w.name),
                });
            }
        }
    }
    out.sort_by(|a, b| a.tn.total_cmp(&b.tn));
    out
}

/// The largest time step accepted, as a fraction of the shortest contact duration: the
/// stability limit of velocity Verlet is 0.59-0.64 t_n (tests/stress.rs), and below t_n/10
/// overlaps and bulk angles are resolved. A single impact's restitution is not: it errs by
/// up to 2.8 % at some fractions (t_n/13, 1.9 % at t_n/20, the default of `timestep auto`,
/// the same in LIGGGHTS) and needs t_n/40 for 1 % (benches/README.md, run time against error).
pub const MAX_STEP_FRACTION: Real = 0.1;

/// Engine memory per sphere (state, neighbour-list slots with contact history, wall history,
/// cross-zone buffer), bytes: the estimate `check` prints and the memory check uses. Measured:
/// 814 B of peak RSS per sphere for a 100,000-sphere pour, fixed process size included; a
/// settled bed adds about 80 B (README.md, Benchmarks).
pub const BYTES_PER_PARTICLE: usize = 900;

/// Most particles one insert may ask for. Far more than a run can integrate, and insertion
/// allocates for all of them up front: a huge count must be an error, not an abort.
pub const MAX_INSERT_PARTICLES: Real = 1e8;

/// Checks that need the whole scene. Returns (errors, warnings).
fn validate(scene: &Scene, check_pairs: bool) -> (Diagnostics, Diagnostics) {
    let mut errors = Diagnostics::default();
    let mut warnings = Diagnostics::default();
    let ts = inserted_templates(scene);
    let tpl: Vec<_> = scene.templates.values().collect();
    let mats: Vec<_> = scene.materials.values().collect();
    let insert_of = |t: TemplateId| {
        scene
            .inserts
            .iter()
            .find(|i| i.mix.iter().any(|m| m.0 == t))
            .map(|i| i.span)
    };
    let missing = |a: MaterialId, b: MaterialId| {
        format!(
            "add `contact {} {} kn .. en .. mu ..`, or a `contact default kn .. en .. mu ..` line for every pair without one",
            mats[a as usize].name, mats[b as usize].name
        )
    };
    for (k, &i) in ts.iter().enumerate() {
        let ti = tpl[i as usize];
        for &j in &ts[k..] {
            let tj = tpl[j as usize];
            if !check_pairs || (i == j && at_most_one(scene, i)) {
                continue;
            }
            if scene.contacts.get(ti.material, tj.material).is_none() {
                errors.push(
                    Diagnostic::error(format!(
                        "no contact law for materials `{}` and `{}`: templates `{}` and `{}` are both inserted and can touch",
                        mats[ti.material as usize].name, mats[tj.material as usize].name, ti.name, tj.name
                    ))
                    .at(insert_of(j).unwrap_or(tj.span), "inserted here")
                    .help(missing(ti.material, tj.material)),
                );
            }
        }
        for w in scene.walls.values() {
            if check_pairs && scene.contacts.get(ti.material, w.material).is_none() {
                errors.push(
                    Diagnostic::error(format!(
                        "no contact law for materials `{}` and `{}`: template `{}` can touch wall `{}`",
                        mats[ti.material as usize].name, mats[w.material as usize].name, ti.name, w.name
                    ))
                    .at(w.span, "this wall")
                    .also(insert_of(i).unwrap_or(ti.span), "particles inserted here")
                    .help(missing(ti.material, w.material)),
                );
            }
        }
    }
    if let (TimestepSpec::Fixed(dt), Some(short)) =
        (scene.timestep_spec, contact_durations(scene).first())
    {
        let safe = MAX_STEP_FRACTION * short.tn;
        let span = scene.timestep_span;
        if dt > safe {
            let mut d = Diagnostic::error(format!(
                "time step {dt:.4e} s is above the stability limit: the largest safe step is t_n/10 = {safe:.4e} s (t_n = {:.4e} s for {})",
                short.tn, short.what
            ))
            .help(format!("use `timestep {safe:.3e}` or less, or `timestep auto` (t_n/20 = {:.4e} s)", short.tn / 20.0));
            if let Some(s) = span {
                d = d.at(s, format!("{:.2} t_n", dt / short.tn));
            }
            errors.push(d);
        } else if dt > short.tn / 20.0 {
            let mut d = Diagnostic::warning(format!(
                "time step {dt:.4e} s is {:.3} t_n (t_n = {:.4e} s for {}); the study uses t_n/20 or less",
                dt / short.tn,
                short.tn,
                short.what
            ));
            if let Some(s) = span {
                d = d.at(s, "coarse time step");
            }
            warnings.push(d);
        }
    }
    if !scene.stages.iter().any(Stage::is_run) {
        warnings.push(Diagnostic::warning(
            "the deck has no `run` command: nothing will be simulated",
        ));
    }
    if let Some(d) = crate::engine::periodic::check(scene) {
        errors.push(d);
    }
    let mut total = 0.0;
    for ins in &scene.inserts {
        let requested = match ins.amount {
            Amount::Count(n) => n as Real,
            Amount::Mass(m) => ins
                .mix
                .iter()
                .map(|&(t, f)| f * m / tpl[t as usize].mass)
                .sum(),
        };
        if requested > MAX_INSERT_PARTICLES {
            errors.push(
                Diagnostic::error(format!(
                    "insert `{}` asks for {requested:.3e} particles, more than the limit of {MAX_INSERT_PARTICLES:.0e}",
                    ins.name
                ))
                .at(ins.span, "too many particles")
                .help("ask for fewer particles (a smaller `count` or `mass`)"),
            );
        }
        total += requested;
        if let Amount::Count(0) = ins.amount {
            warnings.push(
                Diagnostic::warning(format!("insert `{}` places no particles", ins.name))
                    .at(ins.span, "count 0"),
            );
        }
    }
    let need = total * BYTES_PER_PARTICLE as Real;
    if let Some(avail) = available_memory()
        && need > avail
        && total <= MAX_INSERT_PARTICLES
    {
        errors.push(
            Diagnostic::error(format!(
                "the deck asks for {total:.3e} particles: about {:.1} GiB of engine memory ({BYTES_PER_PARTICLE} bytes per particle), but only {:.1} GiB are available",
                need / GIB,
                avail / GIB
            ))
            .help("ask for fewer particles, or run on a machine with more memory"),
        );
    }
    if let Some(r) = &scene.restart
        && let Some(d) = scene.dumps.iter().find(|d| d.file == r.file)
    {
        errors.push(
            Diagnostic::error(format!(
                "the checkpoint file `{}` is also the file of dump `{}`",
                r.file, d.name
            ))
            .at(r.span, "checkpoint written here")
            .also(d.span, "dump written here")
            .help("give the restart another `file NAME`"),
        );
    }
    (errors, warnings)
}

const GIB: Real = 1024.0 * 1024.0 * 1024.0;

/// Memory the system can give this process now (Linux `MemAvailable`), bytes.
fn available_memory() -> Option<Real> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = info.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: Real = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024.0)
}

/// Derive per-pair constants and feature switches for a scene.
pub fn plan_of(scene: &Scene) -> Plan {
    let n_types = scene.templates.len();
    let n_walls = scene.walls.len();
    let mats: Vec<_> = scene.materials.values().collect();
    let mut pair = vec![None; n_types * n_types];
    let mut wall = vec![None; n_types * n_walls];
    let mut tn_min = f64::INFINITY;
    for (i, ti) in scene.templates.values().enumerate() {
        for (j, tj) in scene.templates.values().enumerate() {
            if let Some(law) = scene.contacts.get(ti.material, tj.material) {
                let meff = ti.mass * tj.mass / (ti.mass + tj.mass);
                let k = kappa(mats[ti.material as usize], mats[tj.material as usize]);
                let p = PairParams::derive(law, k, meff);
                tn_min = tn_min.min(p.tn);
                pair[i * n_types + j] = Some(p);
            }
        }
        for (w, wl) in scene.walls.values().enumerate() {
            if let Some(law) = scene.contacts.get(ti.material, wl.material) {
                let k = kappa(mats[ti.material as usize], mats[wl.material as usize]);
                let p = PairParams::derive(law, k, ti.mass);
                tn_min = tn_min.min(p.tn);
                wall[i * n_walls + w] = Some(p);
            }
        }
    }
    let all = || pair.iter().chain(wall.iter()).flatten();
    let rolling = all().any(|p| p.muroll > 0.0);
    let tangential = all().any(|p| p.mu > 0.0);
    let mut notes = Vec::new();
    notes.push(format!(
        "tangential spring with history: {}",
        if tangential {
            "on"
        } else {
            "off, no pair sets mu > 0"
        }
    ));
    notes.push(format!(
        "rolling friction (constant directional torque): {}",
        if rolling {
            "on"
        } else {
            "off, no pair sets muroll > 0"
        }
    ));
    let moving: Vec<&str> = scene
        .walls
        .values()
        .filter(|w| !w.motions.is_empty())
        .map(|w| w.name.as_str())
        .collect();
    notes.push(match (scene.walls.len() - moving.len(), moving.len()) {
        (_, 0) => format!(
            "walls: {} static (no pose evaluation per step)",
            scene.walls.len()
        ),
        (st, _) => format!(
            "walls: {st} static, moving: {} (pose and surface velocity each step)",
            moving.join(", ")
        ),
    });
    // As the engine's `WallLanes` decides: facets (mesh walls have none of their own), every
    // one a plane (a box is six) or a cylinder.
    let facet_walls = (scene.walls.values())
        .filter(|w| !matches!(w.shape, WallShape::Mesh { .. }))
        .count();
    if facet_walls > 0 {
        let s = if facet_walls == 1 { "" } else { "s" };
        notes.push(format!(
            "wall test: particles four at a time against {facet_walls} wall{s} (planes, boxes, cylinders); a particle away from all of them skips the wall loop"
        ));
    }
    let axes: Vec<&str> = ["x", "y", "z"]
        .into_iter()
        .zip(scene.periodic)
        .filter(|a| a.1)
        .map(|a| a.0)
        .collect();
    notes.push(if axes.is_empty() {
        "periodic boundaries: none".to_string()
    } else {
        format!(
            "periodic boundaries: {} (minimum-image contacts, wrapping positions)",
            axes.join(" ")
        )
    });
    // The first pair's constants, where every pair has a law and is `alike` it.
    let first_if = |alike: fn(&PairParams, &PairParams) -> bool| {
        let first = pair.first().copied().flatten()?;
        (pair.iter())
            .all(|q| q.as_ref().is_some_and(|q| alike(q, &first)))
            .then_some(first)
    };
    let uniform_pair = first_if(PartialEq::eq);
    let shared_pair = first_if(PairParams::differs_only_by_mass).filter(|_| uniform_pair.is_none());
    notes.push(match (uniform_pair, shared_pair) {
        (Some(_), _) => {
            "pair constants: one set for every template pair (broadcast in the pair kernel)"
                .to_string()
        }
        (None, Some(_)) => "pair constants: one law for every template pair but gamma_n and k_t, \
             which follow m_eff (broadcast in the pair kernel; those two from a table, per contact)"
            .to_string(),
        (None, None) => "pair constants: per template pair (from a table, per contact)".to_string(),
    });
    let clumps = scene.has_clumps();
    notes.push(if clumps {
        "clumps: on, rigid multi-sphere bodies (contacts between member spheres of different bodies)".to_string()
    } else {
        "clumps: off, sphere-only kernel (no body indirection)".to_string()
    });
    let uniform_sphere = match scene.templates.values().collect::<Vec<_>>()[..] {
        [t] if t.clump.is_none() => Some(OneSize {
            radius: t.radius,
            mass: t.mass,
            inv_mass: 1.0 / t.mass,
            inv_inertia: 1.0 / t.inertia,
        }),
        _ => None,
    };
    notes.push(match uniform_sphere {
        Some(_) => "sphere size: one template, one size (radius, mass and inertia broadcast, not loaded per particle)"
            .to_string(),
        None => "sphere size: per particle (loaded per contact and particle)".to_string(),
    });
    Plan {
        rolling,
        tangential,
        clumps,
        n_types,
        pair,
        uniform_pair,
        shared_pair,
        uniform_sphere,
        n_walls,
        wall,
        tn_min,
        dt: scene.timestep,
        notes,
    }
}
