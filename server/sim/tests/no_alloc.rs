//! Stepping allocates nothing in steady state: a counting global allocator watches 200 steps
//! of 32 envs (episodes that do not end within them, so no resets happen) on the calling
//! thread. (Spread over threads, rayon's job queue allocates a block every few dozen
//! hand-offs; that is rayon's, not the simulator's.)
#![allow(clippy::unwrap_used)]
// A counting allocator needs `unsafe impl GlobalAlloc`; it only forwards to the system one.
#![allow(unsafe_code)]

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};

use crona_sim::env::{EnvConfig, SimVecEnv, VecEnv};
use crona_sim::sensors::TeamPreset;

struct Counting;

static ALLOCATIONS: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        ALLOCATIONS.fetch_add(1, Ordering::Relaxed);
        // SAFETY: forwards to the system allocator with the caller's layout.
        unsafe { System.alloc(layout) }
    }

    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        // SAFETY: `ptr` came from `System.alloc` with this layout.
        unsafe { System.dealloc(ptr, layout) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

#[test]
fn stepping_allocates_nothing() {
    let mut config = EnvConfig::new("maze", 32, TeamPreset::Vla.agents());
    config.state = true;
    config.threads = Some(1);
    let mut env = SimVecEnv::new(&config).unwrap();
    env.reset(None).unwrap();
    // Turning in place: no episode ends before the 1500-step horizon.
    let actions = vec![2u8; 64];
    env.step(&actions).unwrap();
    let before = ALLOCATIONS.load(Ordering::Relaxed);
    for _ in 0..200 {
        env.step(&actions).unwrap();
    }
    let after = ALLOCATIONS.load(Ordering::Relaxed);
    assert_eq!(after - before, 0, "allocations during 200 steps");
}
