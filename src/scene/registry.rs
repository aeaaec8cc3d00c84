//! The deck command table: name, help text (syntax, example, defaults) and builder. The
//! single dispatch point: it also drives `demdeck help` and "did you mean".

use super::args::Args;
use super::build::Builder;
use super::contact::PairLaw;
use super::{
    Aabb, Amount, Dump, DumpField, Insert, Material, Measure, MeasureKind, Region, Restart, Side,
    Stage, Template, TimestepSpec, Wall, WallShape,
};
use crate::deck::ast::Command;
use crate::deck::diagnostic::Diagnostic;
use crate::deck::source::Spanned;
use crate::deck::units::Dim;
use crate::math::{Real, Vec3, vec3};

/// One deck command.
pub struct CommandSpec {
    pub name: &'static str,
    pub summary: &'static str,
    pub syntax: &'static str,
    pub example: &'static str,
    pub defaults: &'static str,
    pub build: fn(&mut Builder, &Command),
}

impl CommandSpec {
    /// The help page printed by `demdeck help NAME`.
    pub fn help(&self) -> String {
        format!(
            "{} - {}\n\nSyntax:\n  {}\n\nExample:\n  {}\n\nDefaults:\n  {}\n",
            self.name,
            self.summary,
            self.syntax.replace('\n', "\n  "),
            self.example.replace('\n', "\n  "),
            self.defaults.replace('\n', "\n  ")
        )
    }
}

/// Look up a command by name.
pub fn find(name: &str) -> Option<&'static CommandSpec> {
    COMMANDS.iter().find(|c| c.name == name)
}

