//! Files: HDF5 checkpoints (`checkpoint`, typed datasets in `h5`).

pub mod checkpoint;
pub mod csv;
pub mod h5;
