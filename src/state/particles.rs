//! The particle store: structure of arrays, one declared field list.
//!
//! [`particle_fields!`] is the only place the per-particle fields are named. Adding, removing,
//! reordering and saving all follow from it: a field added there is carried through breakage
//! commits, reorders and checkpoints with no other edit.

use glam::DVec3;

/// Moment of inertia of a solid sphere over `m r²`.
pub const SOLID_SPHERE_INERTIA: f64 = 0.4;

/// Moment of inertia of a solid sphere of mass `m` and radius `r`, `2/5 m r²` (kg·m²).
#[inline]
pub fn sphere_inertia(m: f64, r: f64) -> f64 {
    SOLID_SPHERE_INERTIA * m * r * r
}

/// A per-particle field type: plain data that a checkpoint stores as a numeric dataset.
pub trait FieldValue: Copy + Default + Send + Sync + 'static {}
impl FieldValue for u64 {}
impl FieldValue for u32 {}
impl FieldValue for u8 {}
impl FieldValue for f64 {}
impl FieldValue for DVec3 {}

/// Visitor over every field (read-only), used by the checkpoint writer.
pub trait FieldVisitor {
    /// Visit field `name` (unit `unit`).
    fn visit<T: FieldValue + crate::h5::H5Field>(&mut self, name: &'static str, unit: &'static str, data: &[T]);
}

