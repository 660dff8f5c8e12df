//! A team of worker threads that stays with a simulation from step to step: the parallel
//! loops of a step (kick and drift, the pair list's searches, the pair pass, the particle pass)
//! are handed to it instead of each being a rayon fork–join.
//!
//! Why: a step of a few thousand spheres takes 0.1–3 ms, and a rayon region costs a wake-up of
//! the sleeping workers (a futex round trip, tens of µs on a VM) at every stage; with two
//! threads the kick and drift was slower than with one. The team's workers spin, then yield,
//! for a while after each job before they sleep, so the next stage's job (microseconds later)
//! finds them awake.
//!
//! Determinism: a loop is split into chunks whose boundaries do not depend on the number of
//! threads; each chunk is run exactly once, by one worker, and writes only its own outputs (a
//! per-chunk result slot, its own slice); results are combined in chunk order by the caller.
//! Which worker runs which chunk changes nothing. Each member claims its own contiguous block
//! of chunks first, so it meets the same particles from step to step, then helps with the
//! others' blocks, so a worker descheduled by a loaded machine holds nothing up.
//!
//! [`for_chunks`] uses the team installed on this thread ([`install`]); without one it uses
//! rayon when called inside a rayon pool (so callers outside a simulation keep their
//! parallelism) and runs serially otherwise (the team's own workers: no nesting).

use std::cell::{Cell, UnsafeCell};
use std::panic::{catch_unwind, AssertUnwindSafe};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A waiting worker spins this long after a job before it yields the core.
const SPIN: Duration = Duration::from_micros(50);
/// ... and yields until this long before it sleeps.
const YIELD: Duration = Duration::from_millis(2);

type Job = *const (dyn Fn(usize) + Sync);

/// `gate`: the job's epoch in the upper 32 bits, [`OPEN`] while workers may join it, and the
/// number of workers inside it in the bits below.
const OPEN: u64 = 1 << 31;
const ACTIVE: u64 = OPEN - 1;

struct Inner {
    gate: AtomicU64,
    /// Members (leader and workers).
    members: usize,
    /// The job's chunks, split into one contiguous block per member.
    blocks: Vec<Block>,
    /// Workers asleep (or about to be) on `wake`.
    sleepers: AtomicUsize,
    stop: AtomicBool,
    panicked: AtomicBool,
    /// The current job, written by the leader before it opens the gate.
    job: UnsafeCell<Option<Job>>,
    /// Whether the current job runs its chunks in `placement`'s order (written with `job`).
    placed: UnsafeCell<bool>,
    /// The chunks of a job of `placement.len()` chunks, in the order the members' blocks cover
    /// them ([`Team::place`]); written only between jobs (`&mut Team`).
    placement: UnsafeCell<Vec<u32>>,
    lock: Mutex<()>,
    wake: Condvar,
}

// SAFETY: `job` is written only by the leader while the gate is closed with no worker inside,
// and read by a worker only after it joined the open gate (Acquire on the gate, whose opening
// the leader published with Release after writing the job).
unsafe impl Sync for Inner {}
unsafe impl Send for Inner {}

/// A leader (the thread that calls [`Team::for_chunks`]) and `threads − 1` workers. The chunks
/// of a job are split into one contiguous block per member, which that member claims first
/// (cache affinity from step to step); a member that has finished its block claims what is
/// left of the others'. So a worker that the operating system has not scheduled (a loaded
/// machine) delays nothing: the others run its block, and the leader returns once no worker
/// is inside the job.
pub struct Team {
    inner: Arc<Inner>,
    workers: Vec<JoinHandle<()>>,
    /// The team runs one job at a time: a second leader (or a nested call) runs serially.
    busy: AtomicBool,
}

impl std::fmt::Debug for Team {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Team({} threads)", self.size())
    }
}

/// The most threads a team has (a block counter each).
const MAX_THREADS: usize = 64;

