//! HDF5 particle dumps (layout `demdeck-frames-1`).
//!
//! ```text
//! /                         attributes: title, deck_path, deck (full deck text), seed (u64),
//! │                           timestep_s (f64), creator ("demdeck <version>"),
//! │                           templates (string array, template names by index),
//! │                           layout ("demdeck-frames-1")
//! └── frames/
//!     ├── 000000/           attributes: time (f64, s), step (u64), count (u64, = N)
//!     │   ├── id            u64     [N]             unit ""
//!     │   ├── position      f64     [N, 3]          unit "m"
//!     │   ├── velocity      f64     [N, 3]          unit "m/s"
//!     │   ├── omega         f64     [N, 3]          unit "rad/s"
//!     │   ├── radius        f64     [N]             unit "m"
//!     │   ├── template      u16     [N]             unit ""   (index into /templates)
//!     │   └── force         f64     [N, 3]          unit "N"
//!     ├── 000001/
//!     └── ...
//! ```
//!
//! Clump scenes: the rows above are the member spheres (`id` per sphere, `template` of its
//! body), and every frame adds the member's body and the bodies themselves:
//!
//! ```text
//!     │   ├── body            u64 [N]      body id of each member sphere
//!     │   ├── body_id         u64 [B]
//!     │   ├── body_position   f64 [B, 3]   m, centre of mass
//!     │   ├── body_quaternion f64 [B, 4]   (w, x, y, z), principal frame -> world
//!     │   ├── body_velocity   f64 [B, 3]   m/s
//!     │   ├── body_omega      f64 [B, 3]   rad/s
//!     │   ├── body_template   u16 [B]
//!     │   └── body_scale      f64 [B]      the template's scale factor
//! ```
//!
//! Sphere-only scenes write exactly the datasets above (no `body*`).
//!
//! Frame groups are numbered from 0 with at least six zero-padded digits, so they sort in
//! time order by name. Only the fields the deck's dump asks for are written; every dataset
//! has a string attribute `unit`. Row `i` of every dataset in a frame is the same particle
//! (`id[i]`); rows are not in the same order across frames, match them by `id`.
//!
//! Each frame is its own group with its own N because insertion makes the particle count
//! grow during a run. H5MD instead stores one time-extensible `[T, N, 3]` dataset per field,
//! which needs a fixed N (or padding plus a fill mask) and chunked, resizable datasets; a
//! group per frame keeps every frame self-describing, contiguous and readable by plain
//! indexing (`f["frames/000003/position"][:]`).
//!
//! The file is flushed after every frame, so a run killed between frames leaves a readable
//! file holding every completed frame. A sidecar `<stem>.xdmf` (see [`super::xdmf`]) is
//! rewritten after every frame for ParaView; it is only written when `position` is dumped,
//! since XDMF grids need a geometry.

use std::fs;
use std::io;
use std::path::{Path, PathBuf};

use hdf5::types::VarLenUnicode;

use super::xdmf::{self, FrameEntry};
use crate::math::Vec3;
use crate::scene::DumpField;

/// Value of the root `layout` attribute; bump it when the layout changes.
pub const LAYOUT: &str = "demdeck-frames-1";

/// Run-wide metadata stored as root attributes.
pub struct RunInfo<'a> {
    pub title: &'a str,
    pub deck_path: &'a str,
    pub deck_text: &'a str,
    pub seed: u64,
    pub template_names: &'a [String],
    /// Integration timestep, s.
    pub timestep: f64,
}

/// One snapshot of the particles; all slices are indexed by particle row.
pub struct Frame<'a> {
    pub step: u64,
    /// Simulated time, s.
    pub time: f64,
    pub id: &'a [u64],
    pub position: &'a [Vec3],
    pub velocity: &'a [Vec3],
    pub omega: &'a [Vec3],
    pub radius: &'a [f64],
    pub template: &'a [u16],
    pub force: &'a [Vec3],
    /// Clump scenes only: the bodies of the member spheres above.
    pub bodies: Option<BodyFrame<'a>>,
}

