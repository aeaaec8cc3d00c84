//! The validated simulation graph: everything a run needs, typed, in SI units, with names
//! resolved to ids. Built from a deck by `scene::build`; immutable afterwards.

pub mod args;
pub mod build;
pub mod check;
pub mod clump;
pub mod contact;
pub mod motion;
pub mod plan;
pub mod registry;
pub mod stl;

use crate::deck::source::Span;
use crate::math::{Real, Vec3};
use indexmap::IndexMap;

pub use contact::{ContactTable, PairLaw, PairParams};

/// Index into [`Scene::materials`].
pub type MaterialId = u16;
/// Index into [`Scene::templates`].
pub type TemplateId = u16;

/// Axis-aligned box.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aabb {
    pub lo: Vec3,
    pub hi: Vec3,
}

/// Bulk material properties.
#[derive(Clone, Debug)]
pub struct Material {
    pub name: String,
    /// kg/m3
    pub density: Real,
    /// Young's modulus, Pa
    pub youngs: Real,
    /// Poisson's ratio
    pub poisson: Real,
    pub span: Span,
}

impl Material {
    /// Shear modulus G = E / (2 + 2 nu).
    pub fn shear_modulus(&self) -> Real {
        self.youngs / (2.0 + 2.0 * self.poisson)
    }
}

/// A particle template: a sphere, or a clump (rigid cluster of spheres) when `clump` is set.
#[derive(Clone, Debug)]
pub struct Template {
    pub name: String,
    /// Sphere radius; for a clump the radius of its bounding sphere about the centre of mass.
    pub radius: Real,
    pub material: MaterialId,
    /// kg, from the material density (a clump's: the body mass, which the pair constants use)
    pub mass: Real,
    /// Moment of inertia of the solid sphere, 2/5 m r^2; for a clump its smallest principal
    /// moment (the conservative choice for the rolling-torque cap).
    pub inertia: Real,
    pub clump: Option<std::sync::Arc<Clump>>,
    pub span: Span,
}

/// A multi-sphere body in its principal frame (centre of mass at the origin, x along the
/// smallest principal moment), already scaled.
#[derive(Clone, Debug)]
pub struct Clump {
    pub members: Vec<clump::Member>,
    /// Each member's share of the body mass, by volume fraction r^3 / sum r^3 (kg): what the
    /// measures see as a member's mass. Dynamics use the body mass and inertia only.
    pub member_mass: Vec<Real>,
    /// Principal moments (ascending), kg m2.
    pub moments: [Real; 3],
    /// Scale factor applied to the template's spheres.
    pub scale: Real,
    /// Mass properties of the scaled union (for `demdeck check`).
    pub props: clump::MassProps,
}

/// Which side of a cylinder wall the particles are on.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    Inside,
    Outside,
}

/// Wall geometry.
#[derive(Clone, Debug)]
pub enum WallShape {
    /// Infinite plane through `point`; particles live on the side `normal` points to.
    Plane { point: Vec3, normal: Vec3 },
    /// Finite cylinder (no caps) along coordinate `axis` (0 = x, 1 = y, 2 = z), centre of
    /// its cross-section at `center` (the axis coordinate of `center` is ignored), extent
    /// `lo..hi` along the axis.
    Cylinder {
        axis: usize,
        center: Vec3,
        radius: Real,
        lo: Real,
        hi: Real,
        side: Side,
    },
    /// Closed box; particles inside.
    Box(Aabb),
    /// Triangle mesh (STL file or generated screen), in deck coordinates after its
    /// transform; touched from either side. `file` names its source for reports.
    Mesh {
        mesh: std::sync::Arc<stl::Mesh>,
        file: String,
    },
}

/// A wall and its material.
#[derive(Clone, Debug)]
pub struct Wall {
    pub name: String,
    pub shape: WallShape,
    pub material: MaterialId,
    /// Superposed motion laws (empty: static).
    pub motions: Vec<motion::Motion>,
    pub span: Span,
}

/// Where an insertion places particles.
#[derive(Clone, Debug)]
pub enum Region {
    Box(Aabb),
    /// Cylinder along coordinate `axis`, cross-section centre `center`, extent `lo..hi`.
    Cylinder {
        axis: usize,
        center: Vec3,
        radius: Real,
        lo: Real,
        hi: Real,
    },
    /// Exactly one particle with its centre here (`insert NAME at X Y Z ...`).
    Point(Vec3),
}

