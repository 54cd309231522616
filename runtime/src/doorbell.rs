//! Doorbells: one futex word per role in a small shared-memory file, the wake-up of the
//! `park` wait strategy.
//!
//! A parked process spins on its poll for a short while, then sleeps in `FUTEX_WAIT` on its
//! role's word; a publisher, after sending, bumps the word and calls `FUTEX_WAKE` only when
//! the role says it sleeps. A hand-off to a spinning peer thus costs two atomic operations,
//! and one to a sleeping peer one system call — no socket, no busy core while a peer works.
//!
//! No wake-up is lost: the sleeper reads the word, announces its sleep, polls once more and
//! only then waits for the word to differ from what it read; a ring that comes after the read
//! changes the word (the wait returns at once), and a ring that comes before it published its
//! data before the sleeper's last poll.
//!
//! The file is `/dev/shm/shaketable-<run id>-doorbells`; every process of the run maps it
//! before its ports exist, and unlinks it once the start-up barrier holds (everyone has it
//! mapped by then), so a run leaves nothing behind.

use std::fs::OpenOptions;
use std::os::fd::AsRawFd;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, AtomicU64, Ordering};

use protocol::services::Role;

/// One role's doorbell, on its own cache line.
#[repr(C, align(64))]
#[derive(Debug)]
struct Slot {
    /// Bumped by every ring (wraps).
    rings: AtomicU32,
    /// [`AWAKE`] (a fresh file's zeros), or [`ASLEEP`] | the number of rings at which the
    /// sleeper wants to be woken.
    wake_at: AtomicU64,
}

/// `wake_at` while the role is not sleeping.
const AWAKE: u64 = 0;
/// The flag in `wake_at` while it sleeps.
const ASLEEP: u64 = 1 << 32;

/// The mapping's length: a page, room for every role.
const MAP_LEN: usize = 4096;
const _: () = assert!(Role::ALL.len() * std::mem::size_of::<Slot>() <= MAP_LEN);

