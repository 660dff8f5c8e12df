//! # dembreak
//!
//! A discrete-element engine that breaks particles during the simulation (the
//! reference study of a steel ball striking a bed of limestone spheres every 0.5 s).
//!
//! ## Map of the modules, from the foundations up
//!
//! No module uses a module that uses it back (`tests/module_graph.rs` checks it).
//!
//! | module | role |
//! | --- | --- |
//! | [`error`], [`domain`], [`h5`], [`progress`] | errors naming file and key; the periodic box and floor; typed HDF5 datasets; progress lines |
//! | [`simd`], [`team`] | the hot loops' AVX2 compilation beside the baseline, chosen at run time; the worker team that runs a step's chunked loops |
//! | [`contact`] | materials, the pair table, shared geometry, the one contact lifecycle, the kernel configuration, the contact law's slots (normal, damping, tangential, rolling), and the law four pairs at a time in AVX2 lanes |
//! | [`state`] | the restartable state: SoA particle store (one field list), the pair contacts (keys and histories), the ball, the cycle's events and stats, RNG, ledger |
//! | [`scene`] | the scene file: parsing and validation (errors name the key) |
//! | [`neighbor`] | multilevel cell grid, the pair list (workspace: per-sphere margins, per-sphere index over the contacts, results), searches near a point |
//! | [`integrate`] | velocity Verlet's kicks and drift, with the work they book |
//! | [`forces`] | the deterministic parallel pair pass and particle pass |
//! | [`bed`] | the bed: spheres the floor carries through force-bearing contacts (union–find) |
//! | [`strike`] | the ball's contacts (candidates from the grid), placement and strike events |
//! | [`energy`] | elastic energy of contacts (ledger, fracture sink) |
//! | [`breakage`] | Vogel–Peukert probability, fragment sizes, and the serial commit |
//! | [`setup`] | what a run derives from its scene once, and the initial state |
//! | [`io`] | HDF5 checkpoints, CSV outputs, XDMF views, `inspect` |
//! | [`sim`] | the pipeline: a step's stages, the strike cycle, ledger, guards |
//! | [`run`] | the driver behind `dembreak run` / `extend`: settle, strike cycles, outputs, interrupts |
//! | [`campaign`] | ensembles of runs: the campaign file, members that resume, the local runner, the Slurm script |
//! | [`analysis`] | `dembreak analyze`: kinetics fits with bootstrap intervals, energy spectra, size distributions, PBM check, plots |
//! | [`fixtures`] | fixed-seed beds for tests and benches |
//! | [`peer`] | start states shared with LAMMPS for side-by-side timing |
//!
//! A step ([`sim::Simulation::step`]) runs seven stages, listed in [`sim`]: kick and drift,
//! neighbour update, pair pass, ball contacts, particle sums and closing kick, events, commit;
//! then the guards (non-finite, below the floor, speed, energy residual).
//!
//! Determinism: every floating-point sum has a fixed order (per-particle sums over the pair list's
//! index in slot order; per-chunk results combined in chunk order, with chunk boundaries that
//! do not depend on the thread count), so results are bit-identical for any thread count and
//! for either compilation of the hot loops.

#![warn(clippy::too_many_lines)]
#![warn(missing_docs)]

pub mod analysis;
pub mod bed;
pub mod breakage;
pub mod campaign;
pub mod contact;
pub mod domain;
pub mod energy;
pub mod error;
pub mod fixtures;
pub mod forces;
pub mod h5;
pub mod integrate;
pub mod io;
pub mod neighbor;
pub mod peer;
pub mod progress;
pub mod run;
pub mod scene;
pub mod setup;
pub mod sim;
pub mod simd;
pub mod state;
pub mod strike;
pub mod team;