/// How much an insertion places.
#[derive(Clone, Copy, Debug)]
pub enum Amount {
    Count(usize),
    /// Total mass, kg.
    Mass(Real),
}

/// Random non-overlapping placement of a template mix in a region.
#[derive(Clone, Debug)]
pub struct Insert {
    pub name: String,
    pub region: Region,
    /// Templates with mass fractions (summing to 1).
    pub mix: Vec<(TemplateId, Real)>,
    pub amount: Amount,
    /// Initial velocity of the inserted particles, m/s.
    pub velocity: Vec3,
    pub span: Span,
}

/// Fields a dump can write.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DumpField {
    Id,
    Position,
    Velocity,
    AngularVelocity,
    Radius,
    Template,
    Force,
}

impl DumpField {
    pub const ALL: [(DumpField, &'static str); 7] = [
        (DumpField::Id, "id"),
        (DumpField::Position, "position"),
        (DumpField::Velocity, "velocity"),
        (DumpField::AngularVelocity, "omega"),
        (DumpField::Radius, "radius"),
        (DumpField::Template, "template"),
        (DumpField::Force, "force"),
    ];
    pub fn name(self) -> &'static str {
        DumpField::ALL
            .iter()
            .find(|(f, _)| *f == self)
            .map(|(_, n)| *n)
            .unwrap_or("?")
    }
}

/// A periodic HDF5 dump.
#[derive(Clone, Debug)]
pub struct Dump {
    pub name: String,
    /// Seconds of simulated time between frames.
    pub every: Real,
    pub fields: Vec<DumpField>,
    /// File name relative to the output folder.
    pub file: String,
    pub span: Span,
}

/// What a measure samples.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum MeasureKind {
    /// Total kinetic energy (translation + rotation), J.
    Kinetic,
    /// Largest overlap divided by the smaller diameter of the pair, -.
    MaxOverlap,
    /// Number of touching contacts (particle-particle + particle-wall).
    Contacts,
    /// Rebound / impact normal velocity ratio of particle 0 at its first wall impact.
    Rebound,
    /// Static angle of repose of a heap around the vertical axis through `center` (whose
    /// height is the heap's base), deg; see `measure::repose`.
    Repose {
        center: Vec3,
        sectors: usize,
        fit: (Real, Real),
    },
    /// Dynamic angle of repose in the cylinder wall `wall`, deg; see `measure::drum`
    /// (`margin`: surface points closer than this to the wall are left out, m).
    Drum { wall: usize, margin: Real },
    /// "Top" and "Bottom" bed heights above the plane wall `plate` (at its current
    /// position), m; see `measure::bed_height`.
    Bed { plate: usize, count: usize },
    /// Mass fraction above the plane or mesh wall `screen` (at its current position; a
    /// mesh's plane passes through its vertices' centroid), relative to the mass present at
    /// the first sample.
    Retained { screen: usize },
}

/// A measure and its sampling schedule.
#[derive(Clone, Debug)]
pub struct Measure {
    pub name: String,
    pub kind: MeasureKind,
    /// Seconds between samples; `None`: one sample at the end of the run.
    pub every: Option<Real>,
    /// No samples before this time, s.
    pub from: Real,
    pub span: Span,
}

/// One stage of the run, in deck order.
#[derive(Clone, Debug)]
pub enum Stage {
    /// Perform an insertion (index into [`Scene::inserts`]).
    Insert(usize),
    /// Remove a wall (index into [`Scene::walls`]) from here on, e.g. a retaining plate.
    RemoveWall(usize),
    /// Gravity from here on, m/s2 (`gravity` given after a run: a settled bed tilted).
    Gravity(Vec3),
    /// Integrate for a fixed simulated time, s.
    Run { duration: Real, span: Span },
    /// Integrate until the kinetic energy stays below `kinetic` (J) for `hold` seconds, or
    /// `max` seconds have passed.
    RunUntilRest {
        kinetic: Option<Real>,
        hold: Real,
        max: Real,
        span: Span,
    },
}

impl Stage {
    /// Whether the stage integrates (a `run`).
    pub fn is_run(&self) -> bool {
        matches!(self, Stage::Run { .. } | Stage::RunUntilRest { .. })
    }
}