/// What went wrong setting the doorbells up.
#[derive(Debug, thiserror::Error)]
pub enum DoorbellError {
    /// The shared file could not be created or sized.
    #[error("cannot create the doorbell file {path}")]
    File {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// It could not be mapped.
    #[error("cannot map the doorbell file {path}")]
    Map {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
}

/// The run's doorbells, mapped.
#[derive(Debug)]
pub struct Doorbells {
    base: *mut Slot,
    path: PathBuf,
}

// SAFETY: the mapping holds only atomics; it lives until the last `Arc` drops.
unsafe impl Send for Doorbells {}
// SAFETY: as above: every access goes through `AtomicU32`.
unsafe impl Sync for Doorbells {}

/// The doorbell file of run `run_id`.
pub fn path(run_id: &str) -> PathBuf {
    PathBuf::from(format!("/dev/shm/shaketable-{run_id}-doorbells"))
}

impl Doorbells {
    /// Opens (or creates) the run's doorbells. Every opener sizes the file to the same page
    /// of zeros, so the order in which the processes come does not matter.
    pub fn open(run_id: &str) -> Result<Arc<Self>, DoorbellError> {
        let path = path(run_id);
        let file_err = |source| DoorbellError::File {
            path: path.clone(),
            source,
        };
        let file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(file_err)?;
        if file.metadata().map_err(file_err)?.len() < MAP_LEN as u64 {
            file.set_len(MAP_LEN as u64).map_err(file_err)?;
        }
        // SAFETY: a fresh shared mapping of a file we hold open; checked below.
        let p = unsafe {
            libc::mmap(
                std::ptr::null_mut(),
                MAP_LEN,
                libc::PROT_READ | libc::PROT_WRITE,
                libc::MAP_SHARED,
                file.as_raw_fd(),
                0,
            )
        };
        if p == libc::MAP_FAILED {
            return Err(DoorbellError::Map {
                path,
                source: std::io::Error::last_os_error(),
            });
        }
        Ok(Arc::new(Self {
            base: p.cast(),
            path,
        }))
    }

    fn slot(&self, role: Role) -> &Slot {
        let i = Role::ALL.iter().position(|r| *r == role).unwrap_or(0);
        // SAFETY: `i` < Role::ALL.len(), the mapping holds that many slots (checked at
        // compile time), page-aligned, zero or atomics written by this type only.
        unsafe { &*self.base.add(i) }
    }

    /// `role`'s doorbell, to ring after sending it something.
    pub fn bell(self: &Arc<Self>, role: Role) -> Bell {
        Bell {
            bells: Arc::clone(self),
            role,
        }
    }

    /// Removes the file (the mapping stays); an absent file is not an error.
    pub fn unlink(&self) {
        let _ = std::fs::remove_file(&self.path);
    }
}

impl Drop for Doorbells {
    fn drop(&mut self) {
        // SAFETY: the mapping made in `open`, unmapped once.
        unsafe { libc::munmap(self.base.cast(), MAP_LEN) };
    }
}

/// One role's doorbell.
#[derive(Debug, Clone)]
pub struct Bell {
    bells: Arc<Doorbells>,
    role: Role,
}

impl Bell {
    fn slot(&self) -> &Slot {
        self.bells.slot(self.role)
    }

    /// Rings: a sleeping role whose count of rings is reached is woken (one system call);
    /// an awake one costs two atomic operations.
    #[inline]
    pub fn ring(&self) {
        let s = self.slot();
        let rings = s.rings.fetch_add(1, Ordering::SeqCst).wrapping_add(1);
        let at = s.wake_at.load(Ordering::SeqCst);
        if at != AWAKE && rings.wrapping_sub(at as u32) as i32 >= 0 {
            futex_wake(&s.rings);
        }
    }

    /// Sleeps until `batch` more rings came, `timeout_ns` passed, or `ready` holds when
    /// checked after announcing the sleep (the check that makes a lost wake-up impossible).
    /// Returns what `ready` gave, if it was checked and held.
    pub fn sleep<T, E>(
        &self,
        batch: u32,
        timeout_ns: u64,
        ready: impl FnOnce() -> Result<Option<T>, E>,
    ) -> Result<Option<T>, E> {
        let s = self.slot();
        let seen = s.rings.load(Ordering::SeqCst);
        let at = u64::from(seen.wrapping_add(batch.max(1)));
        s.wake_at.store(ASLEEP | at, Ordering::SeqCst);
        let got = match ready() {
            Ok(None) => {
                futex_wait(&s.rings, seen, timeout_ns);
                Ok(None)
            }
            other => other,
        };
        s.wake_at.store(AWAKE, Ordering::SeqCst);
        got
    }
}

/// `FUTEX_WAIT` (shared, not private: the word is in a mapping of several processes) while
/// `word` holds `expected`, at most `timeout_ns`.
fn futex_wait(word: &AtomicU32, expected: u32, timeout_ns: u64) {
    let ts = libc::timespec {
        tv_sec: (timeout_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (timeout_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: a valid aligned word in a shared mapping, a valid timespec; the kernel only
    // reads them. EAGAIN (the word moved), EINTR and ETIMEDOUT all mean: poll again.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAIT,
            expected,
            &ts as *const libc::timespec,
            std::ptr::null::<u32>(),
            0u32,
        );
    }
}

/// Wakes every sleeper on `word`.
fn futex_wake(word: &AtomicU32) {
    // SAFETY: a valid aligned word in a shared mapping.
    unsafe {
        libc::syscall(
            libc::SYS_futex,
            word.as_ptr(),
            libc::FUTEX_WAKE,
            i32::MAX,
            std::ptr::null::<libc::timespec>(),
            std::ptr::null::<u32>(),
            0u32,
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::time::{Duration, Instant};

    fn run_id(tag: &str) -> String {
        format!("bell-{tag}-{}", std::process::id())
    }

    #[test]
    fn a_ring_wakes_a_sleeper_at_once_and_nothing_is_left_behind() {
        let id = run_id("wake");
        let bells = Doorbells::open(&id).unwrap();
        let bell = bells.bell(Role::Controller);
        let flag = Arc::new(std::sync::atomic::AtomicBool::new(false));
        let (b2, f2) = (bell.clone(), Arc::clone(&flag));
        let ringer = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            f2.store(true, Ordering::SeqCst);
            b2.ring();
        });
        let t0 = Instant::now();
        loop {
            let got = bell.sleep(1, 5_000_000_000, || {
                Ok::<_, ()>(flag.load(Ordering::SeqCst).then_some(()))
            });
            if got == Ok(Some(())) || flag.load(Ordering::SeqCst) {
                break;
            }
        }
        // Woken by the ring, not by the 5 s timeout.
        assert!(t0.elapsed() < Duration::from_secs(2), "{:?}", t0.elapsed());
        ringer.join().unwrap();
        bells.unlink();
        assert!(!path(&id).exists());
    }

    #[test]
    fn a_batched_sleeper_is_not_woken_before_its_count() {
        let bells = Doorbells::open(&run_id("batch")).unwrap();
        bells.unlink();
        let bell = bells.bell(Role::Recorder);
        let b2 = bell.clone();
        let ringer = std::thread::spawn(move || {
            for _ in 0..3 {
                std::thread::sleep(Duration::from_millis(30));
                b2.ring();
            }
        });
        let t0 = Instant::now();
        // Woken by the third ring (about 90 ms), neither by the first nor by the timeout.
        let _ = bell.sleep(3, 3_000_000_000, || Ok::<Option<()>, ()>(None));
        let dt = t0.elapsed();
        ringer.join().unwrap();
        assert!(dt >= Duration::from_millis(80), "{dt:?}");
        assert!(dt < Duration::from_secs(2), "{dt:?}");
    }

    #[test]
    fn two_mappings_of_one_run_share_their_words() {
        let id = run_id("share");
        let a = Doorbells::open(&id).unwrap();
        let b = Doorbells::open(&id).unwrap();
        a.unlink();
        a.bell(Role::Plant).ring();
        a.bell(Role::Plant).ring();
        assert_eq!(b.slot(Role::Plant).rings.load(Ordering::SeqCst), 2);
        assert_eq!(b.slot(Role::Detector).rings.load(Ordering::SeqCst), 0);
    }
}
