//! Cross-checking with LIGGGHTS 3.8: [`export`] writes a LIGGGHTS script and data file that
//! run the same scene (same initial particles, same per-pair contact constants), [`dump`]
//! reads LIGGGHTS `dump custom` text and demdeck HDF5 dumps into one owned frame type so a
//! single comparison serves both codes.

pub mod dump;
pub mod export;
mod mesh;

pub use dump::{DumpError, Frame, read_custom, read_h5};
pub use export::{ExportError, ExportReport, export};
