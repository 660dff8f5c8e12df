//! Files: HDF5 checkpoints (`checkpoint`, typed datasets in `h5`).

pub mod checkpoint;
pub mod h5;
