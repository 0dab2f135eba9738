//! One writer per folder: a run (or a comparison) holds an exclusive lock on
//! `DIR/.walker.lock` for as long as it writes there. The lock is the kernel's (`flock`), so
//! it is released when the process ends, however it ends; the file only tells who holds it.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

pub const LOCK_FILE: &str = ".walker.lock";

#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("{}: in use by {}", dir.display(), holder.map_or("another process".to_string(), |pid| format!("process {pid}")))]
    Held { dir: PathBuf, holder: Option<u32> },
    #[error("{}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

/// Held while the value lives.
/// The pid the last holder of `dir`'s lock wrote (it may have exited since).
pub fn last_holder(dir: &Path) -> Option<u32> {
    std::fs::read_to_string(dir.join(LOCK_FILE))
        .ok()
        .and_then(|t| t.trim().parse().ok())
}

#[derive(Debug)]
pub struct FolderLock {
    _file: File,
}

impl FolderLock {
    /// Takes the lock of `dir` (which must exist) without waiting.
    pub fn acquire(dir: &Path) -> Result<FolderLock, LockError> {
        let path = dir.join(LOCK_FILE);
        let io = |source| LockError::Io {
            path: path.clone(),
            source,
        };
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        match file.try_lock() {
            Ok(()) => {}
            Err(TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = file.read_to_string(&mut text);
                return Err(LockError::Held {
                    dir: dir.to_path_buf(),
                    holder: text.trim().parse().ok(),
                });
            }
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        // The pid over the old one, then the rest cut: a reader never sees an empty file.
        file.seek(SeekFrom::Start(0)).map_err(io)?;
        let pid = format!("{}\n", std::process::id());
        file.write_all(pid.as_bytes()).map_err(io)?;
        file.set_len(pid.len() as u64).map_err(io)?;
        Ok(FolderLock { _file: file })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_holder_is_refused_with_the_first_ones_pid() {
        let dir = tempfile::tempdir().unwrap();
        let first = FolderLock::acquire(dir.path()).unwrap();
        match FolderLock::acquire(dir.path()) {
            Err(LockError::Held { holder, .. }) => assert_eq!(holder, Some(std::process::id())),
            other => panic!("{other:?}"),
        }
        drop(first);
        FolderLock::acquire(dir.path()).unwrap();
    }
}
