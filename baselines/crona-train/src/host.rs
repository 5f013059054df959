//! What libtorch leaves to the process on a CPU: the size of its thread pools and how the C
//! allocator treats the large blocks that tensors are. Set once, at the start of a command,
//! before the first tensor (see the README, "Where the CPU time went").

use serde::Serialize;
use tch::Device;

use crate::config::RunSection;

/// What [`setup`] chose, as the benchmark and the logs report it.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
pub struct HostSetup {
    /// Torch's intra-op threads (the ones that run one kernel in parallel).
    pub intra_op_threads: i32,
    /// Torch's inter-op threads (tasks launched with `fork`; crona-train launches none).
    pub inter_op_threads: i32,
    /// Whether freed large blocks stay in the process for the next tensor (see [`setup`]).
    pub reuse_freed_memory: bool,
}

/// The CPUs this process may use: its affinity mask and its cgroup's quota (Rust's
/// `available_parallelism`; OpenMP's default counts the machine's cores and ignores a quota).
pub fn available_cpus() -> i32 {
    std::thread::available_parallelism().map_or(1, |n| n.get() as i32)
}

/// Sets the thread pools and, on a CPU device, the allocator's treatment of large blocks, from
/// `run` (`threads`, `interop_threads`: 0 chooses; `reuse_freed_memory`).
///
/// Threads: intra-op as many as [`available_cpus`]; inter-op 1, since nothing is forked and
/// each extra thread of that pool only waits.
///
/// Memory: glibc serves every block above 32 MiB (most activations of a 300-sample update) by
/// a fresh `mmap` and gives it back at `free`; the kernel then faults in and zeroes every page
/// of the next one. That was a third of a paper-size update's CPU time, in the kernel. With
/// `reuse_freed_memory`, blocks come from the heap, which is not trimmed, and every thread
/// allocates from the one main arena (a thread's own arena cannot grow past its 64 MiB heaps
/// without `mmap`): after the first update, an update's tensors reuse the memory of the last
/// one. The cost: the process keeps its peak memory until it ends. Not done on a GPU, where
/// the large blocks are CUDA's, cached by its own allocator. Call it before other threads
/// allocate: a thread that already has its own arena still maps blocks over 64 MiB afresh
/// (which is also why a unit test, on the test harness's threads, cannot show the effect; the
/// benchmark does, `tests/parity/train/bench_train_step.py --compare-system-malloc`).
pub fn setup(run: &RunSection, device: Device) -> HostSetup {
    let intra = if run.threads > 0 {
        run.threads as i32
    } else {
        available_cpus()
    };
    let inter = if run.interop_threads > 0 {
        run.interop_threads as i32
    } else {
        1
    };
    tch::set_num_threads(intra);
    // libtorch refuses a second setting of the inter-op pool, and any after it has started.
    if tch::get_num_interop_threads() != inter {
        tch::set_num_interop_threads(inter);
    }
    let reuse = run.reuse_freed_memory && device == Device::Cpu && keep_freed_memory();
    HostSetup {
        intra_op_threads: tch::get_num_threads(),
        inter_op_threads: tch::get_num_interop_threads(),
        reuse_freed_memory: reuse,
    }
}

/// Tells glibc's malloc to serve large blocks from one untrimmed heap (see [`setup`]).
/// Returns whether it took every setting.
#[cfg(all(target_os = "linux", target_env = "gnu"))]
#[allow(unsafe_code)]
fn keep_freed_memory() -> bool {
    // SAFETY: mallopt only changes the allocator's tunables; it takes the allocator's own lock
    // and is safe to call at any time, from any thread.
    unsafe {
        libc::mallopt(libc::M_ARENA_MAX, 1) == 1
            && libc::mallopt(libc::M_MMAP_MAX, 0) == 1
            && libc::mallopt(libc::M_TRIM_THRESHOLD, -1) == 1
    }
}

/// Other C libraries: left as they are.
#[cfg(not(all(target_os = "linux", target_env = "gnu")))]
fn keep_freed_memory() -> bool {
    false
}

/// CPU time this process has used so far, in seconds: (user, kernel).
#[cfg(unix)]
#[allow(unsafe_code)]
pub fn cpu_times_s() -> (f64, f64) {
    let mut usage = std::mem::MaybeUninit::<libc::rusage>::zeroed();
    // SAFETY: getrusage writes one rusage into the pointer it is given, which points to one.
    let ok = unsafe { libc::getrusage(libc::RUSAGE_SELF, usage.as_mut_ptr()) } == 0;
    if !ok {
        return (f64::NAN, f64::NAN);
    }
    // SAFETY: getrusage returned 0, so it wrote the whole struct (and it was zeroed before).
    let usage = unsafe { usage.assume_init() };
    let s = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    (s(usage.ru_utime), s(usage.ru_stime))
}

/// CPU time: not measured off Unix.
#[cfg(not(unix))]
pub fn cpu_times_s() -> (f64, f64) {
    (f64::NAN, f64::NAN)
}

#[cfg(all(test, target_os = "linux", target_env = "gnu"))]
mod tests {
    use super::*;

    #[test]
    fn setup_keeps_the_allocator_as_it_is_when_told_to_or_off_the_cpu() {
        let run = RunSection {
            reuse_freed_memory: false,
            ..RunSection::default()
        };
        assert!(!setup(&run, Device::Cpu).reuse_freed_memory);
        let cuda = setup(&RunSection::default(), Device::Cuda(0));
        assert!(!cuda.reuse_freed_memory);
    }
}
