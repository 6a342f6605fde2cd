//! ROS domain ids leased for the length of a test, a benchmark or a soak, so that no two runs that
//! may overlap share a domain. ROS 2 documents ids 0-101 as safe on Linux (above 101 the RTPS
//! discovery ports fall into the kernel's ephemeral range, where any socket may already hold them),
//! so leases come from inside that range; 0, the default a user's own nodes are on, is left alone.
//!
//! A lease is a lock (`flock`) on `$TMPDIR/nerfpush-domains/<id>.lock`, held until it is dropped,
//! so it is exclusive across threads and processes alike, and a crashed holder frees its ids with
//! its last file descriptor. Among the free ids the least recently leased is taken (each lease
//! touches its files), so an id comes back only after every other one in its range was used: a
//! process that outlived its test by a little is never on the next test's domain.
//!
//! The Rust tests and benches lease from [`RUST_TESTS`], the Python interop tests
//! (`tests/interop/conftest.py`, the same files) from [`PYTHON_TESTS`]: disjoint ranges.
use std::fs::{File, OpenOptions};
use std::ops::{Range, RangeInclusive};
use std::path::PathBuf;
use std::time::{Duration, Instant, SystemTime};

/// The ids the Rust tests and benchmarks lease.
pub const RUST_TESTS: RangeInclusive<u16> = 1..=60;
/// The ids the Python interop tests lease (tests/interop/conftest.py keeps the same numbers).
pub const PYTHON_TESTS: RangeInclusive<u16> = 61..=101;

#[derive(Debug, thiserror::Error)]
pub enum LeaseError {
    #[error("cannot lease {count} domain id(s) from {first}..={last}: the range holds fewer")]
    TooMany { count: u16, first: u16, last: u16 },
    #[error("no {count} free consecutive domain id(s) in {first}..={last} within {waited_s} s: every one is leased (see {dir})")]
    Busy {
        count: u16,
        first: u16,
        last: u16,
        waited_s: u64,
        dir: String,
    },
    #[error("domain lease file {path}: {source}")]
    Io {
        path: String,
        source: std::io::Error,
    },
}

/// `count` consecutive domain ids, `ids()`, held until dropped.
#[derive(Debug)]
pub struct DomainLease {
    first: u16,
    count: u16,
    _locks: Vec<File>,
}

impl DomainLease {
    /// One id from the Rust tests' range, waiting up to two minutes for one to come free; panics
    /// with the reason if none does (it is for tests).
    pub fn for_test() -> DomainLease {
        DomainLease::block_for_test(1)
    }

    /// `count` consecutive ids from the Rust tests' range, as [`DomainLease::for_test`].
    pub fn block_for_test(count: u16) -> DomainLease {
        DomainLease::acquire(RUST_TESTS, count, Duration::from_secs(120))
            .unwrap_or_else(|e| panic!("{e}"))
    }

    /// `count` consecutive free ids in `range`, the least recently leased first; waits up to
    /// `wait` for them.
    pub fn acquire(
        range: RangeInclusive<u16>,
        count: u16,
        wait: Duration,
    ) -> Result<DomainLease, LeaseError> {
        let (first, last) = (*range.start(), *range.end());
        if count == 0 || last < first || last - first + 1 < count {
            return Err(LeaseError::TooMany { count, first, last });
        }
        let dir = lock_dir();
        std::fs::create_dir_all(&dir).map_err(|source| LeaseError::Io {
            path: dir.display().to_string(),
            source,
        })?;
        let deadline = Instant::now() + wait;
        loop {
            // Candidates by the time their first id was last leased, oldest (or never) first.
            let mut starts: Vec<(SystemTime, u16)> = (first..=last - count + 1)
                .map(|s| (last_leased(&dir, s), s))
                .collect();
            starts.sort();
            for (_, s) in starts {
                if let Some(locks) = try_lock_all(&dir, s, count)? {
                    return Ok(DomainLease {
                        first: s,
                        count,
                        _locks: locks,
                    });
                }
            }
            if Instant::now() >= deadline {
                return Err(LeaseError::Busy {
                    count,
                    first,
                    last,
                    waited_s: wait.as_secs(),
                    dir: dir.display().to_string(),
                });
            }
            std::thread::sleep(Duration::from_millis(100));
        }
    }

    /// The first id.
    pub fn id(&self) -> u16 {
        self.first
    }

    /// All the leased ids.
    pub fn ids(&self) -> Range<u16> {
        self.first..self.first + self.count
    }
}

fn lock_dir() -> PathBuf {
    std::env::temp_dir().join("nerfpush-domains")
}

fn lock_path(dir: &std::path::Path, id: u16) -> PathBuf {
    dir.join(format!("{id}.lock"))
}

fn last_leased(dir: &std::path::Path, id: u16) -> SystemTime {
    std::fs::metadata(lock_path(dir, id))
        .and_then(|m| m.modified())
        .unwrap_or(SystemTime::UNIX_EPOCH)
}

/// Locks ids `start..start + count`, all or none; touches each file it locks.
fn try_lock_all(
    dir: &std::path::Path,
    start: u16,
    count: u16,
) -> Result<Option<Vec<File>>, LeaseError> {
    let mut locks = Vec::with_capacity(count as usize);
    for id in start..start + count {
        let path = lock_path(dir, id);
        let io = |source| LeaseError::Io {
            path: path.display().to_string(),
            source,
        };
        let file = OpenOptions::new()
            .create(true)
            .truncate(false)
            .write(true)
            .open(&path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {
                file.set_modified(SystemTime::now()).map_err(io)?;
                locks.push(file);
            }
            Err(std::fs::TryLockError::WouldBlock) => return Ok(None),
            Err(std::fs::TryLockError::Error(e)) => return Err(io(e)),
        }
    }
    Ok(Some(locks))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn leases_are_exclusive_and_come_back_when_dropped() {
        // Ids of the Rust range that no other test of this crate leases.
        let range = 55..=57;
        let a = DomainLease::acquire(range.clone(), 2, Duration::ZERO).unwrap();
        let b = DomainLease::acquire(range.clone(), 1, Duration::ZERO).unwrap();
        assert!(a.ids().all(|id| id != b.id()), "{a:?} and {b:?} overlap");
        assert!(matches!(
            DomainLease::acquire(range.clone(), 1, Duration::ZERO),
            Err(LeaseError::Busy { .. })
        ));
        let freed = b.id();
        drop(b);
        let c = DomainLease::acquire(range.clone(), 1, Duration::ZERO).unwrap();
        assert_eq!(c.id(), freed);
        assert!(matches!(
            DomainLease::acquire(range, 4, Duration::ZERO),
            Err(LeaseError::TooMany { .. })
        ));
    }

    #[test]
    fn the_least_recently_leased_id_is_taken_first() {
        let range = 58..=60;
        let mut seen = Vec::new();
        for _ in 0..3 {
            seen.push(
                DomainLease::acquire(range.clone(), 1, Duration::ZERO)
                    .unwrap()
                    .id(),
            );
        }
        seen.sort();
        assert_eq!(
            seen,
            vec![58, 59, 60],
            "three leases in a row reuse no id while another was never taken"
        );
    }
}
