//! Files: HDF5 checkpoints (`checkpoint`, typed datasets in [`crate::h5`]), CSV outputs, the XDMF view,
//! `inspect`, and atomic writes (`atomic`, with the test hook `fault`).

pub mod atomic;
pub mod checkpoint;
pub mod csv;
pub mod fault;
pub mod inspect;
pub mod xdmf;