/// All commands, in the order a deck usually uses them.
pub static COMMANDS: &[CommandSpec] = &[
    CommandSpec {
        name: "title",
        summary: "a one-line description of the experiment, stored in dumps and summary.json",
        syntax: "title WORDS... | title \"TEXT\"",
        example: "title \"5 mm POM dropped on steel\"",
        defaults: "the deck's file name",
        build: build_title,
    },
    CommandSpec {
        name: "seed",
        summary: "seed of every random choice (insertion); same deck + seed = same numbers",
        syntax: "seed N",
        example: "seed 42",
        defaults: "seed 1",
        build: build_seed,
    },
    CommandSpec {
        name: "variable",
        summary: "define a named value, used as ${NAME} or in ${expressions}; `--set NAME=VALUE` overrides it",
        syntax: "variable NAME VALUE        (VALUE: a number with optional unit, or ${expression})",
        example: "variable d 5 mm\nvariable r ${d/2}\ntemplate p sphere diameter ${d} material pom",
        defaults: "none; a variable must be defined before use",
        build: build_variable,
    },
    CommandSpec {
        name: "include",
        summary: "read another deck file here (path relative to the including deck)",
        syntax: "include FILE",
        example: "include materials.deck",
        defaults: "-",
        build: |_, _| {},
    },
    CommandSpec {
        name: "domain",
        summary: "the simulation box; particles leaving it are removed and counted as lost",
        syntax: "domain XLO XHI YLO YHI ZLO ZHI",
        example: "domain -50 50 -50 50 0 200 mm   (the unit applies to the number it follows; bare numbers are metres)\ndomain -0.05 0.05 -0.05 0.05 0 0.2",
        defaults: "required",
        build: build_domain,
    },
    CommandSpec {
        name: "gravity",
        summary: "gravitational acceleration vector; given after a `run`, from there on (a bed tilted)",
        syntax: "gravity GX GY GZ",
        example: "gravity 0 0 -9.81\nrun 0.5 s\ngravity 4.905 0 -8.496",
        defaults: "gravity 0 0 -9.81 (m/s2)",
        build: build_gravity,
    },
    CommandSpec {
        name: "material",
        summary: "a bulk material: density, Young's modulus, Poisson's ratio",
        syntax: "material NAME density RHO youngs E poisson NU",
        example: "material pom density 1430 kg/m3 youngs 2.84 GPa poisson 0.35",
        defaults: "all three required; poisson in (-1, 0.5)",
        build: build_material,
    },
    CommandSpec {
        name: "contact",
        summary: "contact law of a material pair: linear spring-dashpot (restitution-exact damping), tangential spring with history and Coulomb limit, constant-directional-torque rolling friction",
        syntax: "contact MAT1 MAT2 kn KN en EN mu MU [muroll L] [limit_force on|off] [rolling_force total|elastic] [rolling_cap on|off] [rolling_torsion on|off] [rolling_wall_spin relative|own]\ncontact default kn KN en EN mu MU [muroll L] ...",
        example: "contact pom steel kn 1e5 N/m en 0.80 mu 0.4074 muroll 6.99e-5 m",
        defaults: "muroll 0 (no rolling friction), limit_force off, rolling_force total (the study's |F_n|; `elastic` is LIGGGHTS cdt's k_n delta), rolling_cap on (the torque is capped so that one step cannot reverse the relative rotation; `off` is LIGGGHTS cdt, whose torque then flips every step and makes resting spheres chatter), rolling_torsion on (the torque opposes the whole relative rotation w_rel, as the study's M = -mu_roll |F_n| w_rel/|w_rel|; `off` removes its part along the contact normal, as LIGGGHTS cdt), rolling_wall_spin relative (at a wall the torque opposes the particle's spin relative to the wall's; `own`, LIGGGHTS cdt, opposes the particle's own spin: they differ at rotating walls only).\nA material pair with no `contact` line uses `contact default` if given; without one, a pair that can touch is an error.",
        build: build_contact,
    },
    CommandSpec {
        name: "template",
        summary: "a particle template: a sphere of a material, or a clump (rigid cluster of spheres)",
        syntax: "template NAME sphere diameter D material MAT    (or radius R)\ntemplate NAME clump file PATH [scale S | diameter D | minor D] material MAT\ntemplate NAME clump spheres X Y Z R [X Y Z R ...] [scale S | diameter D | minor D] material MAT",
        example: "template pom5 sphere diameter 5 mm material pom\ntemplate g45 clump file templates/gravel10.txt minor 4.5 mm material gravel",
        defaults: "clump: PATH relative to the deck's folder (format: src/scene/clump.rs, `# units mm` then `x y z r` per line); inline spheres in deck lengths (bare numbers are metres).\nSize: scale S multiplies the spheres (default 1); diameter D scales to volume-equivalent diameter D; minor D scales the minor axis (the shortest principal extent) to D, the study's size classes.\nMass, centre of mass and principal inertia of the union of the spheres (overlaps counted once) with relative bound 1e-4; the template is moved to its principal frame.",
        build: build_template,
    },
    CommandSpec {
        name: "wall",
        summary: "a wall: infinite plane, finite cylinder, closed box, triangle mesh (STL file) or wire screen; `motion` moves it",
        syntax: "wall NAME plane point X Y Z normal NX NY NZ material MAT\nwall NAME cylinder axis x|y|z center C1 C2 radius R extent LO HI [side inside|outside] material MAT\nwall NAME box XLO XHI YLO YHI ZLO ZHI material MAT\nwall NAME mesh file PATH [scale S] [translate X Y Z] [rotate axis x|y|z angle A] material MAT\nwall NAME screen aperture A wire W [thickness T] region X0 X1 Y0 Y1 height Z material MAT\n(cylinder centre: the two other coordinates in x, y, z order; extent: along the axis)",
        example: "wall floor plane point 0 0 0 normal 0 0 1 material steel\nwall cup cylinder axis z center 0 0 radius 35 mm extent 0 150 mm side inside material acrylic",
        defaults: "cylinder side inside; a plane's particles are on the side its normal points to.\nmesh: PATH is an ASCII or binary STL relative to the deck's folder; scale 1, no translation or rotation; applied as scale, then rotate (about the origin), then translate. Mesh contacts are two-sided.\nscreen: square apertures A with wires of rectangular section W x T (T = W by default) over the floor X0..X1 x Y0..Y1, wires' mid-plane at height Z (top at Z + T/2)",
        build: build_wall,
    },
    CommandSpec {
        name: "motion",
        summary: "prescribed motion of a wall: linear, rotation about an axis, or sinusoidal vibration; several motions on one wall add up",
        syntax: "motion NAME WALL linear velocity VX VY VZ [start T] [stop T]\nmotion NAME WALL rotate axis AX AY AZ point PX PY PZ omega W [start T] [stop T]\nmotion NAME WALL wiggle direction DX DY DZ | stroke ANGLE  amplitude A frequency F [phase sin|one_minus_cos] [start T] [stop T]",
        example: "motion spin drum rotate axis 0 1 0 point 0 0 0 omega 10 rpm\nmotion shake plate wiggle stroke 90 deg amplitude 1.2 mm frequency 54 Hz\nmotion lift cylinder linear velocity 0 0 0.011 start 0.5 s",
        defaults: "start 0, stop never (the wall then stays where the motion left it).\nphase sin: x = A sin(2 pi f t) from the rest position, as LIGGGHTS `move/mesh wiggle`; one_minus_cos: x = A (1 - cos(2 pi f t)), starting at rest.\nstroke ANGLE: direction (cos ANGLE, 0, sin ANGLE), the stroke angle against the horizontal x axis in the x-z plane (90 deg = vertical).\nThe wall's velocity at the contact point enters the contact's relative velocity.",
        build: build_motion,
    },
    CommandSpec {
        name: "periodic",
        summary: "periodic boundaries along domain axes: particles and their contacts wrap around",
        syntax: "periodic x|y|z...",
        example: "periodic x y",
        defaults: "no periodic axis",
        build: build_periodic,
    },
    CommandSpec {
        name: "remove",
        summary: "remove a wall from this point of the run on (e.g. the retaining plate under a screen)",
        syntax: "remove wall NAME",
        example: "run 0.5 s\nremove wall plate\nrun 2 s",
        defaults: "-",
        build: build_remove,
    },
    CommandSpec {
        name: "insert",
        summary: "random non-overlapping placement of particles in a region, from the deck seed",
        syntax: "insert NAME at X Y Z template T [velocity VX VY VZ]     (one particle, exactly there)\ninsert NAME pack region box XLO XHI YLO YHI ZLO ZHI  template T [fraction F] [template T2 fraction F2 ...]  count N | mass M  [velocity VX VY VZ]\ninsert NAME pack region cylinder axis x|y|z center C1 C2 radius R extent LO HI  template T ...  count N | mass M",
        example: "insert bed pack region cylinder axis z center 0 0 radius 34 mm extent 2 mm 140 mm template pom5 mass 0.2 kg",
        defaults: "fraction 1 for a single template (fractions are mass fractions and must sum to 1); velocity 0 0 0",
        build: build_insert,
    },
    CommandSpec {
        name: "timestep",
        summary: "the integration time step",
        syntax: "timestep auto [fraction F] | timestep DT",
        example: "timestep auto fraction 0.05\ntimestep 2 us",
        defaults: "timestep auto fraction 0.05 (t_n/20, the study's choice). An explicit DT above t_n/10 of the stiffest/lightest contact is refused; above t_n/20 gives a warning.",
        build: build_timestep,
    },
    CommandSpec {
        name: "skin",
        summary: "Verlet neighbour-list skin distance",
        syntax: "skin DISTANCE",
        example: "skin 0.7 mm",
        defaults: "10 % of the largest template diameter",
        build: build_skin,
    },
    CommandSpec {
        name: "dump",
        summary: "write particle frames to an HDF5 file (with an XDMF sidecar for ParaView)",
        syntax: "dump NAME hdf5 every DT [file PATH] [fields F...]   (fields: id position velocity omega radius template force)",
        example: "dump pile hdf5 every 10 ms fields position velocity radius",
        defaults: "file NAME.h5 in the output folder; fields id position velocity omega radius template",
        build: build_dump,
    },
    CommandSpec {
        name: "measure",
        summary: "a measured quantity, sampled on a schedule into summary.json",
        syntax: "measure NAME kinetic|overlap|contacts|rebound [every DT] [from T]\nmeasure NAME repose [center X Y Z] [sectors N] [fit F0 F1] [every DT] [from T]\nmeasure NAME drum wall CYLINDER [margin M] [every DT] [from T]\nmeasure NAME bed plate PLANE [count N] [every DT] [from T]\nmeasure NAME retained screen PLANE|MESH [every DT] [from T]",
        example: "measure e rebound\nmeasure pile repose center 0 0 0\nmeasure angle drum wall drum from 1 s every 0.1 s\nmeasure height bed plate plate from 1 s every 1 ms\nmeasure sieve retained screen screen every 10 ms",
        defaults: "every 1 ms, from 0; repose without `every`: once, at the end of the run.\nAlways measured as well: kinetic_energy, max_overlap_ratio, contacts.\nrebound: normal velocity after / before the first wall impact of particle 0 (watched every step).\nrepose: surface particles in `sectors` (8) angular sectors around the vertical axis through `center` (its height is the base); a line fit of surface height against radius between `fit` (0.2 0.8) of the pile radius; value = mean over sectors, std = spread over sectors.\ndrum: line fit of the free surface (highest particle per bin of one radius, bins with 3 or more particles, leaving out points closer than `margin` (0) to the wall) in the cylinder's cross-section; value = mean over samples, std = their spread.\nbed: NAME_top = mean top (z + r) of the `count` (5) highest particles above the plate, NAME_bottom = mean gap under the `count` lowest; means over samples.\nretained: mass fraction with centres above the plane (a mesh or screen: the plane through its vertices' centroid, e.g. a screen's wire mid-plane), relative to the mass at the first sample; value = the last sample, the curve is the series.\nA PNG plot of each series with two or more samples is written to the output folder.",
        build: build_measure,
    },
    CommandSpec {
        name: "restart",
        summary: "write a checkpoint during the run; `demdeck run DECK --restart FILE` continues from it with bit-identical results",
        syntax: "restart every DT [file NAME]",
        example: "restart every 0.5 s\nrestart every 100 ms file settle.ckpt",
        defaults: "file restart.ckpt in the output folder. A checkpoint is written every DT of simulated time during `run` stages (to NAME.tmp, then renamed: a killed run never leaves half a checkpoint; each replaces the last) and when the run is interrupted with Ctrl-C.\nThe restarted run needs the same deck and `--set` values up to and including the stage the checkpoint was taken in (else it is refused; later stages may differ: the continued run then gives that deck's own numbers) and the same output folder: its dumps are rewritten with the frames written up to the checkpoint, then continued.",
        build: build_restart,
    },
    CommandSpec {
        name: "run",
        summary: "integrate for a time, or until the particles are at rest",
        syntax: "run DURATION\nrun until rest [kinetic E] [hold T] max DURATION",
        example: "run 0.5 s\nrun until rest kinetic 1e-7 J max 3 s",
        defaults: "kinetic: total mass x 0.5 x (1 mm/s)^2 (a mean speed of 1 mm/s); hold 0.05 s (the energy must stay below for that long)",
        build: build_run,
    },
];

