//! Files: HDF5 checkpoints (`checkpoint`, typed datasets in [`crate::h5`]), CSV outputs, the XDMF view,
//! and `inspect`.

pub mod checkpoint;
pub mod csv;
pub mod inspect;
pub mod xdmf;
