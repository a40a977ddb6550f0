//! Every output file is written atomically: into a temporary file in the same folder,
//! flushed to disk (`fsync`), then renamed onto its path. A failed, interrupted or killed
//! run leaves the earlier file as it was (or no file), never a partial one; concurrent
//! writers of one path leave one complete file. Writability is checked before any work
//! ([`check_writable`]), so a missing or read-only folder is found before an hour of work.

use std::fs::{File, OpenOptions};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

use crate::error::{UserError, UserResult};

/// A file being written: a temporary file beside its path, renamed onto the path by
/// [`AtomicFile::commit`]. Dropped without a commit, the temporary file is removed.
///
/// A path that is a symbolic link is written through: the temporary file goes beside the
/// link's target, which is replaced (the link stays). A path that exists and is not a
/// regular file (`/dev/null`, `/dev/stdout`, a FIFO) is written directly: renaming onto it
/// would replace the device.
pub struct AtomicFile {
    path: PathBuf,
    tmp: PathBuf,
    file: Option<File>,
    direct: bool,
    /// Bytes written, and how many of them the disk was asked to start writing
    /// ([`WRITEBACK_CHUNK`]).
    written: u64,
    written_back: u64,
}

/// Every this many bytes written, the disk is asked to start writing them back
/// (`posix_fadvise`, which does not wait), so that the `fsync` of
/// [`AtomicFile::commit`] finds most of a large output on disk already.
pub const WRITEBACK_CHUNK: u64 = 4 << 20;

/// Where `path` really is: the target of a symbolic link, else `path`.
fn target(path: &Path) -> PathBuf {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => {
            std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
        }
        _ => path.to_path_buf(),
    }
}

/// Whether `path` exists and is something other than a regular file or a folder.
fn is_special(path: &Path) -> bool {
    std::fs::metadata(path).is_ok_and(|m| !m.is_file() && !m.is_dir())
}

/// The folder a path's file lives in (`.` for a bare file name).
fn folder(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// A fresh temporary name beside `path`, with `path`'s extension (plotting backends choose
/// the format by it).
fn temporary(path: &Path) -> PathBuf {
    static COUNTER: AtomicU64 = AtomicU64::new(0);
    let n = COUNTER.fetch_add(1, Ordering::Relaxed);
    let name = path
        .file_name()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "output".into());
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    folder(path).join(format!(".{name}.lqc-tmp-{}-{n}{ext}", std::process::id()))
}

fn write_error(path: &Path, e: &std::io::Error) -> UserError {
    UserError::failure(format!(
        "cannot write {}: {}",
        path.display(),
        crate::npy::io_reason(e)
    ))
}

impl AtomicFile {
    /// Start writing `path` (a symbolic link there is written through: the user's
    /// `--output` names the file it wants).
    pub fn create(path: &Path) -> UserResult<Self> {
        Self::open(path, true)
    }

    /// Start writing the entry `path` of an output folder, a file the program names
    /// (`report.html`, `runs/<id>.json`): whatever is at the entry is replaced, a
    /// symbolic link planted there included, never written through.
    pub fn create_entry(path: &Path) -> UserResult<Self> {
        Self::open(path, false)
    }

    fn open(path: &Path, follow_links: bool) -> UserResult<Self> {
        let link = std::fs::symlink_metadata(path).is_ok_and(|m| m.file_type().is_symlink());
        if is_special(path) && (follow_links || !link) {
            let file = OpenOptions::new()
                .write(true)
                .open(path)
                .map_err(|e| write_error(path, &e))?;
            return Ok(Self {
                path: path.to_path_buf(),
                tmp: path.to_path_buf(),
                file: Some(file),
                direct: true,
                written: 0,
                written_back: 0,
            });
        }
        let path = if follow_links {
            target(path)
        } else {
            path.to_path_buf()
        };
        let tmp = temporary(&path);
        let file = OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)
            .map_err(|e| write_error(&path, &e))?;
        Ok(Self {
            path,
            tmp,
            file: Some(file),
            direct: false,
            written: 0,
            written_back: 0,
        })
    }

    /// The temporary path being written (for writers that need a path).
    pub fn temporary_path(&self) -> &Path {
        &self.tmp
    }

    /// Flush to disk and rename onto the path (then flush the folder's entry).
    pub fn commit(mut self) -> UserResult<()> {
        let mut file = self.file.take().expect("committed once");
        if self.direct {
            return file.flush().map_err(|e| write_error(&self.path, &e));
        }
        file.sync_all().map_err(|e| write_error(&self.path, &e))?;
        drop(file);
        std::fs::rename(&self.tmp, &self.path).map_err(|e| write_error(&self.path, &e))?;
        if let Ok(dir) = File::open(folder(&self.path)) {
            let _ = dir.sync_all();
        }
        Ok(())
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        let file = self.file.as_mut().expect("not committed");
        let n = file.write(buf)?;
        self.written += n as u64;
        if !self.direct && self.written - self.written_back >= WRITEBACK_CHUNK {
            start_writeback(file, self.written_back, self.written - self.written_back);
            self.written_back = self.written;
        }
        Ok(n)
    }
    fn flush(&mut self) -> std::io::Result<()> {
        self.file.as_mut().expect("not committed").flush()
    }
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if self.file.take().is_some() && !self.direct {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

/// Ask the disk to start writing `len` bytes of `file` from `offset`, without waiting:
/// `posix_fadvise(POSIX_FADV_DONTNEED)`, which on Linux starts the writeback of the
/// range's dirty pages and returns. A hint: its failure changes nothing (`fsync` decides).
#[cfg(target_os = "linux")]
fn start_writeback(file: &File, offset: u64, len: u64) {
    let _ = rustix::fs::fadvise(
        file,
        offset,
        std::num::NonZeroU64::new(len),
        rustix::fs::Advice::DontNeed,
    );
}

#[cfg(not(target_os = "linux"))]
fn start_writeback(_file: &File, _offset: u64, _len: u64) {}

/// Write `bytes` to `path` atomically.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> UserResult<()> {
    let mut f = AtomicFile::create(path)?;
    f.write_all(bytes).map_err(|e| write_error(path, &e))?;
    f.commit()
}