fn build_title(b: &mut Builder, c: &Command) {
    let words: Vec<String> = c
        .args
        .iter()
        .map(|t| {
            b.sources.get(t.span.file).text[t.span.start..t.span.end]
                .trim_matches('"')
                .to_string()
        })
        .collect();
    b.title = Some(words.join(" "));
}

fn build_seed(b: &mut Builder, c: &Command) {
    let (vars, diags) = (&b.vars, &mut b.diags);
    let mut a = Args::new(c, vars, diags);
    if let Some(s) = a.integer("the seed") {
        b.seed = Some(s);
    }
    a.finish();
}

fn build_variable(b: &mut Builder, c: &Command) {
    b.define_variable(c);
}

fn build_domain(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let bounds = aabb(&mut a, "domain");
    a.finish();
    if let Some(bx) = bounds {
        b.domain = Some((bx, c.span));
    }
}

/// Six lengths XLO XHI YLO YHI ZLO ZHI, each LO < HI.
fn aabb(a: &mut Args, what: &str) -> Option<Aabb> {
    let mut v = [0.0; 6];
    let mut ok = true;
    let names = ["XLO", "XHI", "YLO", "YHI", "ZLO", "ZHI"];
    for (i, n) in names.iter().enumerate() {
        match a.quantity(Dim::LENGTH, &format!("{what} {n}")) {
            Some(x) => v[i] = x,
            None => return None,
        }
    }
    for k in 0..3 {
        if v[2 * k] >= v[2 * k + 1] {
            ok = false;
        }
    }
    if !ok {
        a.diags.push(
            Diagnostic::error(format!(
                "{what}: each lower bound must be below its upper bound"
            ))
            .at(a.cmd.span, "bounds in order XLO XHI YLO YHI ZLO ZHI"),
        );
        return None;
    }
    Some(Aabb {
        lo: vec3(v[0], v[2], v[4]),
        hi: vec3(v[1], v[3], v[5]),
    })
}

fn build_gravity(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let g = a.vec3(Dim::ACCELERATION, "gravity");
    a.finish();
    // After a run it is a stage, as LIGGGHTS's `unfix` and `fix gravity` between runs.
    let after_run = b.stages.iter().any(Stage::is_run);
    match g {
        Some(g) if after_run => b.stages.push(Stage::Gravity(g)),
        Some(g) => b.gravity = g,
        None => {}
    }
}

fn build_material(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let Some(name) = a.word("a material name") else {
        return;
    };
    let (mut density, mut youngs, mut poisson) = (None, None, None);
    while let Some(k) = a.key(&["density", "youngs", "poisson"]) {
        match k.node.as_str() {
            "density" => density = a.positive(Dim::DENSITY, "density"),
            "youngs" => youngs = a.positive(Dim::PRESSURE, "Young's modulus"),
            _ => {
                poisson = a.checked(Dim::NONE, "Poisson's ratio", "in (-1, 0.5)", |v| {
                    v > -1.0 && v < 0.5
                })
            }
        }
    }
    a.require(&["density", "youngs", "poisson"]);
    let (Some(density), Some(youngs), Some(poisson)) = (density, youngs, poisson) else {
        return;
    };
    let m = Material {
        name: name.node.clone(),
        density,
        youngs,
        poisson,
        span: name.span,
    };
    b.declare_material(name, m);
}

fn build_contact(b: &mut Builder, c: &Command) {
    let before = b.diags.errors().count();
    contact_line(b, c);
    // A broken contact line must not also be reported as a missing pair law.
    b.contact_failed |= b.diags.errors().count() > before;
}

fn contact_line(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let Some(m1) = a.word("a material name (or `default`)") else {
        return;
    };
    let m2 = if m1.node == "default" {
        None
    } else {
        match a.word("the second material name") {
            Some(m) => Some(m),
            None => return,
        }
    };
    let mut law = PairLaw::new(0.0, 0.0, 0.0, 0.0, c.span);
    let mut ok = true;
    while let Some(k) = a.key(&[
        "kn",
        "en",
        "mu",
        "muroll",
        "limit_force",
        "rolling_force",
        "rolling_cap",
        "rolling_torsion",
        "rolling_wall_spin",
    ]) {
        let v = match k.node.as_str() {
            "kn" => a
                .positive(Dim::STIFFNESS, "normal stiffness kn")
                .map(|v| law.kn = v),
            "en" => a
                .checked(
                    Dim::NONE,
                    "coefficient of restitution en",
                    "in (0, 1]",
                    |v| v > 0.0 && v <= 1.0,
                )
                .map(|v| law.en = v),
            "mu" => a
                .checked(Dim::NONE, "friction coefficient mu", ">= 0", |v| v >= 0.0)
                .map(|v| law.mu = v),
            "muroll" => a
                .checked(Dim::LENGTH, "rolling friction length muroll", ">= 0", |v| {
                    v >= 0.0
                })
                .map(|v| law.muroll = v),
            "limit_force" => a
                .choice("limit_force setting", &["on", "off"])
                .map(|w| law.limit_force = w.node == "on"),
            "rolling_force" => a
                .choice("rolling_force setting", &["total", "elastic"])
                .map(|w| law.rolling_elastic = w.node == "elastic"),
            "rolling_cap" => a
                .choice("rolling_cap setting", &["on", "off"])
                .map(|w| law.rolling_cap = w.node == "on"),
            "rolling_torsion" => a
                .choice("rolling_torsion setting", &["on", "off"])
                .map(|w| law.rolling_torsion = w.node == "on"),
            _ => a
                .choice("rolling_wall_spin setting", &["relative", "own"])
                .map(|w| law.rolling_wall_own = w.node == "own"),
        };
        ok &= v.is_some();
    }
    ok &= a.require(&["kn", "en", "mu"]);
    if !ok {
        return;
    }
    match m2 {
        None => b.contact_default(law, c.span),
        Some(m2) => {
            let (i, j) = (b.material_id(&m1), b.material_id(&m2));
            if let (Some(i), Some(j)) = (i, j) {
                b.contact_pair(i, j, law, c.span);
            }
        }
    }
}