/// `restart every DT [file NAME]`: a checkpoint to continue the run from.
#[derive(Clone, Debug)]
pub struct Restart {
    /// Seconds of simulated time between checkpoints.
    pub every: Real,
    /// File name relative to the output folder (the latest checkpoint replaces the last).
    pub file: String,
    pub span: Span,
}

/// How the time step is chosen.
#[derive(Clone, Copy, Debug)]
pub enum TimestepSpec {
    /// A fraction of the smallest contact duration t_n.
    Auto {
        fraction: Real,
    },
    Fixed(Real),
}

/// The validated scene.
#[derive(Clone, Debug)]
pub struct Scene {
    pub title: String,
    pub seed: u64,
    pub domain: Aabb,
    pub gravity: Vec3,
    pub materials: IndexMap<String, Material>,
    pub contacts: ContactTable,
    pub templates: IndexMap<String, Template>,
    pub walls: IndexMap<String, Wall>,
    pub inserts: Vec<Insert>,
    pub dumps: Vec<Dump>,
    pub measures: Vec<Measure>,
    pub stages: Vec<Stage>,
    pub restart: Option<Restart>,
    pub timestep_spec: TimestepSpec,
    /// Periodic boundaries along x, y, z (the domain's extent is the period).
    pub periodic: [bool; 3],
    /// The resolved time step, s.
    pub timestep: Real,
    /// Where the deck set the time step, if it did.
    pub timestep_span: Option<Span>,
    /// Verlet skin, m.
    pub skin: Real,
    /// Deck variables after overrides, in deck order (name -> SI value).
    pub variables: IndexMap<String, Real>,
    /// The deck's path and full text (stored in dumps for provenance).
    pub deck_path: String,
    pub deck_text: String,
}

impl Scene {
    /// Whether any template is a clump (then the engine runs rigid bodies).
    pub fn has_clumps(&self) -> bool {
        self.templates.values().any(|t| t.clump.is_some())
    }

    /// The gravity in effect at the start of stage `stage`: the last `gravity` stage before
    /// it, else the deck's first.
    pub fn gravity_at(&self, stage: usize) -> Vec3 {
        (self.stages[..stage.min(self.stages.len())].iter())
            .rev()
            .find_map(|s| match s {
                Stage::Gravity(g) => Some(*g),
                _ => None,
            })
            .unwrap_or(self.gravity)
    }

    /// Largest contact sphere radius (a sphere template, or a clump's member sphere), m:
    /// contacts are detected sphere to sphere, so this sizes the neighbour cells.
    pub fn max_radius(&self) -> Real {
        self.sphere_radii().fold(0.0, Real::max)
    }

    /// The smallest sphere radius of any template (clumps: their member spheres), m.
    pub fn min_radius(&self) -> Real {
        self.sphere_radii().fold(Real::INFINITY, Real::min)
    }

    /// Every template's sphere radii (a clump's: its members').
    fn sphere_radii(&self) -> impl Iterator<Item = Real> + '_ {
        self.templates.values().flat_map(|t| match &t.clump {
            Some(c) => c.members.iter().map(|m| m.radius).collect(),
            None => vec![t.radius],
        })
    }
}

/// Read a deck file, apply `--set NAME=VALUE` overrides and build the validated scene.
/// The returned SourceMap renders the diagnostics.
pub fn load(
    path: &std::path::Path,
    sets: &[String],
) -> (
    crate::deck::SourceMap,
    Result<build::Built, crate::deck::Diagnostics>,
) {
    use crate::deck::{Diagnostic, Diagnostics, Spanned};
    let mut sources = crate::deck::SourceMap::default();
    let deck = match crate::deck::load(path, &mut sources) {
        Ok(d) => d,
        Err(e) => return (sources, Err(e)),
    };
    let mut errors = Diagnostics::default();
    let mut overrides = Vec::new();
    for s in sets {
        let Some((name, value)) = s.split_once('=') else {
            errors.push(Diagnostic::error(format!(
                "--set `{s}`: expected NAME=VALUE, e.g. --set mu=0.3"
            )));
            continue;
        };
        let label = format!("--set {name}");
        match crate::deck::parse_value(&label, value, &mut sources) {
            Ok(tok) => {
                let span = tok.span;
                overrides.push((Spanned::new(name.trim().to_string(), span), tok));
            }
            Err(e) => errors.extend(e),
        }
    }
    if errors.has_errors() {
        return (sources, Err(errors));
    }
    let built = build::from_deck(&deck, &sources, &path.display().to_string(), overrides);
    (sources, built)
}
