//! The strike cycle's records: strike events, the cycle's statistics and the particles
//! doomed at their strike event (all saved in checkpoints).

/// A strike event, as recorded in `collisions.csv`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct StrikeEvent {
    /// The strike (1-based).
    pub impact: u64,
    /// Simulated time of the event (s).
    pub time: f64,
    /// Id of the struck particle.
    pub particle_id: u64,
    /// Diameter of the struck particle (m).
    pub diameter: f64,
    /// V_n = |(v_ball − v_p)·n| at the step the contact opened (m/s).
    pub normal_speed: f64,
    /// W_m = ½ V_n² (J/kg).
    pub specific_energy: f64,
    /// E_c = W_m · m_p (J).
    pub energy: f64,
    /// The particle broke.
    pub broke: bool,
    /// Fragments it broke into.
    pub fragments: u32,
    /// Energy the breakage's commit added (J): kinetic change + Hertz energy of the fragments'
    /// start overlaps; see the breakage commit.
    pub injected_energy: f64,
    /// Elastic energy of the parent's contacts, dropped with it at the commit (J).
    pub released_energy: f64,
    /// Fragments per sieve class: entry k counts fragments of diameter `sieves[k] · d_feed`.
    pub fragments_by_sieve: [u32; MAX_SIEVES],
}

/// Most sieves a scene may list (the size of a strike event's per-sieve fragment counts).
pub const MAX_SIEVES: usize = 8;

/// Diagnostics gathered while stepping.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Stats {
    /// Deepest overlap over the smaller radius since the last reset.
    pub max_overlap_ratio: f64,
    /// Breakages whose α had to be clamped positive since the last reset.
    pub alpha_clamps: u64,
    /// Breakages not applied because a fragment found no room inside its crushed parent.
    pub placement_skips: u64,
    /// Breakages whose fragments were placed by the crushed-parent fallback (every particle
    /// overlapping the parent treated as a relative).
    pub crushed_placements: u64,
    /// Breakages from particle–particle contact openings (`breakage.events = "all"`).
    pub contact_breakages: u64,
    /// Breakages whose fragments could only be placed with offsets against the ball or the
    /// floor as well (a parent pressed into them at peak compression).
    pub offset_placements: u64,
    /// Breakages where some fragments had no place outside the ball and above the floor and
    /// joined the fines instead (fewer fragments).
    pub fines_placements: u64,
    /// The ball's kinetic energy when placed at the cycle's start (J).
    pub ball_energy_in: f64,
    /// The ball's kinetic energy when it left play (J); see `ball_left`.
    pub ball_energy_out: f64,
    /// The ball has left play in this cycle (it rose clear of every particle).
    pub ball_left: bool,
    /// Height the ball was raised at placement to clear spheres in flight (m).
    pub ball_raised: f64,
    /// Spheres crushed (docs/physics.md, "Breakage"): broken with S = 1, or turned to fines.
    pub crushed: u64,
    /// Elastic energy of the crushed spheres' contacts (J).
    pub crush_energy: f64,
    /// Spheres dropped below the floor (`run.lost = "drop"`).
    pub lost: u64,
    /// Most spheres engulfed at once (centre inside another body: force-bearing overlap
    /// above the smaller radius, or the centre below the floor).
    pub engulfed: u64,
    /// Highest sphere top in the bed at the cycle's start (m); see [`crate::bed`].
    pub bed_top: f64,
    /// The ball's speed when it first touched a bed sphere in this cycle (m/s); negative until
    /// it has.
    pub ball_speed_at_bed: f64,
    /// The ball's kinetic energy then (J).
    pub ball_energy_at_bed: f64,
    /// Strike events on spheres outside the bed before the ball first touched the bed.
    pub flier_strikes: u64,
    /// Share of the particle mass outside the bed at the cycle's start.
    pub flier_mass_share: f64,
    /// 1 if the ball had to be held (moved at a prescribed speed) to reach the bed at
    /// `impact_speed`; see [`crate::strike::place`].
    pub ball_held: u64,
}

/// The ways a sphere enters or leaves its size class, as `losses.csv` books them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Channel {
    /// Fragments arriving from a larger parent (broken at a strike event or crushed).
    Gained = 0,
    /// Broken at a strike event (or at a particle–particle opening with `breakage.events = "all"`).
    Struck = 1,
    /// Crushed (pressed deeper than its radius): broken with S = 1, or turned to fines.
    Crushed = 2,
    /// A fragment that found no place inside its parent and joined the fines (booked in the
    /// class it would have had; it is also booked as gained).
    ToFines = 3,
    /// Dropped below the floor (`run.lost = "drop"`).
    Lost = 4,
}

/// The channels in `losses.csv` order, with their names.
pub const CHANNELS: [(Channel, &str); 5] = [
    (Channel::Gained, "gained"),
    (Channel::Struck, "struck"),
    (Channel::Crushed, "crushed"),
    (Channel::ToFines, "to_fines"),
    (Channel::Lost, "lost"),
];

/// Spheres and mass moved by each channel of each size class in the current cycle: entry
/// `class * 5 + channel`. For every class, mass change over the cycle = gained − the others.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Losses {
    /// Spheres.
    pub count: Vec<u64>,
    /// Mass (kg).
    pub mass: Vec<f64>,
}

impl Losses {
    /// Book one sphere of `mass` in `class` through `channel`.
    pub fn book(&mut self, class: usize, channel: Channel, mass: f64) {
        let i = class * CHANNELS.len() + channel as usize;
        if self.count.len() <= i {
            let n = (class + 1) * CHANNELS.len();
            self.count.resize(n, 0);
            self.mass.resize(n, 0.0);
        }
        self.count[i] += 1;
        self.mass[i] += mass;
    }

    /// (spheres, mass) of `class` through `channel`.
    pub fn get(&self, class: usize, channel: Channel) -> (u64, f64) {
        let i = class * CHANNELS.len() + channel as usize;
        (self.count.get(i).copied().unwrap_or(0), self.mass.get(i).copied().unwrap_or(0.0))
    }
}

/// A particle that the breakage draw has broken at its strike event, still whole until its
/// ball contact stops loading (docs/physics.md, "Breakage").
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Doomed {
    /// Stable id of the particle.
    pub id: u64,
    /// W_m of its strike event (J/kg): sizes the fragments.
    pub w_m: f64,
    /// Index of its strike event in the cycle's event list.
    pub event: u64,
    /// Geometric ball overlap δ at the end of the last step (m).
    pub delta: f64,
}