fn build_template(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let Some(name) = a.word("a template name") else {
        return;
    };
    let Some(kind) = a.choice("a template kind", &["sphere", "clump"]) else {
        return;
    };
    if kind.node == "clump" {
        if let Some(parsed) = parse_clump(&mut a, b.sources) {
            finish_clump(b, name, parsed);
        }
        return;
    }
    let (mut radius, mut material) = (None, None);
    while let Some(k) = a.key(&["diameter", "radius", "material"]) {
        match k.node.as_str() {
            "diameter" => radius = a.positive(Dim::LENGTH, "diameter").map(|d| d / 2.0),
            "radius" => radius = a.positive(Dim::LENGTH, "radius"),
            _ => material = a.word("a material name"),
        }
    }
    if !a.has("diameter") && !a.has("radius") {
        a.require(&["diameter"]);
    }
    a.require(&["material"]);
    let (Some(radius), Some(material)) = (radius, material) else {
        return;
    };
    let Some(mid) = b.material_id(&material) else {
        return;
    };
    let density = b.materials[mid as usize].density;
    let mass = density * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3);
    let t = Template {
        name: name.node.clone(),
        radius,
        material: mid,
        mass,
        inertia: 0.4 * mass * radius * radius,
        clump: None,
        span: name.span,
    };
    b.declare_template(name, t);
}

/// Relative bound on volume and principal moments for clump mass properties.
const CLUMP_TOL: Real = 1e-4;

/// `template NAME clump file PATH | spheres X Y Z R ... [scale S | diameter D | minor D]
/// material MAT`.
/// A clump's spheres (deck units), material and size keyword (`scale`, `diameter`,
/// `minor`) with its value.
type ClumpArgs = (
    Vec<super::clump::Member>,
    Spanned<String>,
    Option<(String, Real)>,
);

fn parse_clump(a: &mut Args, sources: &crate::deck::SourceMap) -> Option<ClumpArgs> {
    let mut members = Vec::new();
    let (mut material, mut size) = (None, None::<(String, Real, crate::deck::Span)>);
    let mut ok = true;
    while let Some(k) = a.key(&["file", "spheres", "scale", "diameter", "minor", "material"]) {
        match k.node.as_str() {
            "file" => {
                let Some(path) = a.word("a template file path") else {
                    ok = false;
                    continue;
                };
                let full = sources.dir_of(path.span.file).join(&path.node);
                let text = match std::fs::read_to_string(&full) {
                    Ok(t) => t,
                    Err(e) => {
                        a.diags.push(
                            Diagnostic::error(format!(
                                "cannot read template file `{}`: {e}",
                                full.display()
                            ))
                            .at(path.span, "this file")
                            .help("the path is relative to the deck's folder"),
                        );
                        ok = false;
                        continue;
                    }
                };
                match super::clump::parse_template_file(&text, &path.node) {
                    Ok(m) => members = m,
                    Err(e) => {
                        a.diags.push(
                            Diagnostic::error(format!(
                                "template file {}:{}:{}: {}",
                                e.file, e.line, e.column, e.message
                            ))
                            .at(path.span, "in this file")
                            .help("one sphere `x y z r` per line after a `# units mm` header"),
                        );
                        ok = false;
                    }
                }
            }
            "spheres" => {
                // Groups of four lengths until the next keyword.
                while !a.at_end() && a.peek_word().is_none() {
                    let p = a.vec3(Dim::LENGTH, "sphere centre");
                    let r = a.positive(Dim::LENGTH, "sphere radius");
                    match (p, r) {
                        (Some(pos), Some(radius)) => {
                            members.push(super::clump::Member { pos, radius })
                        }
                        _ => {
                            ok = false;
                            break;
                        }
                    }
                }
                if members.is_empty() && ok {
                    a.diags.push(
                        Diagnostic::error("`spheres` needs at least one sphere `X Y Z R`")
                            .at(k.span, "no spheres follow"),
                    );
                    ok = false;
                }
            }
            "material" => material = a.word("a material name"),
            key => {
                let v = if key == "scale" {
                    a.positive(Dim::NONE, "scale factor")
                } else {
                    a.positive(Dim::LENGTH, key)
                };
                match (v, &size) {
                    (Some(_), Some((prev, _, sp))) => {
                        a.diags.push(
                            Diagnostic::error(format!(
                                "`{key}` and `{prev}` both set the clump's size"
                            ))
                            .at(k.span, "second size")
                            .also(*sp, "first size")
                            .help("give one of scale, diameter (volume-equivalent), minor (minor-axis diameter)"),
                        );
                        ok = false;
                    }
                    (Some(v), None) => size = Some((key.to_string(), v, k.span)),
                    (None, _) => ok = false,
                }
            }
        }
    }
    if !a.has("file") && !a.has("spheres") {
        a.require(&["file"]);
        ok = false;
    }
    if a.has("file") && a.has("spheres") {
        a.diags.push(
            Diagnostic::error("a clump takes its spheres from `file` or `spheres`, not both")
                .at(a.cmd.name.span, "this template"),
        );
        ok = false;
    }
    ok &= a.require(&["material"]);
    let material = material.filter(|_| ok && !members.is_empty())?;
    Some((members, material, size.map(|(k, v, _)| (k, v))))
}

fn finish_clump(b: &mut Builder, name: Spanned<String>, (mut members, material, size): ClumpArgs) {
    let Some(mid) = b.material_id(&material) else {
        return;
    };
    let density = b.materials[mid as usize].density;
    let cached = (b.clump_props.iter()).find(|(m, d, _)| *d == density && *m == members);
    let raw = match cached {
        Some((.., p)) => p.clone(),
        None => {
            let p = super::clump::mass_properties(&members, density, CLUMP_TOL);
            b.clump_props.push((members.clone(), density, p.clone()));
            p
        }
    };
    let scale = match size {
        None => 1.0,
        Some((k, v)) => match k.as_str() {
            "scale" => v,
            "diameter" => v / raw.d_eq,
            _ => v / raw.axis_lengths[0],
        },
    };
    let props = if scale == 1.0 {
        raw
    } else {
        for m in &mut members {
            m.pos *= scale;
            m.radius *= scale;
        }
        raw.scaled(scale)
    };
    let scaled = props.to_principal(&members);
    let sum_r3: Real = scaled.iter().map(|m| m.radius.powi(3)).sum();
    let member_mass = scaled
        .iter()
        .map(|m| props.mass * m.radius.powi(3) / sum_r3)
        .collect();
    let radius = scaled
        .iter()
        .map(|m| m.pos.norm() + m.radius)
        .fold(0.0, Real::max);
    let moments = props.principal_moments;
    let t = Template {
        name: name.node.clone(),
        radius,
        material: mid,
        mass: props.mass,
        inertia: moments[0],
        clump: Some(std::sync::Arc::new(super::Clump {
            members: scaled,
            member_mass,
            moments,
            scale,
            props,
        })),
        span: name.span,
    };
    b.declare_template(name, t);
}

fn axis_of(a: &mut Args) -> Option<usize> {
    a.choice("an axis", &["x", "y", "z"])
        .map(|w| match w.node.as_str() {
            "x" => 0,
            "y" => 1,
            _ => 2,
        })
}