/// The rigid bodies of a frame (clump scenes).
pub struct BodyFrame<'a> {
    /// Per member sphere (row of [`Frame`]): its body id.
    pub member_body: &'a [u64],
    pub id: &'a [u64],
    pub position: &'a [Vec3],
    /// (w, x, y, z) per body.
    pub quaternion: &'a [[f64; 4]],
    pub velocity: &'a [Vec3],
    pub omega: &'a [Vec3],
    pub template: &'a [u16],
    pub scale: &'a [f64],
}

#[derive(thiserror::Error, Debug)]
pub enum OutputError {
    #[error("cannot create the output folder `{}`: {reason} (choose another with --out)", path.display())]
    Folder { path: PathBuf, reason: String },
    #[error("cannot create dump `{}`: {reason}", path.display())]
    Create { path: PathBuf, reason: String },
    #[error("cannot write {what} to dump `{}`: {reason}", path.display())]
    Write {
        path: PathBuf,
        what: String,
        reason: String,
    },
    #[error("cannot write checkpoint `{}`: {reason}", path.display())]
    Checkpoint { path: PathBuf, reason: String },
    #[error("cannot continue dump `{}` from the checkpoint: {reason}", path.display())]
    Resume { path: PathBuf, reason: String },
    #[error("cannot write XDMF sidecar `{}`: {reason}", path.display())]
    Sidecar { path: PathBuf, reason: String },
    #[error(
        "frame {frame} for dump `{}`: field `{field}` has {len} rows but `{first}` has {expected}",
        path.display()
    )]
    RowMismatch {
        path: PathBuf,
        frame: usize,
        field: &'static str,
        len: usize,
        first: &'static str,
        expected: usize,
    },
}

/// An open dump file; frames are appended with [`H5Dump::write_frame`].
pub struct H5Dump {
    file: hdf5::File,
    frames_group: hdf5::Group,
    /// The dump as messages and the sidecar name it.
    path: PathBuf,
    /// Where its bytes are now: `path`, or the temporary file of a resumed dump until it
    /// replaces `path` (the disk reservation must write there, not into the old dump).
    file_path: PathBuf,
    fields: Vec<DumpField>,
    /// Sidecar path, `None` when `position` is not dumped.
    xdmf_path: Option<PathBuf>,
    /// Name of the `.h5` as the sidecar refers to it (same folder).
    h5_name: String,
    written: Vec<FrameEntry>,
}

fn unit(field: DumpField) -> &'static str {
    match field {
        DumpField::Position | DumpField::Radius => "m",
        DumpField::Velocity => "m/s",
        DumpField::AngularVelocity => "rad/s",
        DumpField::Force => "N",
        DumpField::Id | DumpField::Template => "",
    }
}

/// "Permission denied (os error 13)" -> "permission denied", to read well after a colon.
fn describe(err: &io::Error) -> String {
    let text = err.to_string();
    let text = match text.find(" (os error") {
        Some(cut) => &text[..cut],
        None => &text,
    };
    let mut chars = text.chars();
    match chars.next() {
        Some(first) => first.to_lowercase().chain(chars).collect(),
        None => text.to_owned(),
    }
}

/// The reason of an HDF5 failure. A failed low-level write buries the OS error among
/// buffer addresses and offsets; report just that error, and name a full disk.
fn h5_reason(err: &hdf5::Error) -> String {
    let text = err.to_string();
    let Some(os) = text
        .split("error message = '")
        .nth(1)
        .and_then(|rest| rest.split('\'').next())
    else {
        return text;
    };
    let errno = text
        .split("errno = ")
        .nth(1)
        .and_then(|rest| rest.split(',').next())
        .and_then(|n| n.parse().ok());
    disk_reason(describe(&io::Error::other(os)), errno)
}

/// `reason`, naming a full disk when the OS error is ENOSPC.
fn disk_reason(reason: String, errno: Option<i32>) -> String {
    const ENOSPC: i32 = 28;
    if errno == Some(ENOSPC) {
        format!("{reason}: the disk is full")
    } else {
        reason
    }
}

