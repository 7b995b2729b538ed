//! Opening the files this crate reads, so that no input can make a reader
//! wait forever or read without end: only regular files are read (a FIFO
//! would block the open, `/dev/zero` never ends), opened without blocking
//! and checked by `fstat` on the open file (no race with a rename), and
//! read to the length the file had when it was opened. Text read a line at
//! a time is read within a bound per line ([`bounded_lines`]).

use std::fs::File;
use std::io::{BufRead, Read};
use std::path::Path;

/// What a path is when it is not a regular file, in words.
fn kind_of(file_type: std::fs::FileType) -> &'static str {
    use std::os::unix::fs::FileTypeExt;
    if file_type.is_dir() {
        "a directory"
    } else if file_type.is_fifo() {
        "a FIFO (named pipe)"
    } else if file_type.is_char_device() {
        "a character device"
    } else if file_type.is_block_device() {
        "a block device"
    } else if file_type.is_socket() {
        "a socket"
    } else {
        "not a regular file"
    }
}

/// `path` opened for reading, and its length, if it is a regular file;
/// anything else is refused by what it is, without waiting for a writer.
pub fn open_regular(path: &Path) -> std::io::Result<(File, u64)> {
    use std::os::unix::fs::OpenOptionsExt;
    let file = std::fs::OpenOptions::new()
        .read(true)
        // O_NONBLOCK: opening a FIFO returns at once instead of waiting
        // for a writer; regular files ignore it.
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)?;
    let metadata = file.metadata()?;
    if !metadata.is_file() {
        return Err(std::io::Error::new(
            std::io::ErrorKind::InvalidInput,
            format!(
                "{}: only regular files are read, whose length is known",
                kind_of(metadata.file_type())
            ),
        ));
    }
    Ok((file, metadata.len()))
}

/// A regular file's bytes: as many as it had when opened, and no more.
pub fn read_regular(path: &Path) -> std::io::Result<Vec<u8>> {
    let (file, length) = open_regular(path)?;
    let mut bytes = Vec::with_capacity(usize::try_from(length).unwrap_or(0));
    file.take(length).read_to_end(&mut bytes)?;
    Ok(bytes)
}

/// A regular file's text (UTF-8), read as [`read_regular`] reads bytes.
pub fn read_regular_text(path: &Path) -> std::io::Result<String> {
    String::from_utf8(read_regular(path)?).map_err(|_| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            "the file is not UTF-8 text",
        )
    })
}

/// The lines of `input` (without their `\n` or `\r\n`), each at most
/// `max_line` bytes: a longer one is an error naming its number, found
/// without holding more than `max_line + 1` bytes of it.
pub fn bounded_lines<R: BufRead>(
    mut input: R,
    max_line: usize,
) -> impl Iterator<Item = std::io::Result<String>> {
    let mut number = 0usize;
    let mut failed = false;
    std::iter::from_fn(move || {
        if failed {
            return None;
        }
        number += 1;
        let mut line = Vec::new();
        let read = (&mut input)
            .take(max_line as u64 + 2)
            .read_until(b'\n', &mut line);
        let outcome = match read {
            Ok(0) => return None,
            Ok(_) => {
                if line.last() == Some(&b'\n') {
                    line.pop();
                    if line.last() == Some(&b'\r') {
                        line.pop();
                    }
                }
                if line.len() > max_line {
                    Err(std::io::Error::new(
                        std::io::ErrorKind::InvalidData,
                        format!("line {number} is longer than {max_line} bytes"),
                    ))
                } else {
                    String::from_utf8(line).map_err(|_| {
                        std::io::Error::new(
                            std::io::ErrorKind::InvalidData,
                            format!("line {number} is not UTF-8 text"),
                        )
                    })
                }
            }
            Err(e) => Err(e),
        };
        failed = outcome.is_err();
        Some(outcome)
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fifos_devices_and_directories_are_refused_by_what_they_are() {
        let dir = std::env::temp_dir().join(format!("sgrid-input-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let fifo = dir.join("fifo");
        let name = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(name.as_ptr(), 0o600) }, 0);
        // Without O_NONBLOCK this open would wait for a writer forever.
        let error = open_regular(&fifo).unwrap_err().to_string();
        assert!(error.contains("a FIFO"), "{error}");
        let error = read_regular(Path::new("/dev/zero"))
            .unwrap_err()
            .to_string();
        assert!(error.contains("a character device"), "{error}");
        let error = read_regular(&dir).unwrap_err().to_string();
        assert!(error.contains("a directory"), "{error}");
        let file = dir.join("file");
        std::fs::write(&file, b"abc").unwrap();
        assert_eq!(read_regular(&file).unwrap(), b"abc");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn a_line_past_the_bound_is_an_error_and_ends_the_lines() {
        let text = b"1,2,3\r\n4,5,6\n7777777\n8";
        let lines: Vec<_> = bounded_lines(&text[..], 5).collect();
        assert_eq!(lines[0].as_ref().unwrap(), "1,2,3");
        assert_eq!(lines[1].as_ref().unwrap(), "4,5,6");
        let error = lines[2].as_ref().unwrap_err().to_string();
        assert!(error.contains("line 3 is longer than 5 bytes"), "{error}");
        assert_eq!(lines.len(), 3);
        // An endless line (zeros, no newline) is refused within the bound.
        let zeros = std::io::BufReader::new(std::io::repeat(0));
        let first = bounded_lines(zeros, 4096).next().unwrap();
        assert!(first.unwrap_err().to_string().contains("longer than 4096"));
        let lines: Vec<_> = bounded_lines(&b"a\n\nb"[..], 5)
            .map(Result::unwrap)
            .collect();
        assert_eq!(lines, ["a", "", "b"]);
    }
}