/// The cross-section centre: the two coordinates other than `axis`, in x, y, z order.
fn centre_of(a: &mut Args, axis: usize) -> Option<Vec3> {
    let c1 = a.quantity(Dim::LENGTH, "centre coordinate 1");
    let c2 = a.quantity(Dim::LENGTH, "centre coordinate 2");
    let (c1, c2) = (c1?, c2?);
    let mut c = Vec3::zeros();
    let others: Vec<usize> = (0..3).filter(|&k| k != axis).collect();
    c[others[0]] = c1;
    c[others[1]] = c2;
    Some(c)
}

/// A cylinder given by `axis A center C1 C2 radius R extent LO HI [side S]`, in any order.
struct CylinderArgs {
    axis: usize,
    center: Vec3,
    radius: Real,
    lo: Real,
    hi: Real,
    side: Side,
}

/// Read cylinder keywords; any keyword in `extra` is handed to `on_extra`, so a command's
/// own keywords may be mixed with the cylinder's.
fn cylinder_args(
    a: &mut Args,
    extra: &[&str],
    on_extra: &mut dyn FnMut(&mut Args, &Spanned<String>),
) -> Option<CylinderArgs> {
    let (mut axis, mut center_at, mut radius, mut extent, mut side) =
        (None, None, None, None, Side::Inside);
    let mut keys = vec!["axis", "center", "radius", "extent", "side"];
    keys.extend_from_slice(extra);
    while let Some(k) = a.key(&keys) {
        match k.node.as_str() {
            "axis" => axis = axis_of(a),
            "center" => {
                // The centre's coordinates depend on the axis: read them once it is known.
                center_at = Some(a.position());
                a.skip(2);
            }
            "radius" => radius = a.positive(Dim::LENGTH, "radius"),
            "extent" => {
                let lo = a.quantity(Dim::LENGTH, "extent LO");
                let hi = a.quantity(Dim::LENGTH, "extent HI");
                extent = lo.zip(hi);
            }
            "side" => {
                side = match a.choice("a side", &["inside", "outside"])?.node.as_str() {
                    "outside" => Side::Outside,
                    _ => Side::Inside,
                }
            }
            _ => on_extra(a, &k),
        }
    }
    if !a.require(&["axis", "center", "radius", "extent"]) {
        return None;
    }
    let axis = axis?;
    let here = a.position();
    a.seek(center_at?);
    let center = centre_of(a, axis);
    a.seek(here);
    let (lo, hi) = extent?;
    if lo >= hi {
        a.diags
            .push(Diagnostic::error("extent: LO must be below HI").at(a.cmd.span, "extent LO HI"));
        return None;
    }
    Some(CylinderArgs {
        axis,
        center: center?,
        radius: radius?,
        lo,
        hi,
        side,
    })
}

fn build_wall(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let Some(name) = a.word("a wall name") else {
        return;
    };
    let Some(kind) = a.choice(
        "a wall shape",
        &["plane", "cylinder", "box", "mesh", "screen"],
    ) else {
        return;
    };
    let mut material = None;
    let shape = match kind.node.as_str() {
        "plane" => {
            let (mut point, mut normal) = (None, None);
            while let Some(k) = a.key(&["point", "normal", "material"]) {
                match k.node.as_str() {
                    "point" => point = a.vec3(Dim::LENGTH, "point"),
                    "normal" => {
                        let span = a.next_span();
                        normal = a.vec3(Dim::NONE, "normal");
                        if normal.is_some_and(|n| n.norm() == 0.0) {
                            a.diags.push(
                                Diagnostic::error("the normal must not be zero")
                                    .at(span, "zero vector"),
                            );
                            normal = None;
                        }
                    }
                    _ => material = a.word("a material name"),
                }
            }
            a.require(&["point", "normal", "material"]);
            let (Some(point), Some(normal)) = (point, normal) else {
                return;
            };
            WallShape::Plane {
                point,
                normal: normal.normalize(),
            }
        }
        "cylinder" => {
            let cyl = cylinder_args(&mut a, &["material"], &mut |a, _| {
                material = a.word("a material name")
            });
            a.require(&["material"]);
            let Some(cyl) = cyl else { return };
            WallShape::Cylinder {
                axis: cyl.axis,
                center: cyl.center,
                radius: cyl.radius,
                lo: cyl.lo,
                hi: cyl.hi,
                side: cyl.side,
            }
        }
        "mesh" => {
            let Some(shape) = mesh_wall(&mut a, b.sources, &name.node, &mut material) else {
                return;
            };
            shape
        }
        "screen" => {
            let Some(shape) = screen_wall(&mut a, &mut material) else {
                return;
            };
            shape
        }
        _ => {
            let Some(bx) = aabb(&mut a, "box") else {
                return;
            };
            while a.key(&["material"]).is_some() {
                material = a.word("a material name");
            }
            a.require(&["material"]);
            WallShape::Box(bx)
        }
    };
    a.finish();
    let Some(material) = material else { return };
    let Some(mid) = b.material_id(&material) else {
        return;
    };
    b.declare_wall(
        name.clone(),
        Wall {
            name: name.node,
            shape,
            material: mid,
            motions: Vec::new(),
            span: c.span,
        },
    );
}

/// `wall NAME mesh file PATH [scale S] [translate X Y Z] [rotate axis x|y|z angle A]
/// material MAT`: the STL at PATH (relative to the deck's folder), scaled about the origin,
/// then rotated, then translated, whatever the keyword order. Open or inconsistently
/// oriented meshes are warnings.
fn mesh_wall(
    a: &mut Args,
    sources: &crate::deck::SourceMap,
    name: &str,
    material: &mut Option<Spanned<String>>,
) -> Option<WallShape> {
    use super::stl;
    let (mut file, mut scale, mut shift, mut rot) = (None, 1.0, Vec3::zeros(), None);
    let keys = ["file", "scale", "translate", "rotate", "material"];
    while let Some(k) = a.key(&keys) {
        match k.node.as_str() {
            "file" => file = a.word("an STL file path"),
            "scale" => scale = a.positive(Dim::NONE, "scale")?,
            "translate" => shift = a.vec3(Dim::LENGTH, "translation")?,
            "rotate" => {
                a.key(&["axis"])?;
                let axis = a.choice("a rotation axis", &["x", "y", "z"])?;
                a.key(&["angle"])?;
                let angle = a.quantity(Dim::ANGLE, "rotation angle")?;
                let mut e = Vec3::zeros();
                e[(axis.node.as_bytes()[0] - b'x') as usize] = 1.0;
                rot = Some(stl::axis_angle(e, angle));
            }
            _ => *material = a.word("a material name"),
        }
    }
    a.require(&["file", "material"]);
    let file = file?;
    let path = sources.dir_of(file.span.file).join(&file.node);
    let mesh = std::fs::read(&path)
        .map_err(|e| format!("cannot read `{}`: {e}", path.display()))
        .and_then(|bytes| stl::read_stl(&bytes, &file.node).map_err(|e| e.to_string()))
        .and_then(|m| {
            if m.triangles.is_empty() {
                Err(format!("`{}` holds no triangles", file.node))
            } else {
                Ok(m)
            }
        });
    let mesh = match mesh {
        Ok(m) => m,
        Err(message) => {
            a.diags.push(
                Diagnostic::error(format!("mesh wall `{name}`: {message}"))
                    .at(file.span, "this STL file")
                    .help("give a path relative to the deck's folder to an ASCII or binary STL"),
            );
            return None;
        }
    };
    let rot = rot.unwrap_or_else(super::clump::Mat3::identity);
    let mesh = mesh.transformed(scale, &rot, shift);
    for w in stl::check(&mesh).warnings(name) {
        let d = Diagnostic::warning(w).at(file.span, "this STL file").help(
            "contacts are two-sided, so an open mesh works as a sheet; check the file if it \
             should be closed",
        );
        a.diags.push(d);
    }
    Some(WallShape::Mesh {
        mesh: std::sync::Arc::new(mesh),
        file: file.node,
    })
}