/// A block's claim counter, on a cache line of its own.
#[repr(align(128))]
#[derive(Default)]
struct Block {
    next: AtomicUsize,
    end: AtomicUsize,
}

/// Claim chunks and run them until none is left: member `w` first claims its own block (the
/// same chunks as at the last job of the same size: its particles stay in its caches), then
/// what is left of the others'.
#[inline]
fn claim(inner: &Inner, w: usize, f: &(dyn Fn(usize) + Sync)) {
    let t = inner.members;
    // SAFETY: written by the leader before it opened the gate, read inside it.
    let placement = unsafe { (*inner.placed.get()).then(|| &*inner.placement.get()) };
    for i in 0..t {
        let b = &inner.blocks[(w + i) % t];
        let end = b.end.load(Ordering::Relaxed);
        loop {
            let c = b.next.fetch_add(1, Ordering::Relaxed);
            if c >= end {
                break;
            }
            f(placement.map_or(c, |p| p[c] as usize));
        }
    }
}

impl Team {
    /// A team of `threads` (at least 1: the leader alone, which spawns nothing).
    pub fn new(threads: usize) -> std::io::Result<Team> {
        let inner = Arc::new(Inner {
            gate: AtomicU64::new(0),
            members: threads.clamp(1, MAX_THREADS),
            blocks: (0..threads.clamp(1, MAX_THREADS)).map(|_| Block::default()).collect(),
            sleepers: AtomicUsize::new(0),
            stop: AtomicBool::new(false),
            panicked: AtomicBool::new(false),
            job: UnsafeCell::new(None),
            placed: UnsafeCell::new(false),
            placement: UnsafeCell::new(Vec::new()),
            lock: Mutex::new(()),
            wake: Condvar::new(),
        });
        let mut workers = Vec::new();
        for w in 1..inner.members {
            let inner = Arc::clone(&inner);
            let h = std::thread::Builder::new()
                .name(format!("dembreak-team-{w}"))
                .stack_size(8 << 20)
                .spawn(move || work(&inner, w))?;
            workers.push(h);
        }
        Ok(Team { inner, workers, busy: AtomicBool::new(false) })
    }

    /// From now on, a job of `placement.len()` chunks gives its members' blocks the chunks in
    /// this order (a permutation of `0..len`): member `w` first claims
    /// `placement[w·len/t..(w+1)·len/t]`. Which member runs a chunk changes no result; the
    /// placement decides which data stays in which core's caches. An empty one (or a job of
    /// another size) keeps the chunks in index order.
    pub fn place(&mut self, placement: Vec<u32>) {
        debug_assert!({
            let mut seen = vec![false; placement.len()];
            placement.iter().all(|&c| !std::mem::replace(&mut seen[c as usize], true))
        });
        // SAFETY: `&mut self`: no job runs, so no worker reads the placement.
        unsafe { *self.inner.placement.get() = placement };
    }

    /// Threads in the team, the leader included.
    pub fn size(&self) -> usize {
        self.workers.len() + 1
    }

