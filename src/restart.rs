//! Checkpoint files (`restart every DT`, `demdeck run DECK --restart FILE`): the byte
//! layout, atomic writing, and the checks that refuse another deck's or a damaged file.
//!
//! ```text
//! magic     14 bytes  "demdeck-ckpt\r\n"
//! version   u32 LE    FORMAT_VERSION
//! deck      u64 LE    deck_hash() of the scene that wrote it, through the checkpoint's stage
//! length    u64 LE    payload bytes
//! checksum  u64 LE    FNV-1a of the payload
//! payload   MessagePack (serde, structs as maps) of the run's state: run::Checkpoint
//! ```
//!
//! MessagePack writes every f64 as its 8 IEEE bytes, so values round-trip bit for bit. It is
//! self-describing, so a saved struct may skip absent fields (`skip_serializing_if`, as
//! summary.json wants) without breaking the decoding, as it would in postcard or bincode.

use crate::deck::Diagnostic;
use crate::scene::{Scene, Stage};
use serde::Serialize;
use serde::de::DeserializeOwned;
use std::io::{BufRead, Read, Seek, Write};
use std::path::Path;

const MAGIC: &[u8; 14] = b"demdeck-ckpt\r\n";
/// Bump when the payload's layout changes (a field added to a saved struct).
pub const FORMAT_VERSION: u32 = 2;
const HEADER: usize = MAGIC.len() + 4 + 8 + 8 + 8;

/// 64-bit FNV-1a: a stable hash (std's `DefaultHasher` may change between Rust releases).
#[derive(Clone, Copy)]
struct Fnv(u64);

impl Fnv {
    fn new() -> Self {
        Fnv(0xcbf2_9ce4_8422_2325)
    }
    fn bytes(mut self, data: &[u8]) -> Self {
        for &b in data {
            self.0 = (self.0 ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3);
        }
        self
    }
}

/// Identity of a scene up to and including stage `stage`, which a checkpoint taken in that
/// stage carries: everything the run so far depended on (materials, contact laws, templates,
/// walls and motions, the insertions and stages so far, dumps, measures, checkpoints, time
/// step, skin, seed), but not the stages after it, the insertions only they use, the
/// variables (their values are in what uses them), the deck's path and text, or where in the
/// text anything was written. So a run continues with a deck that differs only after the
/// checkpoint's stage (as LIGGGHTS reads a restart file into another input script), and the
/// continued run gives that deck's own numbers.
pub fn deck_hash(scene: &Scene, stage: usize) -> u64 {
    let mut s = scene.clone();
    s.stages.truncate(stage + 1);
    let inserts = (s.stages.iter())
        .filter_map(|st| match st {
            Stage::Insert(i) => Some(i + 1),
            _ => None,
        })
        .max()
        .unwrap_or(0);
    s.inserts.truncate(inserts);
    s.variables.clear();
    s.deck_path.clear();
    s.deck_text.clear();
    // Debug prints every float in its shortest exact form and maps in deck order; a span
    // prints as `Span { file: FileId(0), start: 12, end: 40 }`, without inner braces.
    let text = format!("{s:?}");
    let mut pieces = text.split("Span {");
    let first = Fnv::new().bytes(pieces.next().unwrap_or("").as_bytes());
    pieces
        .fold(first, |h, p| {
            h.bytes(&p.as_bytes()[p.find('}').map_or(p.len(), |e| e + 1)..])
        })
        .0
}

