//! One writer per folder: a run (or a comparison) holds an exclusive lock on
//! `DIR/.walker.lock` for as long as it writes there. The lock is the kernel's (`flock`), so
//! it is released when the process ends, however it ends; the file only tells who holds it.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, SeekFrom, Write};
use std::os::unix::fs::MetadataExt;
use std::path::{Path, PathBuf};

pub const LOCK_FILE: &str = ".walker.lock";

#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("{}: in use by {}", dir.display(), holder.map_or("another process".to_string(), |pid| format!("process {pid}")))]
    Held { dir: PathBuf, holder: Option<u32> },
    /// A symlink, folder or other non-file where the lock file goes: it is not followed
    /// (the pid would be written into whatever it points to).
    #[error("{}: not a regular file (a run's lock file is one; remove it)", .0.display())]
    NotAFile(PathBuf),
    #[error("{}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
}

impl LockError {
    /// Whether the folder given is the problem (in use, or its lock path not a file), as
    /// opposed to the lock failing on its way.
    pub fn is_bad_input(&self) -> bool {
        match self {
            LockError::Held { .. } | LockError::NotAFile(_) => true,
            LockError::Io { .. } => false,
        }
    }
}

/// The pid the last holder of `dir`'s lock wrote (it may have exited since).
pub fn last_holder(dir: &Path) -> Option<u32> {
    std::fs::read_to_string(dir.join(LOCK_FILE))
        .ok()
        .and_then(|t| t.trim().parse().ok())
}

/// Whether a process holds the folder's lock now, asked of the lock itself (a pid in the
/// file may have been reused by an unrelated process since it was written).
pub fn is_held(dir: &Path) -> bool {
    let path = dir.join(LOCK_FILE);
    if !path
        .symlink_metadata()
        .is_ok_and(|m| m.file_type().is_file())
    {
        return false; // no lock file, or none walker would use (never followed)
    }
    let Ok(file) = File::open(&path) else {
        return false;
    };
    matches!(file.try_lock_shared(), Err(TryLockError::WouldBlock))
}

/// Held while the value lives.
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
        let not_a_file = || LockError::NotAFile(path.clone());
        match path.symlink_metadata() {
            Ok(m) if !m.file_type().is_file() => return Err(not_a_file()),
            Err(e) if e.kind() != std::io::ErrorKind::NotFound => return Err(io(e)),
            _ => {}
        }
        let mut file = OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .map_err(io)?;
        // What was opened must be the file at the path itself: a symlink put there since
        // the check above was followed by open, and is refused before anything is written.
        let (opened, here) = (file.metadata().map_err(io)?, path.symlink_metadata());
        match here {
            Ok(m)
                if m.file_type().is_file()
                    && (m.dev(), m.ino()) == (opened.dev(), opened.ino()) => {}
            _ => return Err(not_a_file()),
        }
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
        assert!(is_held(dir.path()));
        drop(first);
        assert!(
            !is_held(dir.path()),
            "a lock file left behind is not a holder"
        );
        FolderLock::acquire(dir.path()).unwrap();
    }

    #[test]
    fn a_lock_path_that_is_a_symlink_or_a_folder_is_refused_and_not_followed() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("target.txt");
        std::fs::write(&target, "keep").unwrap();
        let run = dir.path().join("run");
        std::fs::create_dir(&run).unwrap();
        std::os::unix::fs::symlink(&target, run.join(LOCK_FILE)).unwrap();
        let e = FolderLock::acquire(&run).unwrap_err();
        assert!(
            matches!(e, LockError::NotAFile(_)) && e.is_bad_input(),
            "{e:?}"
        );
        assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep");
        // A dangling symlink is not followed to create its target either.
        std::fs::remove_file(run.join(LOCK_FILE)).unwrap();
        let absent = dir.path().join("absent");
        std::os::unix::fs::symlink(&absent, run.join(LOCK_FILE)).unwrap();
        assert!(matches!(
            FolderLock::acquire(&run),
            Err(LockError::NotAFile(_))
        ));
        assert!(!absent.exists());
        std::fs::remove_file(run.join(LOCK_FILE)).unwrap();
        std::fs::create_dir(run.join(LOCK_FILE)).unwrap();
        let e = FolderLock::acquire(&run).unwrap_err();
        assert!(
            matches!(e, LockError::NotAFile(_)) && e.is_bad_input(),
            "{e:?}"
        );
    }
}
