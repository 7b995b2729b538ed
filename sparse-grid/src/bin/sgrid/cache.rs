//! The conversion cache of `sgrid prepare`: a converted grid is kept under
//! a key that names everything its bytes depend on, so that an entry can
//! never stand for other data, other settings or another program.
//!
//! - The key is a BLAKE3 hash of the program (its executable's bytes), the
//!   conversion's settings, and every byte the conversion reads (header and
//!   detached data, grid and coefficients), each input with its length.
//!   The inputs are hashed again after the conversion: data that changed
//!   meanwhile is refused rather than cached under the old key.
//! - The folder is private (0700, ours: an existing one that is not is
//!   refused by name); entries are 0600. A conversion writes into a fresh
//!   private folder (mkdir fails on anything already there, links
//!   included) and is renamed into place, grid first, then its record.
//! - An entry is used only if its record (key, the grid's length and hash)
//!   and its grid are regular files of ours, opened without following
//!   links, and the grid hashes to what the record says.
//! - One conversion at a time per key: an exclusive `flock` on the key's
//!   lock file; whoever waited then finds the entry and does not convert.

use std::fs::File;
use std::io::{Read, Write};
use std::os::unix::fs::{DirBuilderExt, MetadataExt, OpenOptionsExt, PermissionsExt};
use std::path::{Path, PathBuf};

/// What a cache key is made of, in the order it is hashed.
pub struct Key {
    hasher: blake3::Hasher,
}

impl Key {
    /// Starts a key with the program's own bytes: another build of sgrid
    /// never reuses this build's conversions.
    pub fn new() -> Result<Key, String> {
        let mut hasher = blake3::Hasher::new();
        hasher.update(b"sparsecast sgrid prepare cache 2\0");
        let exe = std::env::current_exe().map_err(|e| format!("finding sgrid itself: {e}"))?;
        hash_file(&mut hasher, &exe)?;
        Ok(Key { hasher })
    }

    /// Adds one setting (hashed with its length, so no two lists of
    /// settings hash alike).
    pub fn setting(&mut self, text: &str) {
        self.hasher.update(&(text.len() as u64).to_le_bytes());
        self.hasher.update(text.as_bytes());
    }

    /// Adds every byte of the input `path`.
    pub fn input(&mut self, path: &Path) -> Result<(), String> {
        hash_file(&mut self.hasher, path)
    }

    pub fn finish(&self) -> String {
        self.hasher.finalize().to_hex().to_string()
    }
}

/// Hashes `path`'s length and bytes (a regular file, read once).
fn hash_file(hasher: &mut blake3::Hasher, path: &Path) -> Result<(), String> {
    let named = |e: std::io::Error| format!("{}: {e}", path.display());
    let (file, length) = sparse_grid::input::open_regular(path).map_err(named)?;
    hasher.update(&length.to_le_bytes());
    hasher.update_reader(file.take(length)).map_err(named)?;
    Ok(())
}

/// The cache folder, made private if it is new.
pub struct Cache {
    dir: PathBuf,
}

/// An entry's files.
struct Entry {
    grid: PathBuf,
    record: PathBuf,
}