    /// Run `f(c)` for every chunk `c` in `0..chunks`, each once, on the leader and whichever
    /// workers are awake; returns when all chunks are done. A panic in a chunk is raised here
    /// after the job has ended.
    pub fn for_chunks(&self, chunks: usize, f: &(dyn Fn(usize) + Sync)) {
        if chunks <= 1 || self.workers.is_empty() || self.busy.swap(true, Ordering::Acquire) {
            (0..chunks).for_each(f);
            return;
        }
        let inner = &*self.inner;
        // SAFETY: erases the lifetime of `f`: the gate is closed and empty before this
        // function returns, and a worker reads `job` only inside the open gate.
        unsafe { *inner.job.get() = Some(std::mem::transmute::<&(dyn Fn(usize) + Sync), Job>(f)) };
        // SAFETY: as for `job`: no worker is inside the gate.
        unsafe { *inner.placed.get() = (*inner.placement.get()).len() == chunks };
        let t = inner.members;
        for (b, block) in inner.blocks.iter().enumerate() {
            block.next.store(b * chunks / t, Ordering::Relaxed);
            block.end.store((b + 1) * chunks / t, Ordering::Relaxed);
        }
        let epoch = (inner.gate.load(Ordering::Relaxed) >> 32) + 1;
        inner.gate.store(epoch << 32 | OPEN, Ordering::SeqCst);
        if inner.sleepers.load(Ordering::SeqCst) > 0 {
            let _g = inner.lock.lock().unwrap_or_else(|e| e.into_inner());
            inner.wake.notify_all();
        }
        let mine = catch_unwind(AssertUnwindSafe(|| claim(inner, 0, f)));
        // Close the gate (no worker joins from now on) and wait for those inside.
        inner.gate.fetch_and(!OPEN, Ordering::SeqCst);
        let mut wait = Waiter::new();
        while inner.gate.load(Ordering::Acquire) & ACTIVE != 0 {
            wait.pause();
        }
        self.busy.store(false, Ordering::Release);
        if let Err(e) = mine {
            std::panic::resume_unwind(e);
        }
        if inner.panicked.swap(false, Ordering::Relaxed) {
            panic!("a chunk run by a worker of the team panicked");
        }
    }
}

impl Drop for Team {
    fn drop(&mut self) {
        let inner = &*self.inner;
        inner.stop.store(true, Ordering::SeqCst);
        {
            let _g = inner.lock.lock().unwrap_or_else(|e| e.into_inner());
            inner.wake.notify_all();
        }
        for h in self.workers.drain(..) {
            let _ = h.join();
        }
    }
}

/// Spin, then yield: the wait for a job or for the workers inside one.
struct Waiter {
    since: Instant,
    spins: u32,
}

impl Waiter {
    fn new() -> Waiter {
        Waiter { since: Instant::now(), spins: 0 }
    }

    /// One pause; returns the time waited so far (checked every 64 pauses, else zero).
    #[inline]
    fn pause(&mut self) -> Duration {
        self.spins = self.spins.wrapping_add(1);
        if !self.spins.is_multiple_of(64) {
            std::hint::spin_loop();
            return Duration::ZERO;
        }
        let waited = self.since.elapsed();
        if waited > SPIN {
            std::thread::yield_now();
        }
        waited
    }
}

/// A worker's life: wait for an open gate of a new epoch, join it, claim chunks, leave; sleep
/// when no job came for a while; return at the stop.
fn work(inner: &Inner, w: usize) {
    let mut seen = 0u64;
    let mut wait = Waiter::new();
    loop {
        if inner.stop.load(Ordering::Relaxed) {
            return;
        }
        let g = inner.gate.load(Ordering::Acquire);
        if g >> 32 != seen {
            if g & OPEN != 0 {
                if inner.gate.compare_exchange_weak(g, g + 1, Ordering::AcqRel, Ordering::Relaxed).is_err() {
                    continue;
                }
                // SAFETY: inside the open gate the leader keeps the job alive.
                let job = unsafe { (*inner.job.get()).expect("a posted job") };
                let job: &(dyn Fn(usize) + Sync) = unsafe { &*job };
                if catch_unwind(AssertUnwindSafe(|| claim(inner, w, job))).is_err() {
                    inner.panicked.store(true, Ordering::Relaxed);
                }
                inner.gate.fetch_sub(1, Ordering::AcqRel);
            }
            seen = g >> 32;
            wait = Waiter::new();
            continue;
        }
        if wait.pause() > YIELD {
            let mut guard = inner.lock.lock().unwrap_or_else(|e| e.into_inner());
            inner.sleepers.fetch_add(1, Ordering::SeqCst);
            while inner.gate.load(Ordering::SeqCst) >> 32 == seen && !inner.stop.load(Ordering::SeqCst) {
                guard = inner.wake.wait(guard).unwrap_or_else(|e| e.into_inner());
            }
            inner.sleepers.fetch_sub(1, Ordering::SeqCst);
            wait = Waiter::new();
        }
    }
}

