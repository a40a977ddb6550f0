//! One sweep at a time in an output folder: an advisory lock (`flock`, through
//! [`std::fs::File::try_lock`]) held on the open file `DIR/.lqc-sweep.lock` for as long as
//! the sweep writes there. The kernel releases it when its holder ends, however it ends,
//! so no lock is ever stale; and a lock belongs to an open file, not to a process, so two
//! calls in one process (two threads of a Python program) exclude each other too. Two
//! sweeps of different specs into one folder would leave `sweep.json` describing one and
//! `jobs.csv` the other.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read as _, Seek as _, Write as _};
use std::path::{Path, PathBuf};

use lqc_io::error::{UserError, UserResult};

/// The lock file of an output folder.
pub const LOCK_FILE: &str = ".lqc-sweep.lock";

/// The held lock of an output folder, released when dropped (the file stays: removing
/// it would let a later sweep lock a new file while another still holds the old one).
#[derive(Debug)]
pub struct FolderLock {
    dir: PathBuf,
    _file: File,
}

impl FolderLock {
    /// Take the lock of `dir` at once; one held by another sweep is an error that names
    /// its holder (as the holder wrote it: pid and start time).
    pub fn take(dir: &Path) -> UserResult<Self> {
        let path = dir.join(LOCK_FILE);
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(|e| {
                UserError::failure(format!(
                    "cannot open {}: {}",
                    path.display(),
                    lqc_io::npy::io_reason(&e)
                ))
            })?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut holder = String::new();
                let _ = file.read_to_string(&mut holder);
                let holder = holder.trim();
                let who = if holder.is_empty() {
                    "another lqc sweep".to_string()
                } else {
                    format!("another lqc sweep ({})", lqc::error::cut(holder))
                };
                return Err(UserError::input(format!(
                    "{}: {who} is writing there; wait for it, or give another --output",
                    dir.display()
                )));
            }
            Err(TryLockError::Error(e)) => {
                return Err(UserError::failure(format!(
                    "cannot lock {}: {e}",
                    path.display()
                )))
            }
        }
        // The holder, for the message of the next sweep that finds the folder taken.
        let since = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_secs());
        let _ = file.set_len(0);
        let _ = file.rewind();
        let _ = write!(
            file,
            "pid {}, thread {:?}, since {since} s after the epoch",
            std::process::id(),
            std::thread::current().id()
        );
        let _ = file.flush();
        Ok(Self {
            dir: dir.to_path_buf(),
            _file: file,
        })
    }

    /// Whether this is the lock of `dir` (the same folder, however spelled).
    pub fn is_of(&self, dir: &Path) -> bool {
        lqc_io::atomic::same_file(&self.dir, dir)
    }
}