/// `wall NAME screen aperture A wire W [thickness T] region X0 X1 Y0 Y1 height Z material
/// MAT`: square apertures, wires of rectangular section W x T (T defaults to W), mid-plane
/// at height Z (the top at Z + T/2).
fn screen_wall(a: &mut Args, material: &mut Option<Spanned<String>>) -> Option<WallShape> {
    let (mut aperture, mut wire, mut thickness, mut region, mut height) =
        (None, None, None, None, None);
    let keys = [
        "aperture",
        "wire",
        "thickness",
        "region",
        "height",
        "material",
    ];
    while let Some(k) = a.key(&keys) {
        match k.node.as_str() {
            "aperture" => aperture = a.positive(Dim::LENGTH, "aperture"),
            "wire" => wire = a.positive(Dim::LENGTH, "wire width"),
            "thickness" => thickness = a.positive(Dim::LENGTH, "wire thickness"),
            "region" => {
                let span = a.next_span();
                let x0 = a.quantity(Dim::LENGTH, "region x0");
                let x1 = a.quantity(Dim::LENGTH, "region x1");
                let y0 = a.quantity(Dim::LENGTH, "region y0");
                let y1 = a.quantity(Dim::LENGTH, "region y1");
                if let (Some(x0), Some(x1), Some(y0), Some(y1)) = (x0, x1, y0, y1) {
                    if x1 > x0 && y1 > y0 {
                        region = Some(((x0, x1), (y0, y1)));
                    } else {
                        a.diags.push(
                            Diagnostic::error("a screen region needs X0 < X1 and Y0 < Y1")
                                .at(span.to(a.next_span()), "empty region"),
                        );
                    }
                }
            }
            "height" => height = a.quantity(Dim::LENGTH, "screen height"),
            _ => *material = a.word("a material name"),
        }
    }
    a.require(&["aperture", "wire", "region", "height", "material"]);
    let (aperture, wire, (x, y), z) = (aperture?, wire?, region?, height?);
    let thickness = thickness.unwrap_or(wire);
    let mesh = super::stl::screen(aperture, wire, thickness, x, y, z);
    Some(WallShape::Mesh {
        mesh: std::sync::Arc::new(mesh),
        file: format!(
            "screen (aperture {:.4} mm, wire {:.4} x {:.4} mm)",
            aperture * 1e3,
            wire * 1e3,
            thickness * 1e3
        ),
    })
}

/// What an `insert` line has said so far, apart from its region.
#[derive(Default)]
struct InsertParts {
    mix: Vec<(Spanned<String>, Option<Real>)>,
    amount: Option<Amount>,
    velocity: Vec3,
}

const INSERT_KEYS: [&str; 5] = ["template", "fraction", "count", "mass", "velocity"];

fn insert_key(a: &mut Args, k: &Spanned<String>, p: &mut InsertParts) {
    match k.node.as_str() {
        "template" => {
            if let Some(t) = a.word("a template name") {
                p.mix.push((t, None));
            }
        }
        "fraction" => {
            let f = a.checked(Dim::NONE, "mass fraction", "in (0, 1]", |v| {
                v > 0.0 && v <= 1.0
            });
            match p.mix.last_mut() {
                Some(last) if last.1.is_none() => last.1 = f,
                _ => a.diags.push(
                    Diagnostic::error("`fraction` must follow a `template NAME`")
                        .at(k.span, "no template before it"),
                ),
            }
        }
        "count" => {
            p.amount = a
                .integer("particle count")
                .map(|n| Amount::Count(n as usize))
        }
        "mass" => p.amount = a.positive(Dim::MASS, "total mass").map(Amount::Mass),
        _ => p.velocity = a.vec3(Dim::VELOCITY, "velocity").unwrap_or_default(),
    }
}

fn build_insert(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let Some(name) = a.word("an insertion name") else {
        return;
    };
    let Some(style) = a.choice("an insertion style", &["pack", "at"]) else {
        return;
    };
    if style.node == "at" {
        return build_insert_at(b, c, name);
    }
    a.set_repeatable(&["template", "fraction"]);
    let mut region = None;
    let mut p = InsertParts::default();
    let mut keys = vec!["region"];
    keys.extend_from_slice(&INSERT_KEYS);
    while let Some(k) = a.key(&keys) {
        if k.node != "region" {
            insert_key(&mut a, &k, &mut p);
            continue;
        }
        let Some(kind) = a.choice("a region shape", &["box", "cylinder"]) else {
            return;
        };
        region = if kind.node == "box" {
            aabb(&mut a, "region").map(Region::Box)
        } else {
            cylinder_args(&mut a, &INSERT_KEYS, &mut |a, k| insert_key(a, k, &mut p)).map(|c| {
                Region::Cylinder {
                    axis: c.axis,
                    center: c.center,
                    radius: c.radius,
                    lo: c.lo,
                    hi: c.hi,
                }
            })
        };
    }
    if a.has("count") && a.has("mass") {
        a.diags.push(
            Diagnostic::error("give either `count` or `mass`, not both").at(c.span, "both given"),
        );
    }
    if !a.has("count") && !a.has("mass") {
        a.require(&["count"]);
    }
    a.require(&["region"]);
    if p.mix.is_empty() {
        a.require(&["template"]);
    }
    let (Some(region), Some(amount)) = (region, p.amount) else {
        return;
    };
    let single = p.mix.len() == 1;
    let mut resolved = Vec::new();
    let mut sum = 0.0;
    for (t, f) in &p.mix {
        let f = match f {
            Some(f) => *f,
            None if single => 1.0,
            None => {
                b.diags.push(
                    Diagnostic::error(format!("template `{}` needs a `fraction` in a mix", t.node))
                        .at(t.span, "mass fraction missing")
                        .help("write `template A fraction 0.5 template B fraction 0.5`"),
                );
                return;
            }
        };
        sum += f;
        resolved.extend(b.template_id(t).map(|id| (id, f)));
    }
    if (sum - 1.0).abs() > 1e-9 {
        b.diags.push(
            Diagnostic::error(format!("mass fractions sum to {sum}, not 1"))
                .at(c.span, "fractions of this insert"),
        );
        return;
    }
    if resolved.len() != p.mix.len() {
        return;
    }
    let index = b.inserts.len();
    b.inserts.push(Insert {
        name: name.node,
        region,
        mix: resolved,
        amount,
        velocity: p.velocity,
        span: c.span,
    });
    b.stages.push(Stage::Insert(index));
}

