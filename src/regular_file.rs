//! Opening the files a command is given (FMUs, scenarios, system files, FMU binaries): each
//! must be a regular file.
//!
//! Opening a FIFO for reading waits for a writer, so `shoal check some.fifo` used to block
//! forever; a directory opens but reads as an error only later, and a device (`/dev/zero`)
//! reads without end. Here the file is opened with `O_NONBLOCK` (an open that cannot wait) and
//! its type is read from the opened descriptor, so that nothing but a regular file is read and
//! no other file can be put in its place between the check and the open. For a regular file
//! `O_NONBLOCK` changes nothing.

use std::fs::File;
use std::io::{Error, ErrorKind, Read};
use std::os::unix::fs::{FileTypeExt, OpenOptionsExt};
use std::path::Path;

/// Opens `path` for reading if it is a regular file (a symbolic link to one is followed);
/// otherwise an error that says what it is (`is a FIFO (named pipe), not a regular file`).
pub fn open(path: &Path) -> std::io::Result<File> {
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK)
        .open(path)?;
    let kind = file.metadata()?.file_type();
    if kind.is_file() {
        return Ok(file);
    }
    let what = if kind.is_dir() {
        "a directory"
    } else if kind.is_fifo() {
        "a FIFO (named pipe)"
    } else if kind.is_char_device() {
        "a character device"
    } else if kind.is_block_device() {
        "a block device"
    } else if kind.is_socket() {
        "a socket"
    } else {
        "not a plain file"
    };
    Err(Error::new(
        ErrorKind::InvalidInput,
        format!("is {what}, not a regular file"),
    ))
}

/// The text of `path`, a regular file ([`open`]).
pub fn read_to_string(path: &Path) -> std::io::Result<String> {
    let mut text = String::new();
    open(path)?.read_to_string(&mut text)?;
    Ok(text)
}

/// The bytes of `path`, a regular file ([`open`]).
pub fn read(path: &Path) -> std::io::Result<Vec<u8>> {
    let mut bytes = Vec::new();
    open(path)?.read_to_end(&mut bytes)?;
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn refusal(path: &Path) -> String {
        open(path).unwrap_err().to_string()
    }

    #[test]
    fn only_regular_files_open() {
        let tmp = tempfile::tempdir().unwrap();
        let fifo = tmp.path().join("pipe.fmu");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        assert!(made.unwrap().success());
        // Without O_NONBLOCK this open would wait for a writer that never comes.
        assert_eq!(refusal(&fifo), "is a FIFO (named pipe), not a regular file");
        assert_eq!(refusal(tmp.path()), "is a directory, not a regular file");
        assert_eq!(
            refusal(Path::new("/dev/zero")),
            "is a character device, not a regular file"
        );
        let plain = tmp.path().join("a.toml");
        std::fs::write(&plain, "x = 1\n").unwrap();
        assert_eq!(read_to_string(&plain).unwrap(), "x = 1\n");
        let link = tmp.path().join("link.toml");
        std::os::unix::fs::symlink(&plain, &link).unwrap();
        assert_eq!(read(&link).unwrap(), b"x = 1\n");
        let e = open(&tmp.path().join("missing")).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::NotFound);
    }
}
