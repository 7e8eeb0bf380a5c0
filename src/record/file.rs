//! Output files: checked before a run, written where no one else writes, and given their final
//! name only when complete.
//!
//! - A regular file is written to a temporary file of its own beside the final name (created
//!   exclusively, named `<name>.<pid>-<n>.partial`) and renamed over the final name when
//!   complete, so concurrent writers never mix and the last to finish wins whole.
//! - A symbolic link is followed: the file it points to is replaced and the link stays.
//! - An existing character device (such as /dev/null) is written straight through; a named pipe
//!   too, if a reader has it open; sockets and block devices are refused.
//! - Temporary files are registered here and removed on every exit path: on drop, and by
//!   [`remove_temporaries`] from the signal handler (SIGINT, SIGTERM, SIGHUP).
//!
//! [`check_outputs`] refuses, before any work, an output that is an input of the run or
//! another of its outputs, a directory, or a path whose folder is missing or read-only.

use std::fs::{File, OpenOptions};
use std::io::{BufWriter, ErrorKind};
use std::os::unix::fs::{FileTypeExt, MetadataExt, OpenOptionsExt};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};

/// Temporary files alive in this process, removed by [`remove_temporaries`].
static TEMPORARIES: Mutex<Vec<PathBuf>> = Mutex::new(Vec::new());
static SEQUENCE: AtomicU64 = AtomicU64::new(0);

fn registry() -> std::sync::MutexGuard<'static, Vec<PathBuf>> {
    TEMPORARIES.lock().unwrap_or_else(|e| e.into_inner())
}

/// Removes every temporary file of this process and returns how many there were. The lock is
/// kept, so no new temporary file appears afterwards: call it only to end the process.
pub fn remove_temporaries() -> (usize, std::sync::MutexGuard<'static, Vec<PathBuf>>) {
    let mut list = registry();
    let n = list.len();
    for p in list.drain(..) {
        let _ = std::fs::remove_file(p);
    }
    (n, list)
}

/// How the final name is taken at the end.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Naming {
    /// Replace whatever file has the name (the user named it).
    Replace,
    /// Never replace: if the name is taken, use `<stem>-2.<ext>`, `<stem>-3.<ext>`, ...
    /// (names the program chose itself).
    Fresh,
}

/// Where an output's bytes go.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Target {
    /// A regular file, existing or new, at this path (symbolic links resolved).
    Regular(PathBuf),
    /// An existing special file written through.
    Special(PathBuf),
}

fn refuse(why: String) -> std::io::Error {
    std::io::Error::new(ErrorKind::InvalidInput, why)
}

/// Where the bytes of `path` go, or why they cannot.
fn resolve(path: &Path) -> std::io::Result<Target> {
    if path.as_os_str().is_empty() {
        return Err(refuse("an empty path".into()));
    }
    match std::fs::symlink_metadata(path) {
        Ok(link) => {
            let is_link = link.file_type().is_symlink();
            let meta = if is_link {
                std::fs::metadata(path).map_err(|_| {
                    refuse("is a symbolic link to a missing file; refusing to replace it".into())
                })?
            } else {
                link
            };
            let real = if is_link {
                std::fs::canonicalize(path)?
            } else {
                path.to_path_buf()
            };
            let ft = meta.file_type();
            if ft.is_dir() {
                Err(refuse("is a directory".into()))
            } else if ft.is_file() {
                check_folder(&real)?;
                Ok(Target::Regular(real))
            } else if ft.is_char_device() || ft.is_fifo() {
                Ok(Target::Special(real))
            } else if ft.is_block_device() {
                Err(refuse("is a block device; refusing to write to it".into()))
            } else {
                Err(refuse(
                    "is a socket or other special file; refusing to write to it".into(),
                ))
            }
        }
        Err(e) if e.kind() == ErrorKind::NotFound => {
            check_folder(path)?;
            Ok(Target::Regular(path.to_path_buf()))
        }
        Err(e) => Err(e),
    }
}

/// The folder of `path`, which must exist and be writable.
fn folder_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

fn check_folder(path: &Path) -> std::io::Result<()> {
    let dir = folder_of(path);
    match std::fs::metadata(&dir) {
        Ok(m) if !m.is_dir() => Err(refuse(format!("{} is not a folder", dir.display()))),
        // No write bit for anyone: read-only by intent, even for a user who could override it.
        Ok(m) if m.permissions().readonly() => {
            Err(refuse(format!("the folder {} is read-only", dir.display())))
        }
        Ok(_) => Ok(()),
        Err(_) => Err(refuse(format!(
            "the folder {} does not exist",
            dir.display()
        ))),
    }
}

/// What identifies a file: device and inode when it exists, else its absolute path.
#[derive(Debug, PartialEq, Eq)]
enum Identity {
    Inode(u64, u64),
    Path(PathBuf),
}

fn identity(path: &Path) -> Identity {
    if let Ok(m) = std::fs::metadata(path) {
        return Identity::Inode(m.dev(), m.ino());
    }
    let dir = std::fs::canonicalize(folder_of(path)).unwrap_or_else(|_| folder_of(path));
    Identity::Path(dir.join(path.file_name().unwrap_or_default()))
}