/// A raw pointer shared by tasks that write disjoint indices.
#[derive(Clone, Copy)]
pub struct Disjoint<T>(*mut T);
unsafe impl<T: Send> Send for Disjoint<T> {}
unsafe impl<T: Send> Sync for Disjoint<T> {}
impl<T> Disjoint<T> {
    /// The slice's base pointer.
    pub fn new(v: &mut [T]) -> Self {
        Disjoint(v.as_mut_ptr())
    }
    /// # Safety
    /// `k` is in bounds and no other task touches index `k` meanwhile.
    #[inline(always)]
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn at(&self, k: usize) -> &mut T {
        &mut *self.0.add(k)
    }
    /// Elements `start..start + len`.
    /// # Safety
    /// The range is in bounds and no other task touches it meanwhile.
    #[inline(always)]
    #[allow(clippy::mut_from_ref)]
    pub unsafe fn slice(&self, start: usize, len: usize) -> &mut [T] {
        std::slice::from_raw_parts_mut(self.0.add(start), len)
    }
}

thread_local! {
    static CURRENT: Cell<*const Team> = const { Cell::new(std::ptr::null()) };
}

/// Run `f` with `team` as this thread's team for [`for_chunks`].
pub fn install<R>(team: &Team, f: impl FnOnce() -> R) -> R {
    struct Restore(*const Team);
    impl Drop for Restore {
        fn drop(&mut self) {
            CURRENT.with(|c| c.set(self.0));
        }
    }
    let _restore = Restore(CURRENT.with(|c| c.replace(team as *const Team)));
    f()
}

/// Run `f(c)` for every chunk `c` in `0..chunks`, each exactly once, on this thread's team
/// ([`install`]), else on rayon inside a rayon pool, else serially. `f` must write only what
/// belongs to chunk `c`.
pub fn for_chunks(chunks: usize, f: impl Fn(usize) + Sync) {
    let team = CURRENT.with(|c| c.get());
    if !team.is_null() {
        // SAFETY: `install` keeps the team alive while it is current.
        return unsafe { &*team }.for_chunks(chunks, &f);
    }
    if chunks > 1 && rayon::current_thread_index().is_some() {
        use rayon::prelude::*;
        (0..chunks).into_par_iter().for_each(&f);
    } else {
        (0..chunks).for_each(f);
    }
}

/// [`for_chunks`] with each chunk's body in its AVX2 version when the CPU has it
/// ([`crate::simd::call`]).
#[inline]
pub fn for_chunks_simd(chunks: usize, f: impl Fn(usize) + Sync) {
    for_chunks(chunks, |c| crate::simd::call(&f, c));
}