fn build_motion(b: &mut Builder, c: &Command) {
    use super::motion::{Motion, MotionKind, WigglePhase};
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let Some(name) = a.word("a motion name") else {
        return;
    };
    let Some(wall) = a.word("a wall name") else {
        return;
    };
    let Some(kind) = a.choice("a motion kind", &["linear", "rotate", "wiggle"]) else {
        return;
    };
    let (mut start, mut stop) = (0.0, Real::INFINITY);
    let (mut velocity, mut axis, mut point, mut omega) = (None, None, None, None);
    let (mut direction, mut amplitude, mut frequency, mut phase) =
        (None, None, None, WigglePhase::Sin);
    let keys: &[&str] = match kind.node.as_str() {
        "linear" => &["velocity", "start", "stop"],
        "rotate" => &["axis", "point", "omega", "start", "stop"],
        _ => &[
            "direction",
            "stroke",
            "amplitude",
            "frequency",
            "phase",
            "start",
            "stop",
        ],
    };
    while let Some(k) = a.key(keys) {
        match k.node.as_str() {
            "velocity" => velocity = a.vec3(Dim::VELOCITY, "velocity"),
            "axis" | "direction" => {
                let span = a.next_span();
                let v = a.vec3(Dim::NONE, &k.node);
                match v {
                    Some(v) if v.norm() > 0.0 => {
                        if k.node == "axis" {
                            axis = Some(v.normalize())
                        } else {
                            direction = Some(v.normalize())
                        }
                    }
                    Some(_) => a.diags.push(
                        Diagnostic::error(format!("the {} must not be zero", k.node))
                            .at(span, "zero vector"),
                    ),
                    None => {}
                }
            }
            "stroke" => {
                direction = a
                    .quantity(Dim::ANGLE, "stroke angle")
                    .map(|t| vec3(t.cos(), 0.0, t.sin()));
            }
            "point" => point = a.vec3(Dim::LENGTH, "point"),
            "omega" => omega = a.quantity(Dim::ANGULAR_VELOCITY, "angular velocity"),
            "amplitude" => amplitude = a.positive(Dim::LENGTH, "amplitude"),
            "frequency" => frequency = a.positive(Dim::FREQUENCY, "frequency"),
            "phase" => {
                if let Some(p) = a.choice("a phase convention", &["sin", "one_minus_cos"]) {
                    phase = if p.node == "sin" {
                        WigglePhase::Sin
                    } else {
                        WigglePhase::OneMinusCos
                    };
                }
            }
            "start" => {
                start = a
                    .checked(Dim::TIME, "start time", ">= 0", |v| v >= 0.0)
                    .unwrap_or(start)
            }
            _ => stop = a.positive(Dim::TIME, "stop time").unwrap_or(stop),
        }
    }
    let kind = match kind.node.as_str() {
        "linear" => {
            a.require(&["velocity"]);
            velocity.map(|velocity| MotionKind::Linear { velocity })
        }
        "rotate" => {
            a.require(&["axis", "point", "omega"]);
            match (axis, point, omega) {
                (Some(axis), Some(point), Some(omega)) => {
                    Some(MotionKind::Rotate { axis, point, omega })
                }
                _ => None,
            }
        }
        _ => {
            if !a.has("direction") && !a.has("stroke") {
                a.require(&["direction"]);
            }
            a.require(&["amplitude", "frequency"]);
            match (direction, amplitude, frequency) {
                (Some(direction), Some(amplitude), Some(frequency)) => Some(MotionKind::Wiggle {
                    direction,
                    amplitude,
                    frequency,
                    phase,
                }),
                _ => None,
            }
        }
    };
    if stop <= start {
        a.diags.push(
            Diagnostic::error("a motion's stop time must be after its start")
                .at(c.span, "start/stop"),
        );
        return;
    }
    let Some(kind) = kind else { return };
    let Some(w) = b.wall_index(&wall) else { return };
    b.add_motion(
        w,
        Motion {
            name: name.node,
            kind,
            start,
            stop,
        },
        c.span,
    );
}

fn build_periodic(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    if a.at_end() {
        a.word("an axis (x, y or z)");
    }
    while !a.at_end() {
        if let Some(w) = a.choice("an axis", &["x", "y", "z"]) {
            b.periodic[(w.node.as_bytes()[0] - b'x') as usize] = true;
        }
    }
}

fn build_remove(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    if a.choice("what to remove", &["wall"]).is_none() {
        return;
    }
    let name = a.word("a wall name");
    a.finish();
    if let Some(w) = name.and_then(|n| b.wall_index(&n)) {
        b.stages.push(Stage::RemoveWall(w));
    }
}

/// `insert NAME at X Y Z template T [velocity VX VY VZ]`: one particle, placed exactly.
fn build_insert_at(b: &mut Builder, c: &Command, name: Spanned<String>) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    a.skip(2);
    let Some(at) = a.vec3(Dim::LENGTH, "position") else {
        return;
    };
    let (mut template, mut velocity) = (None, Vec3::zeros());
    while let Some(k) = a.key(&["template", "velocity"]) {
        match k.node.as_str() {
            "template" => template = a.word("a template name"),
            _ => velocity = a.vec3(Dim::VELOCITY, "velocity").unwrap_or_default(),
        }
    }
    a.require(&["template"]);
    let Some(t) = template else { return };
    let Some(id) = b.template_id(&t) else { return };
    let index = b.inserts.len();
    b.inserts.push(Insert {
        name: name.node,
        region: Region::Point(at),
        mix: vec![(id, 1.0)],
        amount: Amount::Count(1),
        velocity,
        span: c.span,
    });
    b.stages.push(Stage::Insert(index));
}

fn build_timestep(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let spec = if c.args.first().and_then(|t| t.word()) == Some("auto") {
        a.word("auto");
        let mut fraction = 0.05;
        while let Some(_k) = a.key(&["fraction"]) {
            fraction = a
                .checked(Dim::NONE, "fraction of t_n", "in (0, 0.1]", |v| {
                    v > 0.0 && v <= 0.1
                })
                .unwrap_or(fraction);
        }
        TimestepSpec::Auto { fraction }
    } else {
        match a.positive(Dim::TIME, "the time step") {
            Some(dt) => TimestepSpec::Fixed(dt),
            None => return,
        }
    };
    a.finish();
    b.timestep = Some((spec, c.span));
}

fn build_skin(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let s = a.positive(Dim::LENGTH, "skin distance");
    a.finish();
    if s.is_some() {
        b.skin = s;
    }
}

