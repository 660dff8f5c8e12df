//! The guards (docs/physics.md, "Guards"): stop a run whose step went wrong, with the reason.

use super::{Simulation, RESIDUAL_EVERY, RESIDUAL_LIMIT};
use crate::error::SimError;
use crate::forces::PassSummary;
use crate::scene::LostPolicy;

impl Simulation {
    /// Stop the run when the step went wrong (docs/physics.md, "Guards"): a non-finite value, a sphere
    /// entirely below the floor, a speed above [`super::SPEED_LIMIT_FACTOR`] × the impact speed (or
    /// [`super::SPEED_LIMIT`] without a ball), or an energy residual above [`RESIDUAL_LIMIT`] of the
    /// energy in play (checked every [`RESIDUAL_EVERY`] steps). The reason is kept in
    /// `guard_tripped` so the driver can write `diagnostic.h5`.
    pub(super) fn guard(&mut self, summary: &PassSummary) -> Result<(), SimError> {
        if summary.bad.is_some() && self.setup.scene.run.lost == LostPolicy::Drop {
            self.drop_lost()?;
        }
        let p = &self.state.particles;
        let step = self.state.step;
        // The commit may have crushed the sphere the pass found below the floor (indices have
        // changed since): look again.
        let bad = summary.bad.and_then(|_| {
            (0..p.len()).find(|&k| {
                !(p.position[k].is_finite() && p.velocity[k].is_finite() && p.angular_velocity[k].is_finite())
                    || (self.setup.domain.floor.is_some() && p.position[k].z + p.radius[k] < 0.0)
            })
        });
        let reason = if let Some(k) = bad {
            let what = if p.position[k].is_finite() && p.velocity[k].is_finite() && p.angular_velocity[k].is_finite() {
                format!("lies entirely below the floor (top at z = {:.3e} m)", p.position[k].z + p.radius[k])
            } else {
                format!(
                    "has a non-finite value (position {}, velocity {}, angular velocity {})",
                    p.position[k], p.velocity[k], p.angular_velocity[k]
                )
            };
            Some(format!("particle {} {what} at step {step}", p.id[k]))
        } else if summary.max_v2 > self.speed_limit * self.speed_limit && self.max_speed() > self.speed_limit {
            let k =
                (0..p.len()).max_by(|&a, &b| p.velocity[a].length().total_cmp(&p.velocity[b].length())).unwrap_or(0);
            Some(format!(
                "particle {} moves at {:.4e} m/s at step {step}, above the stability limit {:.4e} m/s: the step is \
                 unstable (try a smaller time.step_factor)",
                p.id[k],
                p.velocity[k].length(),
                self.speed_limit
            ))
        } else if self.state.ledger.started && step.is_multiple_of(RESIDUAL_EVERY) {
            self.residual_guard()
        } else {
            None
        };
        match reason {
            Some(r) => {
                self.guard_tripped = Some(r.clone());
                Err(SimError(r))
            }
            None => Ok(()),
        }
    }

    /// The residual guard's reason, if the residual is too large.
    fn residual_guard(&self) -> Option<String> {
        let residual = self.energy_residual();
        let in_play = self.energy_in_play();
        (residual.abs() > RESIDUAL_LIMIT * in_play).then(|| {
            let k = self.state.particles.velocity.iter().enumerate().max_by(|a, b| a.1.length().total_cmp(&b.1.length()));
            let fastest = k.map_or(String::new(), |(k, v)| {
                format!(" (fastest: particle {} at {:.3e} m/s)", self.state.particles.id[k], v.length())
            });
            format!(
                "energy residual {residual:.4e} J at step {}, above {RESIDUAL_LIMIT} of the {in_play:.4e} J in play{fastest}: \
                 the step is unstable (try a smaller time step: time.step_factor or time.step)",
                self.state.step
            )
        })
    }

    /// The energy the residual guard compares with (J): the ball's energy fed in so far plus
    /// the total energy at the ledger's start (the bed's, before any strike; without a ball,
    /// that alone).
    pub fn energy_in_play(&self) -> f64 {
        let l = &self.state.ledger;
        (l.ball_added + l.e0.abs()).max(f64::MIN_POSITIVE)
    }

    /// Check the residual guard now (at a cycle's end, say).
    pub fn check_residual(&mut self) -> Result<(), SimError> {
        if !self.state.ledger.started {
            return Ok(());
        }
        match self.residual_guard() {
            Some(r) => {
                self.guard_tripped = Some(r.clone());
                Err(SimError(r))
            }
            None => Ok(()),
        }
    }

    /// `run.lost = "drop"`: remove the spheres (with finite values) that lie entirely below the
    /// floor. Each one's mass and momentum join the fines, its kinetic and potential energy the
    /// ledger's fines, its contacts' elastic energy the crush energy (it is destroyed), and its
    /// booked opening kick is taken back; then a new dt and a canonical reorder, as after a
    /// breakage commit.
    fn drop_lost(&mut self) -> Result<(), SimError> {
        if self.setup.domain.floor.is_none() {
            return Ok(());
        }
        let p = &self.state.particles;
        let lost: Vec<usize> = (0..p.len())
            .filter(|&k| p.position[k].is_finite() && p.velocity[k].is_finite() && p.position[k].z + p.radius[k] < 0.0)
            .collect();
        if lost.is_empty() {
            return Ok(());
        }
        let mut keep = vec![true; p.len()];
        for &k in &lost {
            let (n, t) = {
                let s = &self.setup;
                let gone = |j: usize| !keep[j];
                crate::energy::contact_energy_parts_except(&self.state, &self.pairs, &s.table, &s.domain, k, &gone)
            };
            let d = 2.0 * self.state.particles.radius[k];
            let class = crate::breakage::size_class(&self.setup.classes.sieves, self.setup.classes.feed_diameter, d);
            let m = self.state.particles.mass[k];
            self.state.losses.book(class, crate::state::Channel::Lost, m);
            crate::breakage::commit::book_to_fines(&mut self.state, k, (n, t), self.setup.domain.gravity);
            self.state.stats.lost += 1;
            keep[k] = false;
        }
        crate::breakage::commit::replace_particles(&mut self.state, &mut self.pairs, &keep, Vec::new());
        self.renew_dt(&Default::default());
        self.canonicalize()
    }
}