/// [`for_chunks`] with one result per chunk, stored in `out[c]` (resized to `chunks`), each
/// chunk's body in its AVX2 version when the CPU has it ([`crate::simd::call`]).
pub fn map_chunks<T: Send + Default>(chunks: usize, out: &mut Vec<T>, f: impl Fn(usize) -> T + Sync) {
    out.clear();
    out.resize_with(chunks, T::default);
    let slots = Disjoint::new(out);
    // SAFETY: chunk c writes out[c] only.
    for_chunks(chunks, |c| unsafe { *slots.at(c) = crate::simd::call(&f, c) });
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::atomic::AtomicU64;

    #[test]
    fn every_chunk_runs_once_for_any_team_size() {
        for threads in [1, 2, 3, 5] {
            let team = Team::new(threads).unwrap();
            for chunks in [0, 1, 2, 3, 7, 64, 1000] {
                let hits: Vec<AtomicU64> = (0..chunks).map(|_| AtomicU64::new(0)).collect();
                for _ in 0..50 {
                    install(&team, || for_chunks(chunks, |c| _ = hits[c].fetch_add(1, Ordering::Relaxed)));
                }
                assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 50), "{threads} threads, {chunks} chunks");
            }
        }
    }

    /// With a placement, every chunk still runs once (jobs of the placement's size and of other
    /// sizes), and one member alone meets the chunks in the placement's order.
    #[test]
    fn a_placement_reorders_the_blocks_and_runs_every_chunk_once() {
        let placement: Vec<u32> = vec![5, 0, 6, 2, 1, 7, 3, 4];
        for threads in [1, 2, 3] {
            let mut team = Team::new(threads).unwrap();
            team.place(placement.clone());
            for chunks in [3, 8, 9] {
                let hits: Vec<AtomicU64> = (0..chunks).map(|_| AtomicU64::new(0)).collect();
                for _ in 0..50 {
                    install(&team, || for_chunks(chunks, |c| _ = hits[c].fetch_add(1, Ordering::Relaxed)));
                }
                assert!(hits.iter().all(|h| h.load(Ordering::Relaxed) == 50), "{threads} threads, {chunks} chunks");
            }
        }
        // Member 0 claiming alone (no job is posted, so the idle worker stays out) meets its
        // block, then the other member's, each in the placement's order.
        let mut team = Team::new(2).unwrap();
        team.place(placement.clone());
        let seen = Mutex::new(Vec::new());
        // SAFETY: no job runs; the leader alone claims every block in turn.
        unsafe { *team.inner.placed.get() = true };
        for (b, block) in team.inner.blocks.iter().enumerate() {
            block.next.store(b * 8 / 2, Ordering::Relaxed);
            block.end.store((b + 1) * 8 / 2, Ordering::Relaxed);
        }
        claim(&team.inner, 0, &|c| seen.lock().unwrap().push(c as u32));
        assert_eq!(seen.into_inner().unwrap(), placement, "member 0 claims in the placement's order");
        unsafe { *team.inner.placed.get() = false };
    }

    /// Each of two chunks waits (boundedly) until the other has started: only two threads can
    /// run both, so a worker must have joined the job (after sleeping, the second time).
    #[test]
    fn the_team_uses_its_workers_and_outlives_a_sleep() {
        let team = Team::new(2).unwrap();
        for round in 0..2 {
            let ids = Mutex::new(Vec::new());
            let started = AtomicUsize::new(0);
            install(&team, || {
                for_chunks(2, |_| {
                    ids.lock().unwrap().push(std::thread::current().id());
                    started.fetch_add(1, Ordering::SeqCst);
                    let t = Instant::now();
                    while started.load(Ordering::SeqCst) < 2 && t.elapsed() < Duration::from_secs(20) {
                        std::thread::yield_now();
                    }
                })
            });
            let ids = ids.into_inner().unwrap();
            assert_ne!(ids[0], ids[1], "round {round}: one thread ran both chunks");
            // Long enough for the worker to fall asleep; it must wake for the next job.
            std::thread::sleep(YIELD * 3);
        }
    }

    #[test]
    fn a_panic_in_a_worker_reaches_the_leader_and_the_team_goes_on() {
        let team = Team::new(2).unwrap();
        let r = catch_unwind(AssertUnwindSafe(|| {
            install(&team, || for_chunks(2, |c| assert!(c == 0, "chunk 1 fails")));
        }));
        assert!(r.is_err());
        let sum = AtomicU64::new(0);
        install(&team, || for_chunks(4, |c| _ = sum.fetch_add(c as u64, Ordering::Relaxed)));
        assert_eq!(sum.load(Ordering::Relaxed), 6);
    }

    #[test]
    fn map_chunks_keeps_chunk_order() {
        let team = Team::new(3).unwrap();
        let mut out = Vec::new();
        install(&team, || map_chunks(10, &mut out, |c| c * c));
        assert_eq!(out, (0..10).map(|c| c * c).collect::<Vec<_>>());
    }
}