/// Run `draw` on a temporary path beside `path` (for writers that take a path, such as
/// the plotting backends), then rename the finished file onto `path`.
pub fn write_via_path(path: &Path, draw: impl FnOnce(&Path) -> UserResult<()>) -> UserResult<()> {
    let f = AtomicFile::create(path)?;
    draw(f.temporary_path())?;
    f.commit()
}

/// Write `bytes` to the entry `path` of an output folder atomically, replacing what is
/// there (see [`AtomicFile::create_entry`]).
pub fn write_entry(path: &Path, bytes: &[u8]) -> UserResult<()> {
    let mut f = AtomicFile::create_entry(path)?;
    f.write_all(bytes).map_err(|e| write_error(path, &e))?;
    f.commit()
}

/// [`write_via_path`] for the entry `path` of an output folder ([`write_entry`]).
pub fn write_entry_via_path(
    path: &Path,
    draw: impl FnOnce(&Path) -> UserResult<()>,
) -> UserResult<()> {
    let f = AtomicFile::create_entry(path)?;
    draw(f.temporary_path())?;
    f.commit()
}

/// Whether `a` and `b` are one file: the same device and inode (a hard link, a symbolic
/// link to it, another spelling of the path), or, for a path that does not exist yet, the
/// same canonical path.
pub fn same_file(a: &Path, b: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (std::fs::metadata(a), std::fs::metadata(b)) {
        (Ok(x), Ok(y)) => x.dev() == y.dev() && x.ino() == y.ino(),
        _ => match (std::fs::canonicalize(a), std::fs::canonicalize(b)) {
            (Ok(x), Ok(y)) => x == y,
            _ => false,
        },
    }
}

/// Refuse, before any work, an output (`flag` `output`) that is one of the `inputs`
/// (`(flag, path)`): writing it would destroy what the command reads.
pub fn refuse_alias(output: &Path, flag: &str, inputs: &[(&str, &Path)]) -> UserResult<()> {
    if is_special(output) {
        return Ok(());
    }
    match inputs.iter().find(|(_, input)| same_file(output, input)) {
        Some((input_flag, input)) => Err(UserError::input(format!(
            "{flag} {} is the {input_flag} file {}: writing it would destroy the input; choose another output",
            output.display(),
            input.display()
        ))),
        None => Ok(()),
    }
}

/// Check, before any work, that `path` can be written: its folder exists and takes a
/// new file, and `path` is not a folder.
pub fn check_writable(path: &Path, flag: &str) -> UserResult<()> {
    if is_special(path) {
        return OpenOptions::new()
            .write(true)
            .open(path)
            .map(drop)
            .map_err(|e| {
                UserError::input(format!(
                    "{flag} {}: {}",
                    path.display(),
                    crate::npy::io_reason(&e)
                ))
            });
    }
    let path = &target(path);
    if path.is_dir() {
        return Err(UserError::input(format!(
            "{flag} {}: is a folder, not a file",
            path.display()
        )));
    }
    let dir = folder(path);
    if !dir.is_dir() {
        return Err(UserError::input(format!(
            "{flag} {}: the folder {} does not exist",
            path.display(),
            dir.display()
        )));
    }
    let probe = AtomicFile::create(path).map_err(|e| {
        let reason = e.message.rsplit(": ").next().unwrap_or("").to_string();
        if path.exists() {
            // The file is there; what fails is the new file beside it that replaces it.
            UserError::input(format!(
                "{flag} {}: exists, but the folder {} takes no new file ({reason}), so it cannot be replaced",
                path.display(),
                dir.display()
            ))
        } else {
            UserError::input(format!(
                "{flag} {}: {}",
                path.display(),
                e.message.trim_start_matches("cannot write ")
            ))
        }
    })?;
    drop(probe);
    Ok(())
}

/// Check that the folder `dir` exists or can be made, and takes new files.
pub fn check_folder(dir: &Path, flag: &str) -> UserResult<()> {
    std::fs::create_dir_all(dir).map_err(|e| {
        UserError::input(format!(
            "{flag} {}: cannot create the folder: {}",
            dir.display(),
            crate::npy::io_reason(&e)
        ))
    })?;
    check_writable(&dir.join("summary.md"), flag)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::BufWriter;

    /// An output of several writeback chunks, written through a buffer as `JsonStream`
    /// writes, arrives whole; before the commit the earlier file is untouched.
    #[test]
    fn a_large_output_arrives_whole_after_its_early_writebacks() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("out.json");
        std::fs::write(&path, b"earlier").unwrap();
        let bytes: Vec<u8> = (0..(2 * WRITEBACK_CHUNK + 12345))
            .map(|i| (i % 251) as u8)
            .collect();
        let mut out = BufWriter::with_capacity(1 << 20, AtomicFile::create(&path).unwrap());
        for piece in bytes.chunks(700_001) {
            out.write_all(piece).unwrap();
        }
        let file = out.into_inner().map_err(|e| e.into_error()).unwrap();
        assert!(
            file.written_back >= 2 * WRITEBACK_CHUNK,
            "{}",
            file.written_back
        );
        assert_eq!(std::fs::read(&path).unwrap(), b"earlier");
        file.commit().unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), bytes);
    }
}