/// Checks a command's outputs before any work: each is checked by the rules of the module
/// documentation and must be none of `inputs` and no other output of the same command.
/// `outputs` pairs the option that names each output (for messages) with its path.
pub fn check_outputs(inputs: &[PathBuf], outputs: &[(&str, &Path)]) -> Result<(), OutputError> {
    let error = |option: &str, path: &Path, why: String| OutputError {
        option: option.to_string(),
        path: path.to_path_buf(),
        why,
    };
    for (k, (option, path)) in outputs.iter().enumerate() {
        let target = resolve(path).map_err(|e| error(option, path, e.to_string()))?;
        if matches!(target, Target::Special(_)) {
            continue;
        }
        let id = identity(path);
        if let Some(input) = inputs.iter().find(|i| identity(i) == id) {
            return Err(error(
                option,
                path,
                format!(
                    "is an input of this run ({}); refusing to overwrite it",
                    input.display()
                ),
            ));
        }
        if let Some((other, _)) = outputs[..k].iter().find(|(_, p)| identity(p) == id) {
            return Err(error(
                option,
                path,
                format!("is also the file of {other}; give each output its own file"),
            ));
        }
    }
    Ok(())
}

/// An output path refused before the run.
#[derive(Debug, thiserror::Error)]
#[error("{option} {}: {why}", path.display())]
pub struct OutputError {
    /// The option that named the path.
    pub option: String,
    /// The path refused.
    pub path: PathBuf,
    /// Why.
    pub why: String,
}

/// A file being written: a registered temporary file beside its final name, or a special file
/// written through. Dropped without [`Pending::commit`], its temporary file is removed.
#[derive(Debug)]
pub struct Pending {
    /// The name the user gave.
    path: PathBuf,
    target: Target,
    /// The temporary file of a regular target.
    temporary: Option<PathBuf>,
    naming: Naming,
}

impl Pending {
    /// Creates the file that receives the bytes of `path` and opens it for writing.
    pub fn create(path: &Path, naming: Naming) -> std::io::Result<(Self, File)> {
        Self::create_with(path, naming, false)
    }

    /// [`Pending::create`] with a temporary name that ends in the final name's extension
    /// (`NAME.<pid>-<n>.partial.png`), for writers that choose the format by it.
    pub fn create_keeping_extension(path: &Path, naming: Naming) -> std::io::Result<(Self, File)> {
        Self::create_with(path, naming, true)
    }

    fn create_with(
        path: &Path,
        naming: Naming,
        keep_extension: bool,
    ) -> std::io::Result<(Self, File)> {
        let target = resolve(path)?;
        match &target {
            Target::Special(real) => {
                // A pipe without a reader is refused rather than waited on.
                let file = OpenOptions::new()
                    .write(true)
                    .custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32)
                    .open(real)
                    .map_err(|e| match e.raw_os_error() {
                        Some(n) if n == rustix::io::Errno::NXIO.raw_os_error() => {
                            refuse("is a named pipe that no one reads".into())
                        }
                        _ => e,
                    })?;
                let file = blocking(file)?;
                Ok((
                    Self {
                        path: path.to_path_buf(),
                        target,
                        temporary: None,
                        naming,
                    },
                    file,
                ))
            }
            Target::Regular(real) => {
                let dir = folder_of(real);
                let name = real.file_name().unwrap_or_default().to_string_lossy();
                let mut list = registry();
                loop {
                    let n = SEQUENCE.fetch_add(1, Ordering::Relaxed);
                    let extension = match (keep_extension, real.extension()) {
                        (true, Some(e)) => format!(".{}", e.to_string_lossy()),
                        _ => String::new(),
                    };
                    let temporary = dir.join(format!(
                        "{name}.{}-{n}.partial{extension}",
                        std::process::id()
                    ));
                    match OpenOptions::new()
                        .write(true)
                        .create_new(true)
                        .open(&temporary)
                    {
                        Ok(file) => {
                            list.push(temporary.clone());
                            return Ok((
                                Self {
                                    path: path.to_path_buf(),
                                    target,
                                    temporary: Some(temporary),
                                    naming,
                                },
                                file,
                            ));
                        }
                        Err(e) if e.kind() == ErrorKind::AlreadyExists => continue,
                        Err(e) => return Err(e),
                    }
                }
            }
        }
    }

    /// The path the bytes are written to now (the temporary file, or the special file).
    pub fn write_path(&self) -> &Path {
        match (&self.temporary, &self.target) {
            (Some(t), _) => t,
            (None, Target::Special(p) | Target::Regular(p)) => p,
        }
    }

    /// The name the user gave.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// True when the file can be read back after writing (a regular file).
    pub fn is_regular(&self) -> bool {
        matches!(self.target, Target::Regular(_))
    }

    /// Gives the complete file its final name and returns that name (with [`Naming::Fresh`],
    /// possibly a numbered variant of the one asked for).
    pub fn commit(mut self) -> std::io::Result<PathBuf> {
        let Some(temporary) = self.temporary.take() else {
            return Ok(self.path.clone());
        };
        let Target::Regular(real) = &self.target else {
            unreachable!("only regular targets have temporary files");
        };
        // Holding the registry lock, a signal cannot remove the file between the two steps.
        let mut list = registry();
        let result = match self.naming {
            Naming::Replace => std::fs::rename(&temporary, real).map(|_| self.path.clone()),
            Naming::Fresh => claim_fresh(&temporary, real),
        };
        if result.is_err() {
            let _ = std::fs::remove_file(&temporary);
        }
        list.retain(|p| p != &temporary);
        result
    }
}

