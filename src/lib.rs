//! # dembreak
//!
//! A discrete-element engine that breaks particles during the simulation (SPEC: the
//! reference study of a steel ball striking a bed of limestone spheres every 0.5 s).
//!
//! ## Map of the modules, in the order of a step
//!
//! | module | role |
//! | --- | --- |
//! | [`scene`] | the scene file: parsing, validation (errors name the key), building the initial state |
//! | [`state`] | the restartable state: SoA particle store (one field list), RNG, clock, ledgers |
//! | [`domain`] | periodic box: wrap, minimum image, floor |
//! | [`neighbor`] | multilevel cell grid, pair list with per-sphere margins and contact history, CSR index |
//! | [`contact`] | pair table, shared geometry, normal / tangential / rolling slots |
//! | [`forces`] | the deterministic parallel force loop and the velocity-Verlet kicks |
//! | [`sim`] | the pipeline: one step, canonical reorders, energy diagnostics |
//! | [`breakage`] | Vogel–Peukert probability, fragment sizes, and the serial commit phase |
//! | [`strike`] | the ball, its strike cycle and strike events |
//! | [`run`] | the driver behind `dembreak run` / `extend`: settle, strike cycles, outputs, interrupts |
//! | [`io`] | HDF5 checkpoints, CSV outputs, XDMF views, `inspect` |
//! | [`analysis`] | `dembreak analyze`: kinetics fits with bootstrap intervals, energy spectra, size distributions, PBM check, plots |
//!
//! A step ([`sim::Simulation::step`]) is [`sim::Simulation::advance`], the dynamics: half-kick and
//! drift ([`forces::kick_drift`]) → pair-list update if a sphere moved more than its margin
//! ([`neighbor::PairList::update`]) → per-pair contact pass ([`forces::pair_pass`]) → ball
//! contacts and strike events ([`strike::contacts`]) → per-particle sums, floor, gravity,
//! rolling limiter, closing half-kick and the energy ledger's work ([`forces::particle_pass`]);
//! then [`sim::Simulation::end_step`]: record the strike events, replace doomed spheres whose
//! ball overlap stopped growing, find crushed spheres, decide the new strike events' breakage
//! (doom them), and commit ([`breakage::commit`], which ends at a canonical point,
//! [`sim::Simulation::canonicalize`]); last, the guards (non-finite, below the floor, speed,
//! energy residual).
//!
//! Determinism: every floating-point sum has a fixed order (per-particle sums over the CSR
//! index in slot order), so results are bit-identical for any thread count.

#![warn(missing_docs)]

pub mod analysis;
pub mod breakage;
pub mod contact;
pub mod domain;
pub mod energy;
pub mod error;
pub mod fixtures;
pub mod forces;
pub mod h5;
pub mod io;
pub mod neighbor;
pub mod progress;
pub mod run;
pub mod scene;
pub mod setup;
pub mod sim;
pub mod state;
pub mod strike;
