//! One owner per results folder: a sweep holds an exclusive lock on `DIR/sweep.lock` from
//! before its first write to its end, and writes its process id there for the message another
//! process gets. Readers of a folder (merge) take it shared, so they never read a shard that a
//! sweep is still writing. The lock is the operating system's (`flock`), so it goes away with
//! the process however the process ends; the file itself stays and means nothing when unheld.

use std::fs::{File, OpenOptions, TryLockError};
use std::io::{Read, Seek, Write};
use std::path::{Path, PathBuf};

/// The lock file's name inside a folder.
pub const LOCK_FILE: &str = "sweep.lock";

/// A held lock; released when dropped.
#[derive(Debug)]
pub struct FolderLock {
    _file: File,
}

/// Why a folder could not be locked.
#[derive(Debug, thiserror::Error)]
pub enum LockError {
    #[error("is in use by another sweep ({holder}); wait for it to end, or choose another folder")]
    Held { holder: String },
    #[error("cannot lock {}: {source}", path.display())]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
}

fn holder(file: &mut File) -> String {
    let mut text = String::new();
    let _ = file.rewind();
    let _ = file.take(64).read_to_string(&mut text);
    match text.trim().parse::<u32>() {
        Ok(pid) => format!("process {pid}"),
        Err(_) => "a process that has not written its id yet".into(),
    }
}

impl FolderLock {
    /// Takes `dir`'s lock for writing (the folder must exist).
    pub fn exclusive(dir: &Path) -> Result<Self, LockError> {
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
                return Err(LockError::Held {
                    holder: holder(&mut file),
                });
            }
            Err(TryLockError::Error(e)) => return Err(io(e)),
        }
        file.set_len(0).map_err(io)?;
        file.rewind().map_err(io)?;
        writeln!(file, "{}", std::process::id()).map_err(io)?;
        Ok(Self { _file: file })
    }

    /// Takes `dir`'s lock for reading; `None` when the folder has no lock file (no sweep
    /// ever wrote there, so none is writing).
    pub fn shared(dir: &Path) -> Result<Option<Self>, LockError> {
        let path = dir.join(LOCK_FILE);
        let mut file = match File::open(&path) {
            Ok(f) => f,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(None),
            Err(source) => return Err(LockError::Io { path, source }),
        };
        match file.try_lock_shared() {
            Ok(()) => Ok(Some(Self { _file: file })),
            Err(TryLockError::WouldBlock) => Err(LockError::Held {
                holder: holder(&mut file),
            }),
            Err(TryLockError::Error(source)) => Err(LockError::Io { path, source }),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_second_owner_is_refused_with_the_first_ones_pid_until_it_lets_go() {
        let dir = std::env::temp_dir().join(format!("cubli-lock-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let first = FolderLock::exclusive(&dir).unwrap();
        let why = FolderLock::exclusive(&dir).unwrap_err().to_string();
        assert!(
            why.contains(&format!("process {}", std::process::id())),
            "{why}"
        );
        assert!(FolderLock::shared(&dir).is_err());
        drop(first);
        let reader = FolderLock::shared(&dir).unwrap();
        assert!(reader.is_some());
        assert!(FolderLock::exclusive(&dir).is_err());
        drop(reader);
        assert!(FolderLock::exclusive(&dir).is_ok());
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
