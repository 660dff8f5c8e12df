//! The kernels' configuration: which contact slots and which bookkeeping a scene needs, as one
//! type parameter chosen once per call from run-time switches ([`dispatch`]), so that what a
//! scene does not need is compiled out of the force loop. The pair pass, the particle pass and
//! the ball's contacts all take it; this is the one dispatch table.

use super::Features;

/// A kernel configuration (see [`Config`]).
pub trait Kernel: 'static {
    /// Some pair has friction: tangential springs are evaluated.
    const TANGENTIAL: bool;
    /// Some pair has rolling friction: rolling torques are evaluated.
    const ROLLING: bool;
    /// Particle–particle contact openings are recorded (breakage from contact events).
    const OPENINGS: bool;
    /// The scene breaks particles: sibling offsets are honoured.
    const OFFSETS: bool;
    /// The domain has a floor.
    const FLOOR: bool;
}

/// The configuration with these switches (tangential, rolling, openings, offsets, floor).
pub struct Config<const T: bool, const R: bool, const O: bool, const S: bool, const F: bool>;

impl<const T: bool, const R: bool, const O: bool, const S: bool, const F: bool> Kernel for Config<T, R, O, S, F> {
    const TANGENTIAL: bool = T;
    const ROLLING: bool = R;
    const OPENINGS: bool = O;
    const OFFSETS: bool = S;
    const FLOOR: bool = F;
}

/// The run-time switches a configuration is chosen from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Switches {
    /// The contact slots in use.
    pub features: Features,
    /// See [`Kernel::OPENINGS`].
    pub openings: bool,
    /// See [`Kernel::OFFSETS`].
    pub offsets: bool,
    /// See [`Kernel::FLOOR`].
    pub floor: bool,
}

/// Work generic over the kernel configuration, run by [`dispatch`].
pub trait Job {
    /// What the work returns.
    type Out;
    /// Do the work with configuration `K`.
    fn run<K: Kernel>(self) -> Self::Out;
}

/// Run `job` with the configuration the switches `s` choose.
#[inline]
pub fn dispatch<J: Job>(s: Switches, job: J) -> J::Out {
    match (s.features.tangential, s.features.rolling) {
        (false, false) => with_openings::<J, false, false>(s, job),
        (true, false) => with_openings::<J, true, false>(s, job),
        (false, true) => with_openings::<J, false, true>(s, job),
        (true, true) => with_openings::<J, true, true>(s, job),
    }
}

#[inline]
fn with_openings<J: Job, const T: bool, const R: bool>(s: Switches, job: J) -> J::Out {
    if s.openings {
        with_offsets::<J, T, R, true>(s, job)
    } else {
        with_offsets::<J, T, R, false>(s, job)
    }
}

#[inline]
fn with_offsets<J: Job, const T: bool, const R: bool, const O: bool>(s: Switches, job: J) -> J::Out {
    if s.offsets {
        with_floor::<J, T, R, O, true>(s, job)
    } else {
        with_floor::<J, T, R, O, false>(s, job)
    }
}

#[inline]
fn with_floor<J: Job, const T: bool, const R: bool, const O: bool, const S: bool>(s: Switches, job: J) -> J::Out {
    if s.floor {
        job.run::<Config<T, R, O, S, true>>()
    } else {
        job.run::<Config<T, R, O, S, false>>()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    struct Read;
    impl Job for Read {
        type Out = [bool; 5];
        fn run<K: Kernel>(self) -> [bool; 5] {
            [K::TANGENTIAL, K::ROLLING, K::OPENINGS, K::OFFSETS, K::FLOOR]
        }
    }

    #[test]
    fn every_switch_combination_reaches_its_configuration() {
        for bits in 0..32u32 {
            let b = |k: u32| bits & (1 << k) != 0;
            let s = Switches {
                features: Features { tangential: b(0), rolling: b(1) },
                openings: b(2),
                offsets: b(3),
                floor: b(4),
            };
            assert_eq!(dispatch(s, Read), [b(0), b(1), b(2), b(3), b(4)]);
        }
    }
}