/// Visitor over every field (mutable), used by the checkpoint reader.
pub trait FieldVisitorMut {
    /// Visit field `name`.
    fn visit<T: FieldValue + crate::h5::H5Field>(&mut self, name: &'static str, data: &mut Vec<T>);
}

macro_rules! particle_fields {
    ($( $(#[doc = $doc:literal])* $name:ident : $ty:ty, $unit:literal; )*) => {
        /// All particles, one `Vec` per field, index-aligned. See the field list in
        /// `src/state/particles.rs` for meanings and units.
        #[derive(Debug, Clone, Default, PartialEq)]
        pub struct Particles {
            $( $(#[doc = $doc])* pub $name: Vec<$ty>, )*
        }

        /// One particle's values, for building and appending.
        #[derive(Debug, Clone, Copy, Default, PartialEq)]
        pub struct ParticleRecord {
            $( $(#[doc = $doc])* pub $name: $ty, )*
        }

        impl Particles {
            /// Field names, in declaration order (= checkpoint dataset names).
            pub const FIELDS: &'static [&'static str] = &[$(stringify!($name)),*];

            /// Append one particle.
            pub fn push(&mut self, p: ParticleRecord) {
                $( self.$name.push(p.$name); )*
            }

            /// The values of particle `k`.
            pub fn get(&self, k: usize) -> ParticleRecord {
                ParticleRecord { $( $name: self.$name[k], )* }
            }

            /// Reorder: new particle `k` is old particle `order[k]`. `order` is a permutation
            /// (or a selection, which also drops particles).
            pub fn permute(&mut self, order: &[usize]) {
                $( self.$name = order.iter().map(|&k| self.$name[k]).collect(); )*
            }

            /// Keep particles whose `keep` flag is set, in order.
            pub fn retain(&mut self, keep: &[bool]) {
                $( {
                    let mut it = keep.iter();
                    self.$name.retain(|_| *it.next().unwrap());
                } )*
            }

            /// Reserve room for `extra` more particles in every field.
            pub fn reserve(&mut self, extra: usize) {
                $( self.$name.reserve(extra); )*
            }

            /// True when every field has the same length.
            pub fn is_consistent(&self) -> bool {
                let n = self.len();
                true $( && self.$name.len() == n )*
            }

            /// Visit every field with its name and unit.
            pub fn visit<V: FieldVisitor>(&self, v: &mut V) {
                $( v.visit(stringify!($name), $unit, &self.$name); )*
            }

            /// Visit every field mutably (to fill it from a file).
            pub fn visit_mut<V: FieldVisitorMut>(&mut self, v: &mut V) {
                $( v.visit(stringify!($name), &mut self.$name); )*
            }

            /// Field documentation: (name, unit, meaning), for the schema.
            pub fn field_docs() -> Vec<(&'static str, &'static str, &'static str)> {
                vec![$( (stringify!($name), $unit, concat!($($doc),*).trim_ascii()) ),*]
            }
        }
    };
}

particle_fields! {
    /// Stable id, unique over the run (fragments get fresh ids from the id counter).
    id: u64, "-";
    /// Id of the particle this one broke from; 0 for feed particles.
    parent: u64, "-";
    /// Index into the scene's materials, in name order.
    material: u32, "-";
    /// Radius R (m).
    radius: f64, "m";
    /// Mass m (kg).
    mass: f64, "kg";
    /// Centre x (m); x and y lie in [0, L) in a periodic box.
    position: DVec3, "m";
    /// Velocity v (m/s).
    velocity: DVec3, "m/s";
    /// Angular velocity ω (rad/s).
    angular_velocity: DVec3, "rad/s";
    /// Total force at the last evaluation (N), including gravity; the next half-kick uses it.
    force: DVec3, "N";
    /// Total torque at the last evaluation (N·m).
    torque: DVec3, "N*m";
    /// Tangential spring ξ of the floor contact (m).
    floor_xi: DVec3, "m";
    /// 1 while touching the floor (the floor contact's history exists).
    floor_touch: u8, "-";
    /// Tangential spring ξ of the ball contact (m).
    ball_xi: DVec3, "m";
    /// 1 while touching the ball.
    ball_touch: u8, "-";
    /// Force-free overlap with the ball (m): a fragment born overlapping the ball pushes only
    /// beyond it, and it only falls as the two separate (the sibling offset rule); 0 otherwise.
    ball_offset: f64, "m";
    /// Force-free overlap with the floor (m), as `ball_offset`.
    floor_offset: f64, "m";
    /// Energy ledger (J): the work the next opening half-kick will do with the last forces'
    /// normal damping (x), tangential (y) and rolling (z) parts, already booked.
    open_work: DVec3, "J";
    /// Strength quantile u in [0, 1), drawn once at birth when `breakage.strength = "sphere"`
    /// (a strike event breaks the sphere when S(W_m) ≥ u); 0 otherwise, and unused.
    strength: f64, "-";
}

/// Fields added to format version 1 after its first release: a file without them is read with
/// zeros (no offsets), which is what the older engine simulated.
pub const OPTIONAL_FIELDS: &[&str] = &["ball_offset", "floor_offset", "open_work", "strength"];

impl Particles {
    /// Number of particles.
    pub fn len(&self) -> usize {
        self.id.len()
    }

    /// No particle.
    pub fn is_empty(&self) -> bool {
        self.id.is_empty()
    }

    /// Moment of inertia of particle `k` (kg·m²): 2/5 m R².
    #[inline]
    pub fn inertia(&self, k: usize) -> f64 {
        sphere_inertia(self.mass[k], self.radius[k])
    }

    /// Total mass (kg), summed in index order.
    pub fn total_mass(&self) -> f64 {
        self.mass.iter().sum()
    }

    /// Linear momentum (kg·m/s).
    pub fn momentum(&self) -> DVec3 {
        self.mass.iter().zip(&self.velocity).map(|(m, v)| *m * *v).sum()
    }

    /// Kinetic energy, translation + rotation (J).
    pub fn kinetic_energy(&self) -> f64 {
        (0..self.len())
            .map(|k| {
                0.5 * self.mass[k] * self.velocity[k].length_squared()
                    + 0.5 * self.inertia(k) * self.angular_velocity[k].length_squared()
            })
            .sum()
    }

    /// Smallest radius present (m); infinity when empty.
    pub fn min_radius(&self) -> f64 {
        self.radius.iter().copied().fold(f64::INFINITY, f64::min)
    }

    /// Largest radius present (m); 0 when empty.
    pub fn max_radius(&self) -> f64 {
        self.radius.iter().copied().fold(0.0, f64::max)
    }
}
