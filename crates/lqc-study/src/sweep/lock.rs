//! One sweep at a time in an output folder: `DIR/.lqc-sweep.lock` holds the pid of the
//! sweep writing there. Two sweeps of different specs into one folder would leave
//! `sweep.json` describing one and `jobs.csv` the other.

use std::io::Write as _;
use std::path::{Path, PathBuf};

use lqc_io::error::{UserError, UserResult};

/// The lock of an output folder, released (the file removed) when dropped.
#[derive(Debug)]
pub struct FolderLock {
    path: PathBuf,
}

/// Whether process `pid` is alive (Linux: `/proc/<pid>` exists; elsewhere: assume so).
fn alive(pid: u32) -> bool {
    if cfg!(target_os = "linux") {
        Path::new(&format!("/proc/{pid}")).exists()
    } else {
        true
    }
}

impl FolderLock {
    /// Take the lock of `dir`; a lock left by a process that no longer runs (killed) is
    /// taken over; one held by a running sweep is an error naming its pid.
    pub fn take(dir: &Path) -> UserResult<Self> {
        let path = dir.join(".lqc-sweep.lock");
        for _ in 0..2 {
            match std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .open(&path)
            {
                Ok(mut f) => {
                    let _ = write!(f, "{}", std::process::id());
                    return Ok(Self { path });
                }
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                    let holder = std::fs::read_to_string(&path)
                        .ok()
                        .and_then(|s| s.trim().parse::<u32>().ok());
                    match holder {
                        Some(pid) if pid != std::process::id() && alive(pid) => {
                            return Err(UserError::input(format!(
                                "{}: another lqc sweep (pid {pid}) is writing there; wait for it, or give another --output",
                                dir.display()
                            )))
                        }
                        _ => {
                            // A stale lock (its sweep was killed): take it over.
                            let _ = std::fs::remove_file(&path);
                        }
                    }
                }
                Err(e) => {
                    return Err(UserError::failure(format!(
                        "cannot create {}: {e}",
                        path.display()
                    )))
                }
            }
        }
        Err(UserError::failure(format!(
            "cannot take {} (removed and re-created by another process)",
            path.display()
        )))
    }
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let _ = std::fs::remove_file(&self.path);
    }
}