/// Bytes per particle row of `field`.
fn row_bytes(field: DumpField) -> u64 {
    match field {
        DumpField::Id | DumpField::Radius => 8,
        DumpField::Template => 2,
        DumpField::Position
        | DumpField::Velocity
        | DumpField::AngularVelocity
        | DumpField::Force => 24,
    }
}

fn vlen(text: &str) -> hdf5::Result<VarLenUnicode> {
    text.parse::<VarLenUnicode>()
        .map_err(|e| hdf5::Error::from(e.to_string()))
}

fn str_attr(loc: &hdf5::Location, name: &str, value: &str) -> hdf5::Result<()> {
    loc.new_attr::<VarLenUnicode>()
        .create(name)?
        .write_scalar(&vlen(value)?)
}

fn scalar_attr<T: hdf5::H5Type>(loc: &hdf5::Location, name: &str, value: T) -> hdf5::Result<()> {
    loc.new_attr::<T>().create(name)?.write_scalar(&value)
}

/// The folder a dump at `path` goes in (`.` for a bare file name).
fn folder_of(path: &Path) -> &Path {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p,
        _ => Path::new("."),
    }
}

/// Create the file at `path` and remove it again, or, if it exists, open it for writing
/// without truncation (that checks permission and keeps the old dump intact).
fn create_or_open(path: &Path) -> std::io::Result<()> {
    match fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(path)
    {
        Ok(_) => fs::remove_file(path),
        Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
            fs::OpenOptions::new().write(true).open(path).map(drop)
        }
        Err(e) => Err(e),
    }
}

/// `op`, again while it fails because a file or folder vanished or appeared between two of
/// its system calls (at most 100 times): runs or checks of one deck started together probe
/// the same paths, and one may create or remove the file, or the folders it made for it,
/// while another is at it (`create_dir_all` then reports "not found" or "exists").
fn again_if_raced(mut op: impl FnMut() -> std::io::Result<()>) -> std::io::Result<()> {
    use std::io::ErrorKind::{AlreadyExists, NotFound};
    let mut tries = 1;
    loop {
        match op() {
            Err(e) if matches!(e.kind(), NotFound | AlreadyExists) && tries < 100 => tries += 1,
            r => return r,
        }
    }
}

/// Check before a run that a dump file can be created at `path` (folder exists or can be
/// created, writable); no file is left behind, and folders it had to create are removed.
pub fn probe_writable(path: &Path) -> Result<(), OutputError> {
    let fail = |reason: String| OutputError::Create {
        path: path.to_owned(),
        reason,
    };
    let folder = folder_of(path);
    // Folders that do not exist yet, innermost first, so they can be removed afterwards.
    let missing: Vec<&Path> = folder.ancestors().take_while(|p| !p.exists()).collect();
    if let Err(e) = again_if_raced(|| fs::create_dir_all(folder)) {
        return Err(fail(format!(
            "cannot create folder `{}`: {}",
            folder.display(),
            describe(&e)
        )));
    }
    let result = if path.is_dir() {
        Err(fail("a folder has that name".into()))
    } else {
        again_if_raced(|| {
            fs::create_dir_all(folder)?;
            create_or_open(path)
        })
        .map_err(|e| fail(describe(&e)))
    };
    for dir in missing {
        let _ = fs::remove_dir(dir);
    }
    result
}

impl H5Dump {
    /// Creates (or truncates) the dump at `path`, creating its folder, and writes the run
    /// metadata and an empty XDMF sidecar.
    pub fn create(
        path: &Path,
        fields: &[DumpField],
        info: &RunInfo,
    ) -> Result<H5Dump, OutputError> {
        Self::create_as(path, path, fields, info)
    }

