//! Whether a run's stored series fit in memory, checked before it starts:
//! a run that does not fit would be ended by the system part-way, with no
//! message. The free memory is Linux's `MemAvailable`, or the room under
//! the process's control group limit (a container), whichever is less.
//! Runs of one process that go on at once (a study's worker threads) each
//! hold a claim on their series' bytes while they live, so that they do
//! not all count the same free memory.

use std::path::Path;
use std::sync::Mutex;

use super::{Outputs, RunSettings, SolveError};
use crate::model::Model;

/// The share of the free memory a run's stored series may take (the rest
/// is for the road, the writers and everything else).
pub const MEMORY_SHARE: f64 = 0.7;

/// Bytes claimed by the simulations of this process that are alive now.
static CLAIMED: Mutex<f64> = Mutex::new(0.0);

/// A live simulation's claim on memory for its series; given back when
/// dropped.
#[derive(Debug)]
pub struct MemoryClaim(f64);

impl Drop for MemoryClaim {
    fn drop(&mut self) {
        if self.0 > 0.0 {
            let mut held = CLAIMED.lock().unwrap_or_else(|e| e.into_inner());
            *held = (*held - self.0).max(0.0);
        }
    }
}

/// Bytes a run's stored series take: what `reserve` (the solver's) asks for.
pub fn stored_bytes(model: &Model, settings: &RunSettings) -> f64 {
    let (n, nt) = (model.n_dofs(), model.tyres.len());
    let (nd, ns) = (model.dampers.len(), model.springs.len());
    // f64 values a sample (the contact flags are a byte a tyre).
    let values = match settings.outputs {
        Outputs::Summary => 0,
        Outputs::Metrics => 2 + n + 3 * nt + 2 * nd + ns,
        Outputs::Full => 2 + 3 * n + 7 * nt + 4 * nd + 2 * ns + 5,
    };
    let per_sample = 8 * values
        + if settings.outputs == Outputs::Summary {
            0
        } else {
            nt
        };
    let samples = settings.steps() / settings.every() + 1;
    samples as f64 * per_sample as f64
}

/// A run whose series would not fit in memory is refused before it starts.
/// Nothing is claimed: the run's simulation claims when it is made.
pub fn check_memory(model: &Model, settings: &RunSettings) -> Result<(), SolveError> {
    // The claim is given back as it drops.
    claim_memory(model, settings).map(drop)
}

/// [`check_memory`], keeping the claim for as long as the run lives.
pub fn claim_memory(model: &Model, settings: &RunSettings) -> Result<MemoryClaim, SolveError> {
    // Without stored series there is nothing to leave out (the metrics'
    // aggregate-force grid, 8 B a sample for vehicles of several axles, is
    // the reducers' and small beside any series).
    if settings.outputs == Outputs::Summary {
        return Ok(MemoryClaim(0.0));
    }
    match available_memory() {
        Some(free) => claim_within(stored_bytes(model, settings), free, settings),
        None => Ok(MemoryClaim(0.0)),
    }
}

impl MemoryClaim {
    /// Bytes claimed.
    pub fn bytes(&self) -> f64 {
        self.0
    }
}

/// A claim on `need` bytes of series when `free` bytes are free, less
/// what the other live runs of this process hold.
fn claim_within(need: f64, free: f64, settings: &RunSettings) -> Result<MemoryClaim, SolveError> {
    let mut held = CLAIMED.lock().unwrap_or_else(|e| e.into_inner());
    memory_verdict(need, free, *held, settings)?;
    *held += need;
    Ok(MemoryClaim(need))
}

/// Whether `need` bytes of series fit in the share of `free` bytes that
/// the other runs' `held` bytes leave.
fn memory_verdict(
    need: f64,
    free: f64,
    held: f64,
    settings: &RunSettings,
) -> Result<(), SolveError> {
    let budget = MEMORY_SHARE * free - held;
    if need <= budget {
        return Ok(());
    }
    // None: the other runs leave no room; fewer samples would not help.
    let every = (budget > 0.0).then(|| settings.every() * (need / budget).ceil() as usize);
    Err(SolveError::TooMuchMemory {
        need_gb: need / 1e9,
        budget_gb: budget.max(0.0) / 1e9,
        free_gb: free / 1e9,
        held_gb: held / 1e9,
        samples: settings.steps() / settings.every() + 1,
        every,
    })
}

