//! Opening the daemon's own files without trusting what sits at their paths: every read goes
//! through a size cap (a link to /dev/zero or a runaway file is refused with the cap named,
//! never read into memory), the daemon's own files must be regular files (a FIFO would block
//! the start), and a temporary file is always created new, never opened through a link placed
//! where it will be.

use std::fs::{self, File, OpenOptions};
use std::io::{self, Read};
use std::os::unix::fs::OpenOptionsExt;
use std::path::Path;

/// Why a capped read gave no bytes.
#[derive(Debug, thiserror::Error)]
pub enum CappedReadError {
    #[error("{0}")]
    Io(#[from] io::Error),
    #[error("larger than {}", shown_size(*cap_bytes))]
    TooLarge { cap_bytes: u64 },
}

impl CappedReadError {
    /// True when nothing is at the path.
    pub fn is_not_found(&self) -> bool {
        matches!(self, Self::Io(e) if e.kind() == io::ErrorKind::NotFound)
    }
}

/// Why a capped read of a regular file gave no bytes.
#[derive(Debug, thiserror::Error)]
pub enum RegularReadError {
    #[error(transparent)]
    Capped(#[from] CappedReadError),
    #[error("not a regular file ({kind})")]
    NotRegular { kind: &'static str },
}

impl From<io::Error> for RegularReadError {
    fn from(e: io::Error) -> Self {
        Self::Capped(CappedReadError::Io(e))
    }
}

impl RegularReadError {
    /// True when nothing is at the path.
    pub fn is_not_found(&self) -> bool {
        matches!(self, Self::Capped(e) if e.is_not_found())
    }
}

/// A size for a message: whole KiB or MiB where it is one.
fn shown_size(bytes: u64) -> String {
    const MIB: u64 = 1024 * 1024;
    match bytes {
        b if b >= MIB && b % MIB == 0 => format!("{} MiB", b / MIB),
        b if b >= 1024 && b % 1024 == 0 => format!("{} KiB", b / 1024),
        b => format!("{b} bytes"),
    }
}

/// Reads at most `cap_bytes` from `path` (anything: a pipe from the shell's `<(…)` too);
/// more is `TooLarge`, found after reading one byte past the cap.
pub fn read_capped(path: &Path, cap_bytes: u64) -> Result<Vec<u8>, CappedReadError> {
    take_capped(File::open(path)?, cap_bytes)
}

/// Reads a regular file of at most `cap_bytes`. It is opened without blocking (a FIFO at the
/// path would otherwise wait for a writer) and its kind checked before any byte is read.
pub fn read_regular_capped(path: &Path, cap_bytes: u64) -> Result<Vec<u8>, RegularReadError> {
    let f = OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)?;
    let kind = f.metadata()?.file_type();
    if !kind.is_file() {
        use std::os::unix::fs::FileTypeExt;
        let kind = match () {
            _ if kind.is_dir() => "a directory",
            _ if kind.is_fifo() => "a FIFO",
            _ if kind.is_char_device() => "a character device",
            _ if kind.is_block_device() => "a block device",
            _ if kind.is_socket() => "a socket",
            _ => "a special file",
        };
        return Err(RegularReadError::NotRegular { kind });
    }
    Ok(take_capped(f, cap_bytes)?)
}

fn take_capped(f: File, cap_bytes: u64) -> Result<Vec<u8>, CappedReadError> {
    let mut bytes = Vec::new();
    f.take(cap_bytes.saturating_add(1))
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > cap_bytes {
        return Err(CappedReadError::TooLarge { cap_bytes });
    }
    Ok(bytes)
}

/// Creates `path` new for writing, with `mode`: `O_CREAT | O_EXCL | O_NOFOLLOW`, so whatever
/// is at the path (a link, a file) is never opened. What is there (a temporary file left by a
/// kill mid-write, or a planted link) is removed first; removing a link removes the link, not
/// what it points at. A link planted again between the two steps makes the create fail, and
/// the caller's next write tries again.
pub fn create_fresh(path: &Path, mode: u32) -> io::Result<File> {
    match fs::remove_file(path) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::NotFound => {}
        Err(e) => return Err(e),
    }
    OpenOptions::new()
        .write(true)
        .create_new(true)
        .custom_flags(libc::O_NOFOLLOW)
        .mode(mode)
        .open(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_are_capped_and_sizes_are_named() {
        let tmp = tempfile::tempdir().unwrap();
        let p = tmp.path().join("f");
        fs::write(&p, b"12345").unwrap();
        assert_eq!(read_capped(&p, 5).unwrap(), b"12345");
        let err = read_regular_capped(&p, 4).unwrap_err();
        assert_eq!(err.to_string(), "larger than 4 bytes");
        let err = read_capped(Path::new("/dev/zero"), 2 * 1024 * 1024).unwrap_err();
        assert_eq!(err.to_string(), "larger than 2 MiB");
        let err = read_regular_capped(tmp.path(), 64).unwrap_err();
        assert_eq!(err.to_string(), "not a regular file (a directory)");
        assert!(
            read_capped(&tmp.path().join("none"), 1)
                .unwrap_err()
                .is_not_found()
        );
    }
}
