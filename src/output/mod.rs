//! Outputs: HDF5 particle dumps with an XDMF sidecar, and summary.json.

pub mod h5;
pub mod plot;
pub mod summary;
pub mod xdmf;