/// Write `value` as the checkpoint of the scene with hash `deck` at `path`: to `path.tmp`,
/// synced, then renamed over `path`, so a crash never leaves a partial checkpoint there.
/// The payload streams to the file, hashed and counted on the way; its length and checksum
/// go into the header last. (Built in memory first, the payload took the save of 100,000
/// settled spheres from a 98 MB to a 153 MB peak.)
pub fn write<T: Serialize>(path: &Path, deck: u64, value: &T) -> std::io::Result<()> {
    let mut tmp_name = path.as_os_str().to_owned();
    tmp_name.push(".tmp");
    let tmp = Path::new(&tmp_name);
    let mut f = std::io::BufWriter::new(std::fs::File::create(tmp)?);
    f.write_all(MAGIC)?;
    f.write_all(&FORMAT_VERSION.to_le_bytes())?;
    f.write_all(&deck.to_le_bytes())?;
    f.write_all(&[0; 16])?;
    let mut w = Hashing {
        inner: f,
        fnv: Fnv::new(),
        len: 0,
    };
    rmp_serde::encode::write_named(&mut w, value).map_err(std::io::Error::other)?;
    let Hashing { inner, fnv, len } = w;
    let mut f = inner.into_inner().map_err(|e| e.into_error())?;
    f.seek(std::io::SeekFrom::Start((HEADER - 16) as u64))?;
    f.write_all(&len.to_le_bytes())?;
    f.write_all(&fnv.0.to_le_bytes())?;
    f.sync_all()?;
    drop(f);
    std::fs::rename(tmp, path)
}

/// A writer that hashes and counts what passes through it.
struct Hashing<W> {
    inner: W,
    fnv: Fnv,
    len: u64,
}

impl<W: Write> Write for Hashing<W> {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let n = self.inner.write(buf)?;
        self.fnv = self.fnv.bytes(&buf[..n]);
        self.len += n as u64;
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.inner.flush()
    }
}

/// Read the checkpoint at `path` written by a scene with one of the hashes `decks`; returns
/// it and the index of its hash. Every way it can be wrong is an error that says what is
/// wrong, never a panic.
///
/// The payload is read twice from the file, to check its checksum and then to decode it,
/// rather than held whole in memory next to the state decoded from it.
pub fn read<T: DeserializeOwned>(path: &Path, decks: &[u64]) -> Result<(T, usize), Diagnostic> {
    let name = path.display();
    let io = |e: std::io::Error| Diagnostic::error(format!("cannot read checkpoint `{name}`: {e}"));
    let mut file = std::fs::File::open(path).map_err(io)?;
    let size = file.metadata().map_err(io)?.len();
    let mut data = Vec::with_capacity(HEADER);
    (&mut file)
        .take(HEADER as u64)
        .read_to_end(&mut data)
        .map_err(io)?;
    let truncated = |got: u64, want: u64| {
        Diagnostic::error(format!(
            "checkpoint `{name}` is truncated: {got} of {want} bytes"
        ))
        .help("it was cut short after it was written (disk full, a partial copy); use an intact copy, or run the deck from the start")
    };
    if data.len() < MAGIC.len() {
        return Err(if MAGIC.starts_with(&data) {
            truncated(size, HEADER as u64)
        } else {
            not_a_checkpoint(path)
        });
    }
    if &data[..MAGIC.len()] != MAGIC {
        return Err(not_a_checkpoint(path));
    }
    if data.len() < HEADER {
        return Err(truncated(size, HEADER as u64));
    }
    let word = |at: usize, n: usize| {
        let mut b = [0u8; 8];
        b[..n].copy_from_slice(&data[at..at + n]);
        u64::from_le_bytes(b)
    };
    let version = word(MAGIC.len(), 4);
    if version != u64::from(FORMAT_VERSION) {
        return Err(Diagnostic::error(format!(
            "checkpoint `{name}` has format version {version}; this demdeck reads version {FORMAT_VERSION}"
        ))
        .help("continue it with the demdeck that wrote it, or run the deck from the start"));
    }
    let Some(deck) = decks.iter().position(|&d| d == word(MAGIC.len() + 4, 8)) else {
        return Err(Diagnostic::error(format!(
            "checkpoint `{name}` was written by a different deck"
        ))
        .help(
            "a run continues with the deck and `--set` values that wrote its checkpoint; only the stages after the one it was taken in may differ",
        ));
    };
    let len = word(MAGIC.len() + 12, 8);
    let payload = size.saturating_sub(HEADER as u64);
    if payload < len {
        return Err(truncated(size, len.saturating_add(HEADER as u64)));
    }
    let corrupt = |why: String| {
        Diagnostic::error(format!("checkpoint `{name}` is corrupt: {why}"))
            .help("use an intact copy, or run the deck from the start")
    };
    if payload > len {
        return Err(corrupt(format!("{} bytes after its end", payload - len)));
    }
    let mut fnv = Fnv::new();
    let mut rd = std::io::BufReader::with_capacity(1 << 16, &mut file);
    loop {
        let chunk = rd.fill_buf().map_err(io)?;
        if chunk.is_empty() {
            break;
        }
        let n = chunk.len();
        fnv = fnv.bytes(chunk);
        rd.consume(n);
    }
    if fnv.0 != word(MAGIC.len() + 20, 8) {
        return Err(corrupt("checksum mismatch".into()));
    }
    drop(rd);
    file.seek(std::io::SeekFrom::Start(HEADER as u64))
        .map_err(io)?;
    // Intact bytes that do not decode come from a demdeck whose saved structs differ.
    let value = rmp_serde::from_read(std::io::BufReader::new(file)).map_err(|e| {
        Diagnostic::error(format!("checkpoint `{name}` cannot be decoded: {e}"))
            .help("it was written by another build of demdeck (bump FORMAT_VERSION when a saved struct changes); continue it with that build, or run the deck from the start")
    })?;
    Ok((value, deck))
}