/// The memory free for a new allocation, bytes (None where the system
/// does not say).
fn available_memory() -> Option<f64> {
    let info = std::fs::read_to_string("/proc/meminfo").ok()?;
    let free = mem_available(&info)?;
    let groups = std::fs::read_to_string("/proc/self/cgroup").unwrap_or_default();
    Some(match room_in_group(Path::new("/sys/fs/cgroup"), &groups) {
        Some(room) => free.min(room),
        None => free,
    })
}

/// `MemAvailable` of a `/proc/meminfo` text, bytes.
fn mem_available(meminfo: &str) -> Option<f64> {
    let kb: f64 = meminfo
        .lines()
        .find_map(|l| l.strip_prefix("MemAvailable:"))?
        .trim()
        .trim_end_matches("kB")
        .trim()
        .parse()
        .ok()?;
    Some(kb * 1024.0)
}

/// Room left under the memory limit of the process's control group, bytes:
/// the limit less what the group uses, its inactive page cache not counted
/// (the system takes that back when it needs it). `root`: where the control
/// groups are mounted; `groups`: the text of `/proc/self/cgroup`. None
/// without a limit that can be read.
fn room_in_group(root: &Path, groups: &str) -> Option<f64> {
    let read =
        |path: &Path| -> Option<f64> { std::fs::read_to_string(path).ok()?.trim().parse().ok() };
    let stat = |dir: &Path, key: &str| -> Option<f64> {
        let text = std::fs::read_to_string(dir.join("memory.stat")).ok()?;
        text.lines()
            .find_map(|l| l.strip_prefix(key)?.strip_prefix(' '))?
            .trim()
            .parse()
            .ok()
    };
    let room = |limit: f64, used: f64, cache: f64| (limit - (used - cache).max(0.0)).max(0.0);
    // cgroup v2: one line `0::/path`; `memory.max` is `max` (no limit,
    // which does not parse) or a number.
    if let Some(path) = groups.lines().find_map(|l| l.strip_prefix("0::")) {
        let dir = root.join(path.trim_start_matches('/'));
        if let Some(max) = read(&dir.join("memory.max")) {
            let used = read(&dir.join("memory.current")).unwrap_or(0.0);
            return Some(room(max, used, stat(&dir, "inactive_file").unwrap_or(0.0)));
        }
    }
    // cgroup v1: the memory controller's line `N:memory:/path` (or with
    // other controllers, `N:cpu,memory:/path`). Inside a container the
    // group is usually mounted at the controller's root instead. The
    // limit that binds is the least of the group's and its parents':
    // `hierarchical_memory_limit`. "No limit" is a number near 2^63.
    let path = groups.lines().find_map(|l| {
        let mut parts = l.splitn(3, ':');
        let (_, controllers, path) = (parts.next()?, parts.next()?, parts.next()?);
        controllers
            .split(',')
            .any(|c| c == "memory")
            .then_some(path)
    })?;
    let base = root.join("memory");
    [base.join(path.trim_start_matches('/')), base]
        .into_iter()
        .find_map(|dir| {
            let limit = read(&dir.join("memory.limit_in_bytes"))?;
            let limit = stat(&dir, "hierarchical_memory_limit").map_or(limit, |h| h.min(limit));
            let used = read(&dir.join("memory.usage_in_bytes")).unwrap_or(0.0);
            Some(room(
                limit,
                used,
                stat(&dir, "total_inactive_file").unwrap_or(0.0),
            ))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn series_beyond_the_free_memory_are_refused_with_a_thinning_that_fits() {
        let set = RunSettings {
            duration_s: 1000.0,
            dt_s: 1e-3,
            output_every: 2,
            ..RunSettings::default()
        };
        assert!(memory_verdict(6.9e9, 10e9, 0.0, &set).is_ok());
        let e = memory_verdict(20e9, 10e9, 0.0, &set).unwrap_err();
        let SolveError::TooMuchMemory { every, samples, .. } = e else {
            panic!("{e}");
        };
        assert_eq!(samples, 500_001);
        // 20 GB in a 7 GB budget: one sample in three of those kept now.
        assert_eq!(every, Some(6));
        assert!(20e9 * 2.0 / every.unwrap() as f64 <= 0.7 * 10e9);
        let text = memory_verdict(20e9, 10e9, 0.0, &set)
            .unwrap_err()
            .to_string();
        assert!(
            text.contains(
                "takes 20.0 GB, more than the 7.0 GB a run's series may take (70 % of the 10.0 GB of memory free)"
            ),
            "{text}"
        );
        assert!(text.contains("--set run.output_every=6"), "{text}");
    }

    #[test]
    fn runs_that_go_on_at_once_share_the_free_memory() {
        let set = RunSettings::default();
        // Each run alone fits in the 7 GB share of 10 GB; two do not.
        let first = claim_within(4e9, 10e9, &set).unwrap();
        let e = claim_within(4e9, 10e9, &set).unwrap_err();
        let text = e.to_string();
        assert!(
            text.contains("less") && text.contains("held by the other runs going on"),
            "{text}"
        );
        drop(first);
        // Given back: the next run fits again.
        let again = claim_within(4e9, 10e9, &set).unwrap();
        drop(again);
        // When the others leave no room at all, fewer samples are not the advice.
        let text = memory_verdict(1e9, 10e9, 8e9, &set)
            .unwrap_err()
            .to_string();
        assert!(!text.contains("output_every="), "{text}");
        assert!(text.contains("--jobs"), "{text}");
    }

    #[test]
    fn a_control_groups_limit_is_read_in_both_versions() {
        let dir = tempfile::tempdir().unwrap();
        let root = dir.path();
        let write = |rel: &str, text: &str| {
            let p = root.join(rel);
            std::fs::create_dir_all(p.parent().unwrap()).unwrap();
            std::fs::write(p, text).unwrap();
        };
        // v2: 4 GiB limit, 3 GiB used of which 1 GiB is inactive page cache.
        write("box/memory.max", "4294967296\n");
        write("box/memory.current", "3221225472\n");
        write(
            "box/memory.stat",
            "anon 1\nactive_file 5\ninactive_file 1073741824\n",
        );
        let room = room_in_group(root, "0::/box\n").unwrap();
        assert_eq!(room, 2.0 * 1073741824.0);
        // v2 without a limit: none.
        write("free/memory.max", "max\n");
        assert_eq!(room_in_group(root, "0::/free\n"), None);

        // v1, the group under the controller's root; a parent's smaller
        // limit binds; `inactive_file` (the group's own) is not the total.
        let groups = "12:pids:/\n4:memory:/jobs/a\n0::/\n";
        write(
            "memory/jobs/a/memory.limit_in_bytes",
            "9223372036854771712\n",
        );
        write("memory/jobs/a/memory.usage_in_bytes", "1000\n");
        write(
            "memory/jobs/a/memory.stat",
            "inactive_file 1\nhierarchical_memory_limit 5000\ntotal_inactive_file 400\n",
        );
        assert_eq!(room_in_group(root, groups).unwrap(), 5000.0 - 600.0);
        // v1 inside a container: the group is mounted at the root; the
        // controller shares its line with another.
        write("memory/memory.limit_in_bytes", "8000\n");
        write("memory/memory.usage_in_bytes", "9000\n");
        let room = room_in_group(root, "3:cpuacct,memory:/docker/abc\n").unwrap();
        assert_eq!(room, 0.0);
        // No memory controller at all: none.
        assert_eq!(room_in_group(root, "1:cpu:/\n"), None);
    }

    #[test]
    fn the_free_memory_is_read_from_meminfo() {
        let info = "MemTotal:       24000000 kB\nMemFree:  100 kB\nMemAvailable:   20000000 kB\n";
        assert_eq!(mem_available(info), Some(20000000.0 * 1024.0));
        assert_eq!(mem_available("MemTotal: 1 kB\n"), None);
    }
}