    /// Continues the dump at `path` of a run resumed from a checkpoint taken after its first
    /// `frames` frames: a new file with the same metadata and those frames copied from the
    /// existing one (later frames are dropped: the resumed run writes them again) replaces
    /// it. The calls are those of the original run, so the finished file is byte for byte
    /// the uninterrupted run's. Until the rename the old file stays intact.
    pub fn resume(
        path: &Path,
        fields: &[DumpField],
        info: &RunInfo,
        frames: usize,
    ) -> Result<H5Dump, OutputError> {
        let fail = |reason: String| OutputError::Resume {
            path: path.to_owned(),
            reason,
        };
        if !path.is_file() {
            return Err(fail(
                "it does not exist: continue in the `--out` folder of the run that wrote the checkpoint".into(),
            ));
        }
        let old = hdf5::File::open(path).map_err(|e| fail(e.to_string()))?;
        let old_frames = old.group("frames").map_err(|e| fail(e.to_string()))?;
        let held = old_frames.len() as usize;
        if held < frames {
            return Err(fail(format!(
                "it holds {held} frames, the checkpoint was taken after {frames}: it is not the dump the checkpointed run wrote (same `--out`?)"
            )));
        }
        let mut tmp_name = path.as_os_str().to_owned();
        tmp_name.push(".resume");
        let tmp = PathBuf::from(tmp_name);
        let mut dump = Self::create_as(&tmp, path, fields, info)?;
        for k in 0..frames {
            let data = old_frames
                .group(&format!("{k:06}"))
                .and_then(|g| FrameData::read(&g))
                .map_err(|e| fail(format!("frame {k:06}: {e}")))?;
            dump.write_frame(&data.view())?;
        }
        drop(old);
        fs::rename(&tmp, path).map_err(|e| fail(describe(&e)))?;
        dump.file_path = path.to_owned();
        Ok(dump)
    }

    /// Creates the HDF5 file at `file_path` for the dump known as `path` (its messages and
    /// its sidecar, which names `path`'s file).
    fn create_as(
        file_path: &Path,
        path: &Path,
        fields: &[DumpField],
        info: &RunInfo,
    ) -> Result<H5Dump, OutputError> {
        let fail = |reason: String| OutputError::Create {
            path: path.to_owned(),
            reason,
        };
        let folder = folder_of(path);
        fs::create_dir_all(folder).map_err(|e| {
            fail(format!(
                "cannot create folder `{}`: {}",
                folder.display(),
                describe(&e)
            ))
        })?;
        // std reports permission and path problems far more readably than the HDF5 stack.
        fs::File::create(file_path).map_err(|e| fail(describe(&e)))?;
        // No object modification times: the same run must give a byte-identical file.
        let file = hdf5::File::with_options()
            .with_fcpl(|p| p.obj_track_times(false))
            .create(file_path)
            .map_err(|e| fail(h5_reason(&e)))?;
        let frames_group = write_header(&file, info).map_err(|e| OutputError::Write {
            path: path.to_owned(),
            what: "run metadata".into(),
            reason: h5_reason(&e),
        })?;
        let xdmf_path = fields
            .contains(&DumpField::Position)
            .then(|| path.with_extension("xdmf"));
        let h5_name = path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default();
        let dump = H5Dump {
            file,
            frames_group,
            path: path.to_owned(),
            file_path: file_path.to_owned(),
            fields: fields.to_vec(),
            xdmf_path,
            h5_name,
            written: Vec::new(),
        };
        dump.flush("run metadata")?;
        dump.write_sidecar()?;
        Ok(dump)
    }

    /// Appends `frame` as the next `/frames/NNNNNN` group (requested fields only), then
    /// flushes the file and rewrites the sidecar.
    pub fn write_frame(&mut self, frame: &Frame) -> Result<(), OutputError> {
        let index = self.written.len();
        let count = self.check_rows(frame, index)?;
        let group = format!("{index:06}");
        let fail = |reason: String| OutputError::Write {
            path: self.path.clone(),
            what: format!("frame {group}"),
            reason: format!("{reason} (the {index} frames before it are complete and readable)"),
        };
        let io_fail = |e: io::Error| fail(disk_reason(describe(&e), e.raw_os_error()));
        let h5_fail = |e: hdf5::Error| fail(h5_reason(&e));
        self.reserve(self.frame_bytes(frame, count))
            .map_err(io_fail)?;
        self.write_group(&group, frame, count).map_err(h5_fail)?;
        self.file.flush().map_err(h5_fail)?;
        self.release().map_err(io_fail)?;
        self.written.push(FrameEntry {
            group,
            time: frame.time,
            count,
            bodies: frame.bodies.is_some(),
        });
        self.write_sidecar()
    }