fn not_a_checkpoint(path: &Path) -> Diagnostic {
    Diagnostic::error(format!(
        "`{}` is not a demdeck checkpoint",
        path.display()
    ))
    .help("`--restart` takes the file a deck's `restart every DT [file NAME]` writes (default restart.ckpt in the output folder)")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> std::path::PathBuf {
        std::env::temp_dir().join(format!("demdeck-restart-{name}-{}", std::process::id()))
    }

    #[test]
    fn floats_round_trip_bit_for_bit_and_damage_is_named() {
        let p = tmp("roundtrip");
        let v = vec![0.1_f64, -0.0, f64::MIN_POSITIVE / 3.0, f64::NAN, 1e300];
        write(&p, 7, &v).unwrap();
        let (back, at): (Vec<f64>, usize) = read(&p, &[3, 7, 9]).unwrap();
        assert_eq!(at, 1, "the index of the hash it matched");
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&back), bits(&v));
        let msg = |r: Result<(Vec<f64>, usize), Diagnostic>| r.err().unwrap().message;
        assert!(msg(read(&p, &[8, 6])).contains("was written by a different deck"));
        let wrong: Result<(String, usize), Diagnostic> = read(&p, &[7]);
        assert!(wrong.err().unwrap().message.contains("cannot be decoded"));
        let mut data = std::fs::read(&p).unwrap();
        let mut longer = data.clone();
        longer.extend_from_slice(b"xyz");
        std::fs::write(&p, &longer).unwrap();
        assert!(msg(read(&p, &[7])).ends_with("is corrupt: 3 bytes after its end"));
        let n = data.len();
        data[n - 1] ^= 1;
        std::fs::write(&p, &data).unwrap();
        assert!(msg(read(&p, &[7])).ends_with("is corrupt: checksum mismatch"));
        std::fs::write(&p, &data[..n - 3]).unwrap();
        assert!(msg(read(&p, &[7])).contains(&format!("is truncated: {} of {n} bytes", n - 3)));
        std::fs::write(&p, &data[..5]).unwrap();
        assert!(msg(read(&p, &[7])).contains("is truncated: 5 of"));
        std::fs::write(&p, b"hello world, not a checkpoint").unwrap();
        assert!(msg(read(&p, &[7])).ends_with("is not a demdeck checkpoint"));
        let _ = std::fs::remove_file(&p);
    }
}