fn build_dump(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let Some(name) = a.word("a dump name") else {
        return;
    };
    if a.choice("a dump format", &["hdf5"]).is_none() {
        return;
    }
    let (mut every, mut file, mut fields) = (None, None, None);
    while let Some(k) = a.key(&["every", "file", "fields"]) {
        match k.node.as_str() {
            "every" => every = a.positive(Dim::TIME, "dump interval"),
            "file" => file = a.word("a file name").map(|w| w.node),
            _ => {
                let names: Vec<&str> = DumpField::ALL.iter().map(|(_, n)| *n).collect();
                let mut list = Vec::new();
                while let Some(w) = a.peek_word() {
                    if ["every", "file"].contains(&w) {
                        break;
                    }
                    match a.choice("a dump field", &names) {
                        Some(f) => list.extend(
                            DumpField::ALL
                                .iter()
                                .filter(|(_, n)| *n == f.node)
                                .map(|(d, _)| *d),
                        ),
                        None => return,
                    }
                }
                fields = Some(list);
            }
        }
    }
    a.require(&["every"]);
    a.finish();
    let Some(every) = every else { return };
    let fields = fields.unwrap_or_else(|| {
        use DumpField::*;
        vec![Id, Position, Velocity, AngularVelocity, Radius, Template]
    });
    let file = file.unwrap_or_else(|| format!("{}.h5", name.node));
    b.dumps.push(Dump {
        name: name.node,
        every,
        fields,
        file,
        span: c.span,
    });
}

fn build_restart(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let (mut every, mut file) = (None, None);
    while let Some(k) = a.key(&["every", "file"]) {
        match k.node.as_str() {
            "every" => every = a.positive(Dim::TIME, "checkpoint interval"),
            _ => file = a.word("a file name").map(|w| w.node),
        }
    }
    a.require(&["every"]);
    a.finish();
    if let Some(prev) = &b.restart {
        b.diags.push(
            Diagnostic::error("`restart` is given twice")
                .at(c.span, "again here")
                .also(prev.span, "first here"),
        );
        return;
    }
    let Some(every) = every else { return };
    b.restart = Some(Restart {
        every,
        file: file.unwrap_or_else(|| "restart.ckpt".to_string()),
        span: c.span,
    });
}

fn build_measure(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    let Some(name) = a.word("a measure name") else {
        return;
    };
    let kinds = [
        "kinetic", "overlap", "contacts", "rebound", "repose", "drum", "bed", "retained",
    ];
    let Some(kind) = a.choice("a measure kind", &kinds) else {
        return;
    };
    let (mut every, mut from) = (None, 0.0);
    let (mut center, mut sectors, mut fit, mut wall, mut count) =
        (Vec3::zeros(), 8, (0.2, 0.8), None, 5);
    let mut margin = 0.0;
    let keys: &[&str] = match kind.node.as_str() {
        "repose" => &["center", "sectors", "fit", "every", "from"],
        "drum" => &["wall", "margin", "every", "from"],
        "bed" => &["plate", "count", "every", "from"],
        "retained" => &["screen", "every", "from"],
        _ => &["every", "from"],
    };
    while let Some(k) = a.key(keys) {
        match k.node.as_str() {
            "every" => every = a.positive(Dim::TIME, "sampling interval"),
            "from" => {
                from = a
                    .checked(Dim::TIME, "start of sampling", ">= 0", |v| v >= 0.0)
                    .unwrap_or(0.0)
            }
            "center" => center = a.vec3(Dim::LENGTH, "heap centre").unwrap_or_default(),
            "sectors" => {
                sectors = a
                    .integer("number of sectors")
                    .filter(|&n| n > 0)
                    .unwrap_or(8) as usize
            }
            "fit" => {
                let lo = a.checked(
                    Dim::NONE,
                    "fit start (fraction of the pile radius)",
                    "in [0, 1)",
                    |v| (0.0..1.0).contains(&v),
                );
                let hi = a.checked(
                    Dim::NONE,
                    "fit end (fraction of the pile radius)",
                    "in (0, 1]",
                    |v| v > 0.0 && v <= 1.0,
                );
                if let (Some(lo), Some(hi)) = (lo, hi) {
                    fit = (lo, hi);
                }
            }
            "count" => count = a.integer("particle count").filter(|&n| n > 0).unwrap_or(5) as usize,
            "margin" => {
                margin = a
                    .checked(Dim::LENGTH, "wall margin", ">= 0", |v| v >= 0.0)
                    .unwrap_or(0.0)
            }
            _ => wall = a.word("a wall name"),
        }
    }
    a.finish();
    let needs_wall = match kind.node.as_str() {
        "drum" => Some("wall"),
        "bed" => Some("plate"),
        "retained" => Some("screen"),
        _ => None,
    };
    let wall = match needs_wall {
        Some(k) => {
            if !a.require(&[k]) {
                return;
            }
            match wall.and_then(|w| b.wall_index(&w).map(|i| (i, w))) {
                Some(w) => Some(w),
                None => return,
            }
        }
        None => None,
    };
    let kind = match (kind.node.as_str(), wall) {
        ("kinetic", _) => MeasureKind::Kinetic,
        ("overlap", _) => MeasureKind::MaxOverlap,
        ("contacts", _) => MeasureKind::Contacts,
        ("rebound", _) => MeasureKind::Rebound,
        ("repose", _) => MeasureKind::Repose {
            center,
            sectors,
            fit,
        },
        ("drum", Some((w, n))) => {
            if !b.wall_is(
                w,
                |s| matches!(s, WallShape::Cylinder { .. }),
                &n,
                "a cylinder",
            ) {
                return;
            }
            MeasureKind::Drum { wall: w, margin }
        }
        ("bed", Some((w, n))) => {
            if !b.wall_is(w, |s| matches!(s, WallShape::Plane { .. }), &n, "a plane") {
                return;
            }
            MeasureKind::Bed { plate: w, count }
        }
        (_, Some((w, n))) => {
            let flat =
                |s: &WallShape| matches!(s, WallShape::Plane { .. } | WallShape::Mesh { .. });
            if !b.wall_is(w, flat, &n, "a plane, mesh or screen") {
                return;
            }
            MeasureKind::Retained { screen: w }
        }
        _ => return,
    };
    // Built-in and bulk measures sample on a schedule; the study's bulk tests sample after
    // a transient (`from`). A repose angle without `every` is taken once, at the end.
    let every = match (&kind, every) {
        (MeasureKind::Repose { .. }, e) => e,
        (_, Some(e)) => Some(e),
        (_, None) => Some(1e-3),
    };
    b.measures.push(Measure {
        name: name.node,
        kind,
        every,
        from,
        span: c.span,
    });
}

fn build_run(b: &mut Builder, c: &Command) {
    let mut a = Args::new(c, &b.vars, &mut b.diags);
    if c.args.first().and_then(|t| t.word()) == Some("until") {
        a.word("until");
        if a.choice("a stop condition", &["rest"]).is_none() {
            return;
        }
        let (mut kinetic, mut hold, mut max) = (None, 0.05, None);
        while let Some(k) = a.key(&["kinetic", "hold", "max"]) {
            match k.node.as_str() {
                "kinetic" => kinetic = a.positive(Dim::ENERGY, "kinetic energy threshold"),
                "hold" => hold = a.positive(Dim::TIME, "hold time").unwrap_or(hold),
                _ => max = a.positive(Dim::TIME, "maximum duration"),
            }
        }
        a.require(&["max"]);
        if let Some(max) = max {
            b.stages.push(Stage::RunUntilRest {
                kinetic,
                hold,
                max,
                span: c.span,
            });
        }
    } else {
        let d = a.positive(Dim::TIME, "run duration");
        a.finish();
        if let Some(duration) = d {
            b.stages.push(Stage::Run {
                duration,
                span: c.span,
            });
        }
    }
}
