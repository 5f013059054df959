//! How a pass is split over threads: into runs of about [`TASK_NS`] of work at the cost per
//! env measured on earlier passes, and only while split passes are measured faster than whole
//! ones. Only the split depends on it; what the envs compute does not.
//!
//! A step of one env with cached cameras costs well under a microsecond, while handing work
//! to another thread costs microseconds; one that computes its hearing costs a millisecond. So
//! a run gets enough envs for [`TASK_NS`] of work (until there is a measurement,
//! [`MIN_ENVS_PER_TASK`]), and at most a (2 × threads)th of the envs. Handing work out also
//! costs waking the pool's threads, which on a busy machine, or from a thread outside the pool
//! (a server's request workers), can cost more than the split saves, and the woken threads
//! then compete with whatever runs next (a server's reply). So a pass splits only while split
//! passes are measured faster than whole ones: each way is measured once first, then every
//! [`RETRY_SPLIT`] passes one tries the other way, and its time replaces that way's (costs
//! change, e.g. hearing agents' once their caches fill).

/// Envs per parallel task before a pass has been timed.
const MIN_ENVS_PER_TASK: usize = 128;
/// A pass tries the other way (split or not) every this many passes.
const RETRY_SPLIT: u64 = 64;
/// Work one parallel task should hold, nanoseconds.
const TASK_NS: f64 = 20_000.0;

/// What earlier passes measured.
#[derive(Debug, Default)]
pub(super) struct Schedule {
    /// Smoothed CPU time of one env's part of a pass, nanoseconds.
    ns_per_env: Option<f64>,
    /// Smoothed wall time of a whole pass, nanoseconds: run on the calling thread (`[0]`) and
    /// split over the pool (`[1]`).
    pass_ns: [Option<f64>; 2],
    /// Passes run.
    passes: u64,
}

/// How one pass of `n` envs runs.
#[derive(Clone, Copy, Debug)]
pub(super) struct Plan {
    /// Envs per run (`n`: not split).
    pub(super) leaf: usize,
    /// This pass tries the way not taken.
    probe: bool,
}

impl Schedule {
    /// How the next pass of `n` envs on `threads` threads runs.
    pub(super) fn plan(&mut self, n: usize, threads: usize) -> Plan {
        let by_cost = match self.ns_per_env {
            Some(ns) => (TASK_NS / ns.max(1.0)).ceil() as usize,
            None => MIN_ENVS_PER_TASK,
        };
        let mut leaf = match threads {
            1 => n.max(1),
            _ => by_cost.max(n.div_ceil(threads * 2)).max(1),
        };
        let mut probe = false;
        if leaf < n {
            let split = match self.pass_ns {
                [None, _] => false,
                [Some(_), None] => true,
                [Some(whole), Some(split)] => {
                    probe = self.passes % RETRY_SPLIT == RETRY_SPLIT - 1;
                    (split < whole) != probe
                }
            };
            if !split {
                leaf = n;
            }
        }
        self.passes += 1;
        Plan { leaf, probe }
    }

    /// Records a pass of `n` envs run by `plan`: its wall time, and `spent`, what the runs of
    /// envs took summed over the runs (without handing them out: the wall time times the runs
    /// side by side would count waking the pool's threads as work, so a pass split for no
    /// gain would look dear and the next one split again, for good).
    pub(super) fn record(
        &mut self,
        plan: Plan,
        n: usize,
        threads: usize,
        wall_ns: f64,
        spent_ns: f64,
    ) {
        if threads > 1 && n > 1 {
            // A pass the OS preempted for milliseconds moves the mean by at most 60 %.
            let way = &mut self.pass_ns[usize::from(plan.leaf < n)];
            *way = Some(match *way {
                Some(old) if !plan.probe => 0.8 * old + 0.2 * wall_ns.min(4.0 * old),
                _ => wall_ns,
            });
        }
        let ns = spent_ns / n.max(1) as f64;
        self.ns_per_env = Some(match self.ns_per_env {
            Some(old) => 0.8 * old + 0.2 * ns,
            None => ns,
        });
    }
}