    /// Generous upper bound of the bytes the next frame adds to the file: its data, twice,
    /// plus room for the metadata (object headers, and the frames group's name heap and
    /// B-tree, which HDF5 may move to the end of the file as they grow).
    fn frame_bytes(&self, frame: &Frame, count: usize) -> u64 {
        let rows: u64 = self.fields.iter().map(|&f| row_bytes(f)).sum::<u64>() * count as u64;
        let bodies = frame.bodies.as_ref().map_or(0, |b| {
            8 * b.member_body.len() as u64 + 122 * b.id.len() as u64
        });
        2 * (rows + bodies) + 64 * 1024 + 32 * self.written.len() as u64
    }

    /// The dump opened for plain writes beside HDF5, if it is a regular file (not a device).
    fn open_plain(&self) -> io::Result<Option<fs::File>> {
        let f = fs::OpenOptions::new().write(true).open(&self.file_path)?;
        Ok(f.metadata()?.is_file().then_some(f))
    }

    /// Claim `bytes` of disk past the end of the file by writing zeros there, so that a
    /// full disk (or a file size limit) fails here, before HDF5 touches the file: HDF5
    /// updates its metadata in place, and a write failing halfway through a frame leaves a
    /// file that no longer opens. HDF5 then writes the frame over these zeros. (Local file
    /// systems reserve the blocks at write(); no sync, which would cost a disk flush.)
    fn reserve(&self, bytes: u64) -> io::Result<()> {
        use std::os::unix::fs::FileExt;
        static ZEROS: [u8; 64 * 1024] = [0; 64 * 1024];
        let Some(f) = self.open_plain()? else {
            return Ok(());
        };
        let end = f.metadata()?.len();
        let mut at = 0;
        while at < bytes {
            let n = (bytes - at).min(ZEROS.len() as u64);
            f.write_all_at(&ZEROS[..n as usize], end + at)?;
            at += n;
        }
        Ok(())
    }

    /// Give back the reserved bytes the frame did not use: cut the file to HDF5's size
    /// (the larger of its end of allocation and what it wrote; 0 if it cannot tell).
    fn release(&self) -> io::Result<()> {
        match (self.open_plain()?, self.file.size()) {
            (Some(f), size) if size > 0 => f.set_len(size),
            _ => Ok(()),
        }
    }

