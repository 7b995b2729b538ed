//! Reading the small files the programs take by name (scene files, JSON
//! views and renderings, token files) so that no path can block a reader
//! or make it read without end: only a regular file is read (a FIFO is
//! opened without blocking and then refused, as are devices such as
//! `/dev/zero` and directories), and at most a stated number of bytes.

use std::io::Read;
use std::path::Path;

/// The largest scene file the renderer, the relay and the viewer read.
pub const MAX_SCENE_FILE_BYTES: u64 = 1 << 20;

/// The bytes of the regular file at `path`, refused if there are more than
/// `limit` of them. Errors say which rule the path broke.
pub fn read(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    use std::os::unix::fs::OpenOptionsExt;
    let refuse = |what: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, what);
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NONBLOCK | libc::O_NOCTTY)
        .open(path)?;
    // fstat of the open file: no race with a rename after the open.
    if !file.metadata()?.is_file() {
        return Err(refuse(
            "not a regular file (only regular files are read)".into(),
        ));
    }
    let mut bytes = Vec::new();
    // One byte more than allowed tells a file at the limit from a larger one.
    file.take(limit + 1).read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(refuse(format!("larger than {limit} bytes")));
    }
    Ok(bytes)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_regular_files_within_the_limit_are_read() {
        let folder = std::env::temp_dir().join(format!("small-file-{}", std::process::id()));
        std::fs::create_dir_all(&folder).unwrap();
        let path = folder.join("scene.toml");
        std::fs::write(&path, b"12345").unwrap();
        assert_eq!(read(&path, 5).unwrap(), b"12345");
        let error = read(&path, 4).unwrap_err().to_string();
        assert!(error.contains("larger than 4 bytes"), "{error}");
        let fifo = folder.join("fifo");
        let name = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
        assert_eq!(unsafe { libc::mkfifo(name.as_ptr(), 0o600) }, 0);
        for path in [fifo.as_path(), Path::new("/dev/zero"), folder.as_path()] {
            let error = read(path, 1 << 20).unwrap_err().to_string();
            assert!(
                error.contains("not a regular file"),
                "{}: {error}",
                path.display()
            );
        }
        std::fs::remove_dir_all(&folder).unwrap();
    }
}
