//! Reading the files users give: regular files only, and no more bytes than a size limit.
//!
//! A scene path that names `/dev/zero` would otherwise grow without end, and a named pipe would
//! block the command until some writer appears; both are refused before a byte is read. The
//! file is opened without blocking and checked again once open, so that a path swapped for a
//! pipe between the check and the open is refused too.

use std::fs::File;
use std::io::{ErrorKind, Read};
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// The most a scene, sweep or rule file may hold, bytes.
pub const TEXT_LIMIT: u64 = 16 << 20;
/// The most a results table (trials.csv, a trajectory CSV) may hold, bytes.
pub const TABLE_LIMIT: u64 = 8 << 30;

fn refuse(why: String) -> std::io::Error {
    std::io::Error::new(ErrorKind::InvalidInput, why)
}

fn describe(meta: &std::fs::Metadata) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    let ft = meta.file_type();
    if ft.is_dir() {
        "a folder"
    } else if ft.is_fifo() {
        "a named pipe"
    } else if ft.is_char_device() || ft.is_block_device() {
        "a device"
    } else if ft.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// The bytes of the regular file `path`, refused when it is not one or holds over `limit`.
pub fn read_bytes(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        return Err(refuse(format!(
            "is {}, not a regular file; refusing to read it",
            describe(&meta)
        )));
    }
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(rustix::fs::OFlags::NONBLOCK.bits() as i32)
        .open(path)?;
    let meta = file.metadata()?;
    if !meta.is_file() {
        return Err(refuse(format!(
            "is {}, not a regular file; refusing to read it",
            describe(&meta)
        )));
    }
    read_open(file, limit)
}

fn read_open(file: File, limit: u64) -> std::io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(refuse(format!(
            "holds over {} bytes, more than such a file may; refusing to read it",
            limit
        )));
    }
    Ok(bytes)
}

/// The text of the regular file `path` (UTF-8), within `limit` bytes.
pub fn read_text(path: &Path, limit: u64) -> std::io::Result<String> {
    String::from_utf8(read_bytes(path, limit)?).map_err(|e| {
        refuse(format!(
            "is not UTF-8 text (invalid byte at offset {})",
            e.utf8_error().valid_up_to()
        ))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn devices_pipes_and_folders_are_refused_and_large_files_bounded() {
        let e = read_bytes(Path::new("/dev/zero"), 10).unwrap_err();
        assert!(e.to_string().contains("a device"), "{e}");
        let e = read_bytes(Path::new("/"), 10).unwrap_err();
        assert!(e.to_string().contains("a folder"), "{e}");
        let dir = std::env::temp_dir().join(format!("cubli-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("pipe");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        assert!(made.unwrap().success());
        let e = read_bytes(&fifo, 10).unwrap_err();
        assert!(e.to_string().contains("a named pipe"), "{e}");
        let big = dir.join("big");
        std::fs::write(&big, [b'x'; 11]).unwrap();
        assert!(read_bytes(&big, 11).is_ok());
        let e = read_bytes(&big, 10).unwrap_err();
        assert!(e.to_string().contains("over 10 bytes"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