    /// Number of frames written so far.
    pub fn frames(&self) -> usize {
        self.written.len()
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Row count shared by all requested fields (`id`'s length when none is requested).
    fn check_rows(&self, frame: &Frame, index: usize) -> Result<usize, OutputError> {
        let rows = |field: DumpField| match field {
            DumpField::Id => frame.id.len(),
            DumpField::Position => frame.position.len(),
            DumpField::Velocity => frame.velocity.len(),
            DumpField::AngularVelocity => frame.omega.len(),
            DumpField::Radius => frame.radius.len(),
            DumpField::Template => frame.template.len(),
            DumpField::Force => frame.force.len(),
        };
        let first = self.fields.first().copied().unwrap_or(DumpField::Id);
        let expected = rows(first);
        match self.fields.iter().find(|&&f| rows(f) != expected) {
            Some(&field) => Err(OutputError::RowMismatch {
                path: self.path.clone(),
                frame: index,
                field: field.name(),
                len: rows(field),
                first: first.name(),
                expected,
            }),
            None => Ok(expected),
        }
    }

    fn write_group(&self, name: &str, frame: &Frame, count: usize) -> hdf5::Result<()> {
        let group = self.frames_group.create_group(name)?;
        scalar_attr(&group, "time", frame.time)?;
        scalar_attr(&group, "step", frame.step)?;
        scalar_attr(&group, "count", count as u64)?;
        for &field in &self.fields {
            let dataset = match field {
                DumpField::Id => write_1d(&group, field, frame.id)?,
                DumpField::Radius => write_1d(&group, field, frame.radius)?,
                DumpField::Template => write_1d(&group, field, frame.template)?,
                DumpField::Position => write_vec3(&group, field, frame.position)?,
                DumpField::Velocity => write_vec3(&group, field, frame.velocity)?,
                DumpField::AngularVelocity => write_vec3(&group, field, frame.omega)?,
                DumpField::Force => write_vec3(&group, field, frame.force)?,
            };
            str_attr(&dataset, "unit", unit(field))?;
        }
        if let Some(b) = &frame.bodies {
            let named = |d: hdf5::Dataset, u: &str| str_attr(&d, "unit", u);
            let new1 = |name: &str, data: &[u64]| -> hdf5::Result<hdf5::Dataset> {
                group.new_dataset_builder().with_data(data).create(name)
            };
            named(new1("body", b.member_body)?, "")?;
            named(new1("body_id", b.id)?, "")?;
            named(vec3_named(&group, "body_position", b.position)?, "m")?;
            let flat: Vec<f64> = b.quaternion.iter().flatten().copied().collect();
            let q = group
                .new_dataset::<f64>()
                .shape([b.quaternion.len(), 4])
                .create("body_quaternion")?;
            q.write_raw(flat.as_slice())?;
            named(q, "")?;
            named(vec3_named(&group, "body_velocity", b.velocity)?, "m/s")?;
            named(vec3_named(&group, "body_omega", b.omega)?, "rad/s")?;
            let t = group
                .new_dataset_builder()
                .with_data(b.template)
                .create("body_template")?;
            named(t, "")?;
            let sc = group
                .new_dataset_builder()
                .with_data(b.scale)
                .create("body_scale")?;
            named(sc, "")?;
        }
        Ok(())
    }

    fn flush(&self, what: &str) -> Result<(), OutputError> {
        self.file.flush().map_err(|e| OutputError::Write {
            path: self.path.clone(),
            what: what.to_string(),
            reason: h5_reason(&e),
        })
    }

    fn write_sidecar(&self) -> Result<(), OutputError> {
        let Some(xdmf_path) = &self.xdmf_path else {
            return Ok(());
        };
        let text = xdmf::render(&self.h5_name, &self.fields, &self.written);
        xdmf::write_atomic(xdmf_path, &text).map_err(|e| OutputError::Sidecar {
            path: xdmf_path.clone(),
            reason: describe(&e),
        })
    }
}

/// A frame read back from a dump, to be copied into a resumed one. Fields the dump does not
/// hold stay empty (they are not written either).
struct FrameData {
    step: u64,
    time: f64,
    id: Vec<u64>,
    position: Vec<Vec3>,
    velocity: Vec<Vec3>,
    omega: Vec<Vec3>,
    radius: Vec<f64>,
    template: Vec<u16>,
    force: Vec<Vec3>,
    bodies: Option<BodyData>,
}

struct BodyData {
    member_body: Vec<u64>,
    id: Vec<u64>,
    position: Vec<Vec3>,
    quaternion: Vec<[f64; 4]>,
    velocity: Vec<Vec3>,
    omega: Vec<Vec3>,
    template: Vec<u16>,
    scale: Vec<f64>,
}

impl FrameData {
    fn read(g: &hdf5::Group) -> hdf5::Result<FrameData> {
        fn raw<T: hdf5::H5Type>(g: &hdf5::Group, name: &str) -> hdf5::Result<Vec<T>> {
            if g.link_exists(name) {
                g.dataset(name)?.read_raw()
            } else {
                Ok(Vec::new())
            }
        }
        let vec3 = |name: &str| -> hdf5::Result<Vec<Vec3>> {
            let flat: Vec<f64> = raw(g, name)?;
            Ok(flat
                .chunks_exact(3)
                .map(|c| Vec3::new(c[0], c[1], c[2]))
                .collect())
        };
        let count: u64 = g.attr("count")?.read_scalar()?;
        let mut id: Vec<u64> = raw(g, "id")?;
        if id.is_empty() {
            // A dump without any field counts its rows by `id`'s length.
            id = vec![0; count as usize];
        }
        let bodies = if g.link_exists("body") {
            let q: Vec<f64> = raw(g, "body_quaternion")?;
            Some(BodyData {
                member_body: raw(g, "body")?,
                id: raw(g, "body_id")?,
                position: vec3("body_position")?,
                quaternion: q
                    .chunks_exact(4)
                    .map(|c| [c[0], c[1], c[2], c[3]])
                    .collect(),
                velocity: vec3("body_velocity")?,
                omega: vec3("body_omega")?,
                template: raw(g, "body_template")?,
                scale: raw(g, "body_scale")?,
            })
        } else {
            None
        };
        Ok(FrameData {
            step: g.attr("step")?.read_scalar()?,
            time: g.attr("time")?.read_scalar()?,
            id,
            position: vec3("position")?,
            velocity: vec3("velocity")?,
            omega: vec3("omega")?,
            radius: raw(g, "radius")?,
            template: raw(g, "template")?,
            force: vec3("force")?,
            bodies,
        })
    }

    fn view(&self) -> Frame<'_> {
        Frame {
            step: self.step,
            time: self.time,
            id: &self.id,
            position: &self.position,
            velocity: &self.velocity,
            omega: &self.omega,
            radius: &self.radius,
            template: &self.template,
            force: &self.force,
            bodies: self.bodies.as_ref().map(|b| BodyFrame {
                member_body: &b.member_body,
                id: &b.id,
                position: &b.position,
                quaternion: &b.quaternion,
                velocity: &b.velocity,
                omega: &b.omega,
                template: &b.template,
                scale: &b.scale,
            }),
        }
    }
}

fn write_header(file: &hdf5::File, info: &RunInfo) -> hdf5::Result<hdf5::Group> {
    str_attr(file, "title", info.title)?;
    str_attr(file, "deck_path", info.deck_path)?;
    str_attr(file, "deck", info.deck_text)?;
    scalar_attr(file, "seed", info.seed)?;
    scalar_attr(file, "timestep_s", info.timestep)?;
    str_attr(
        file,
        "creator",
        concat!("demdeck ", env!("CARGO_PKG_VERSION")),
    )?;
    // A variable-length string array reads in h5py as a list of `str`, indexable by template.
    let names = info
        .template_names
        .iter()
        .map(|n| vlen(n))
        .collect::<hdf5::Result<Vec<_>>>()?;
    file.new_attr_builder()
        .with_data(names.as_slice())
        .create("templates")?;
    str_attr(file, "layout", LAYOUT)?;
    file.create_group("frames")
}

fn write_1d<T: hdf5::H5Type>(
    group: &hdf5::Group,
    field: DumpField,
    data: &[T],
) -> hdf5::Result<hdf5::Dataset> {
    group
        .new_dataset_builder()
        .with_data(data)
        .create(field.name())
}

fn write_vec3(group: &hdf5::Group, field: DumpField, data: &[Vec3]) -> hdf5::Result<hdf5::Dataset> {
    vec3_named(group, field.name(), data)
}

fn vec3_named(group: &hdf5::Group, name: &str, data: &[Vec3]) -> hdf5::Result<hdf5::Dataset> {
    let flat: Vec<f64> = data.iter().flat_map(|v| [v.x, v.y, v.z]).collect();
    let dataset = group
        .new_dataset::<f64>()
        .shape([data.len(), 3])
        .create(name)?;
    dataset.write_raw(flat.as_slice())?;
    Ok(dataset)
}