/// Links `temporary` under the first free name of `path`, `path-2`, ... (a hard link fails
/// if the name exists, so two processes never take the same one), then removes it.
fn claim_fresh(temporary: &Path, path: &Path) -> std::io::Result<PathBuf> {
    let stem = path.file_stem().unwrap_or_default().to_string_lossy();
    let ext = path
        .extension()
        .map(|e| format!(".{}", e.to_string_lossy()))
        .unwrap_or_default();
    for k in 1..10_000 {
        let candidate = match k {
            1 => path.to_path_buf(),
            k => path.with_file_name(format!("{stem}-{k}{ext}")),
        };
        match std::fs::hard_link(temporary, &candidate) {
            Ok(()) => {
                std::fs::remove_file(temporary)?;
                return Ok(candidate);
            }
            Err(e) if e.kind() == ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e),
        }
    }
    Err(refuse(format!(
        "no free name like {} is left",
        path.display()
    )))
}

/// Clears O_NONBLOCK again so that writes wait for a slow reader instead of failing.
fn blocking(file: File) -> std::io::Result<File> {
    let flags = rustix::fs::fcntl_getfl(&file)?;
    rustix::fs::fcntl_setfl(&file, flags - rustix::fs::OFlags::NONBLOCK)?;
    Ok(file)
}

impl Drop for Pending {
    fn drop(&mut self) {
        if let Some(t) = self.temporary.take() {
            let mut list = registry();
            let _ = std::fs::remove_file(&t);
            list.retain(|p| p != &t);
        }
    }
}

/// Why a file could not be written whole: it could not be created, or writing it failed
/// (its temporary file removed either way, nothing left under its name).
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The temporary file could not be created.
    #[error("cannot create {}: {source}", path.display())]
    Create {
        /// The file asked for.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// Writing or renaming it failed.
    #[error("writing {} failed: {source} (no file was left under that name)", path.display())]
    Write {
        /// The file asked for.
        path: PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
}

/// Writes `path` whole or not at all: `write` fills a temporary file, which takes the final
/// name only when it is complete. Errors name the path.
pub fn write_whole(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> std::io::Result<()>,
) -> Result<(), WriteError> {
    let mut file = AtomicFile::create(path).map_err(|source| WriteError::Create {
        path: path.to_path_buf(),
        source,
    })?;
    let finish = || -> std::io::Result<()> {
        write(file.writer()?)?;
        file.commit()
    };
    finish().map_err(|source| WriteError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// A buffered output file that appears under its final name only by [`AtomicFile::commit`].
pub struct AtomicFile {
    pending: Option<Pending>,
    writer: Option<BufWriter<File>>,
}

impl AtomicFile {
    /// Opens the output for `path` (a file the user named: replaced when complete).
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let (pending, file) = Pending::create(path, Naming::Replace)?;
        Ok(Self {
            pending: Some(pending),
            writer: Some(BufWriter::new(file)),
        })
    }

    /// The final path.
    pub fn path(&self) -> &Path {
        self.pending
            .as_ref()
            .map(Pending::path)
            .unwrap_or(Path::new(""))
    }

    /// The writer; after a commit, writes fail.
    pub fn writer(&mut self) -> std::io::Result<&mut BufWriter<File>> {
        self.writer
            .as_mut()
            .ok_or_else(|| std::io::Error::other("the file is already complete"))
    }

    /// Flushes, syncs and gives the file its final name.
    pub fn commit(&mut self) -> std::io::Result<()> {
        if let (Some(w), Some(pending)) = (self.writer.take(), self.pending.take()) {
            let file = w.into_inner().map_err(|e| e.into_error())?;
            if pending.is_regular() {
                file.sync_all()?;
            }
            drop(file);
            pending.commit()?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fresh_names_never_replace_one_another() {
        let dir = std::env::temp_dir().join(format!("cubli-fresh-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.rrd");
        let (a, _) = Pending::create(&path, Naming::Fresh).unwrap();
        let (b, _) = Pending::create(&path, Naming::Fresh).unwrap();
        assert_ne!(a.write_path(), b.write_path());
        assert_eq!(a.commit().unwrap(), path);
        assert_eq!(b.commit().unwrap(), dir.join("run-2.rrd"));
        let (c, _) = Pending::create(&path, Naming::Replace).unwrap();
        let temporary = c.write_path().to_path_buf();
        drop(c);
        assert!(!temporary.exists(), "a dropped file leaves nothing");
        let mut names: Vec<_> = std::fs::read_dir(&dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        assert_eq!(names, ["run-2.rrd", "run.rrd"]);
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