impl Cache {
    /// The folder `dir`: created 0700 if missing; if it exists it must be a
    /// directory (not a link) of ours that no one else may enter (one of
    /// ours that others may is made private).
    pub fn open(dir: &Path) -> Result<Cache, String> {
        let named = |e: std::io::Error| format!("the cache folder {}: {e}", dir.display());
        if let Some(parent) = dir.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent).map_err(named)?;
        }
        match std::fs::DirBuilder::new().mode(0o700).create(dir) {
            Ok(()) => {}
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {}
            Err(e) => return Err(named(e)),
        }
        let metadata = std::fs::symlink_metadata(dir).map_err(named)?;
        if !metadata.is_dir() {
            return Err(format!(
                "the cache folder {} is not a directory (a link or a file): remove it, or give another with --cache",
                dir.display()
            ));
        }
        if metadata.uid() != effective_uid() {
            return Err(format!(
                "the cache folder {} belongs to user {}, not to you: anyone who owns it could change what it serves; give another with --cache",
                dir.display(),
                metadata.uid()
            ));
        }
        if metadata.mode() & 0o077 != 0 {
            std::fs::set_permissions(dir, std::fs::Permissions::from_mode(0o700)).map_err(named)?;
        }
        Ok(Cache {
            dir: dir.to_path_buf(),
        })
    }

    fn entry(&self, key: &str) -> Entry {
        Entry {
            grid: self.dir.join(format!("{key}.sgrid")),
            record: self.dir.join(format!("{key}.record")),
        }
    }

    /// The grid cached under `key`, converted by `convert` (called with a
    /// path to write, in a private folder) unless a valid entry exists;
    /// `rehash` computes the key again after converting, and must give the
    /// same.
    pub fn get_or_convert(
        &self,
        key: &Key,
        rehash: impl Fn() -> Result<String, String>,
        convert: impl FnOnce(&Path) -> Result<(), String>,
    ) -> Result<PathBuf, String> {
        let key_text = key.finish();
        let entry = self.entry(&key_text);
        let _lock = self.lock(&key_text)?;
        if entry.verify(&key_text).is_ok() {
            return Ok(entry.grid);
        }
        let scratch = self.scratch(&key_text)?;
        let made = (|| {
            let grid = scratch.join("grid.sgrid");
            convert(&grid)?;
            if rehash()? != key_text {
                return Err(
                    "the data changed while it was converted: nothing was cached; try again".into(),
                );
            }
            let (length, hash) = private_file_hash(&grid)?;
            let record = scratch.join("record");
            let mut file = std::fs::OpenOptions::new()
                .write(true)
                .create_new(true)
                .mode(0o600)
                .open(&record)
                .map_err(|e| format!("{}: {e}", record.display()))?;
            write!(file, "key {key_text}\nbytes {length}\nblake3 {hash}\n")
                .and_then(|()| file.sync_all())
                .map_err(|e| format!("{}: {e}", record.display()))?;
            // The grid first: a grid without its record is no entry.
            rename(&grid, &entry.grid)?;
            rename(&record, &entry.record)
        })();
        let _ = std::fs::remove_dir_all(&scratch);
        made?;
        entry.verify(&key_text)?;
        Ok(entry.grid)
    }

    /// Holds the key's lock until dropped (waiting for another conversion
    /// of the same key to end).
    fn lock(&self, key: &str) -> Result<File, String> {
        let path = self.dir.join(format!("{key}.lock"));
        let named = |e: std::io::Error| format!("{}: {e}", path.display());
        let file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .mode(0o600)
            .custom_flags(libc::O_NOFOLLOW)
            .open(&path)
            .map_err(named)?;
        use std::os::fd::AsRawFd;
        loop {
            // SAFETY: flock on a descriptor this function owns.
            if unsafe { libc::flock(file.as_raw_fd(), libc::LOCK_EX) } == 0 {
                return Ok(file);
            }
            let error = std::io::Error::last_os_error();
            if error.kind() != std::io::ErrorKind::Interrupted {
                return Err(named(error));
            }
        }
    }

    /// A new private folder for one conversion (mkdir refuses any name
    /// that exists, a planted link included).
    fn scratch(&self, key: &str) -> Result<PathBuf, String> {
        use std::hash::{BuildHasher, Hasher};
        for _ in 0..16 {
            let random = std::collections::hash_map::RandomState::new()
                .build_hasher()
                .finish();
            let dir = self.dir.join(format!(
                "{key}.partial-{}-{random:016x}",
                std::process::id()
            ));
            match std::fs::DirBuilder::new().mode(0o700).create(&dir) {
                Ok(()) => return Ok(dir),
                Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
                Err(e) => return Err(format!("{}: {e}", dir.display())),
            }
        }
        Err(format!("{}: no fresh scratch folder", self.dir.display()))
    }
}

impl Entry {
    /// Whether the entry is complete, ours, private and what its record
    /// says; why not, otherwise.
    fn verify(&self, key: &str) -> Result<(), String> {
        let mut text = String::new();
        open_private(&self.record)?
            .take(4096)
            .read_to_string(&mut text)
            .map_err(|e| format!("{}: {e}", self.record.display()))?;
        let field = |name: &str| {
            text.lines()
                .find_map(|line| line.strip_prefix(name)?.strip_prefix(' '))
                .ok_or_else(|| format!("{}: no {name}", self.record.display()))
        };
        if field("key")? != key {
            return Err(format!("{}: another key", self.record.display()));
        }
        let (length, hash) = private_file_hash(&self.grid)?;
        if field("bytes")? != length.to_string() || field("blake3")? != hash {
            return Err(format!(
                "{}: not the grid its record names",
                self.grid.display()
            ));
        }
        Ok(())
    }
}

fn effective_uid() -> u32 {
    // SAFETY: geteuid has no preconditions.
    unsafe { libc::geteuid() }
}

/// `path` opened without following a link, if it is a regular file of
/// ours that no one else may read or write (made so if it is ours).
fn open_private(path: &Path) -> Result<File, String> {
    let named = |e: std::io::Error| format!("{}: {e}", path.display());
    let file = std::fs::OpenOptions::new()
        .read(true)
        .custom_flags(libc::O_NOFOLLOW | libc::O_NONBLOCK)
        .open(path)
        .map_err(named)?;
    let metadata = file.metadata().map_err(named)?;
    if !metadata.is_file() || metadata.uid() != effective_uid() {
        return Err(format!("{}: not a regular file of yours", path.display()));
    }
    if metadata.mode() & 0o077 != 0 {
        file.set_permissions(std::fs::Permissions::from_mode(0o600))
            .map_err(named)?;
    }
    Ok(file)
}

/// The length and BLAKE3 hash of the private file `path`.
fn private_file_hash(path: &Path) -> Result<(u64, String), String> {
    let file = open_private(path)?;
    let mut hasher = blake3::Hasher::new();
    let length = std::io::copy(&mut file.take(u64::MAX), &mut hasher)
        .map_err(|e| format!("{}: {e}", path.display()))?;
    Ok((length, hasher.finalize().to_hex().to_string()))
}

fn rename(from: &Path, to: &Path) -> Result<(), String> {
    std::fs::rename(from, to).map_err(|e| format!("{}: {e}", to.display()))
}
