//! Files as an attacker (or an unlucky user) hands them to `sgrid`, the
//! conversion `viewer --open` and `sparsecast-remote --data` run: bombs,
//! endless inputs, data outside the header's folder, forged and planted
//! cache entries, outputs that exist. Each is refused by name with bounded
//! memory, or served exactly, never as some other data.

use sparsecast_tests::{bin, blobs_grid, sgrid, Scratch};
use std::io::Write;
use std::os::unix::fs::{MetadataExt, PermissionsExt};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// What a bounded `sgrid` run did: its exit code, stderr and stdout, and
/// the peak resident memory of it and its children (wait4's rusage).
struct Run {
    code: Option<i32>,
    stdout: String,
    stderr: String,
    peak_kib: i64,
}

fn run_sgrid(args: &[&str], stdin: Stdio) -> Run {
    // Reaped by wait4 below (for its rusage), not by Child::wait.
    #[allow(clippy::zombie_processes)]
    let child = Command::new("timeout")
        .args(["-k", "5", "60"])
        .arg(bin("sgrid"))
        .args(args)
        .stdin(stdin)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("running sgrid");
    let pid = child.id() as libc::pid_t;
    let (mut out, mut err) = (child.stdout.unwrap(), child.stderr.unwrap());
    let reader = std::thread::spawn(move || {
        let mut text = String::new();
        std::io::Read::read_to_string(&mut err, &mut text).unwrap();
        text
    });
    let mut stdout = String::new();
    std::io::Read::read_to_string(&mut out, &mut stdout).unwrap();
    let stderr = reader.join().unwrap();
    let mut status = 0;
    // SAFETY: an all-zero rusage is valid; wait4 fills it for our child.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    assert_eq!(unsafe { libc::wait4(pid, &mut status, 0, &mut usage) }, pid);
    Run {
        code: libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status)),
        stdout,
        stderr,
        peak_kib: usage.ru_maxrss,
    }
}

fn refused(args: &[&str]) -> Run {
    let run = run_sgrid(args, Stdio::null());
    assert_eq!(run.code, Some(1), "{}", run.stderr);
    run
}

/// `size` zero bytes, gzip-compressed without ever holding them.
/// A run that must fail, saying `words` on stderr.
fn refused_saying(args: &[&str], words: &str) -> Run {
    let run = refused(args);
    assert!(run.stderr.contains(words), "{}", run.stderr);
    run
}

/// The refused-file bound of issue 31: under 64 MiB at its peak.
fn assert_little_memory(run: &Run) {
    assert!(run.peak_kib < 64 << 10, "peak {} KiB", run.peak_kib);
}

fn gzip_zeros(size: usize) -> Vec<u8> {
    let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    let block = vec![0u8; 1 << 20];
    for _ in 0..size / block.len() {
        encoder.write_all(&block).unwrap();
    }
    encoder.finish().unwrap()
}

fn nrrd_header(sizes: &str, kind: &str, encoding: &str, extra: &str) -> String {
    format!("NRRD0004\ntype: {kind}\ndimension: 3\nsizes: {sizes}\nencoding: {encoding}\n{extra}\n")
}

/// A smooth 16³ u8 volume (a ball), x fastest.
fn ball() -> Vec<u8> {
    (0..16 * 16 * 16)
        .map(|v: usize| {
            let [i, j, k] = [v % 16, v / 16 % 16, v / 256].map(|c| c as f64 - 7.5);
            (250.0 * (-(i * i + j * j + k * k) / 30.0).exp()) as u8
        })
        .collect()
}

/// [`ball`] as an attached raw NRRD, `ball.nrrd` in `scratch`.
fn ball_nrrd(scratch: &Scratch) -> PathBuf {
    let path = scratch.path("ball.nrrd");
    let header = nrrd_header("16 16 16", "uchar", "raw", "");
    std::fs::write(&path, [header.as_bytes(), &ball()].concat()).unwrap();
    path
}

fn path_str(path: &Path) -> &str {
    path.to_str().unwrap()
}

/// The grid file `sgrid prepare` prints (its last line), and its stderr.
fn prepare(args: &[&str]) -> (PathBuf, String) {
    let run = run_sgrid(&[&["prepare"], args].concat(), Stdio::null());
    assert_eq!(run.code, Some(0), "{}", run.stderr);
    let grid = run.stdout.lines().last().unwrap().trim();
    (PathBuf::from(grid), run.stderr)
}

fn converted(stderr: &str) -> bool {
    stderr.contains("sgrid prepare: sgrid build") || stderr.contains("sgrid prepare: sgrid import")
}

#[test]
fn a_gzip_bomb_is_refused_by_name_in_little_memory() {
    let scratch = Scratch::new();
    // 2 GiB of zeros in 2 MB, under a header that declares all of them
    // (2^31 u8 voxels): once 16 GiB of f64, now refused by the voxel bound.
    let zeros = gzip_zeros(1 << 31);
    assert!(zeros.len() < 3 << 20, "{}", zeros.len());
    let declared = scratch.path("declared.nrrd");
    let header = nrrd_header("2048 1024 1024", "uchar", "gzip", "");
    std::fs::write(&declared, [header.as_bytes(), &zeros].concat()).unwrap();
    let run = refused_saying(
        &[
            "prepare",
            "--cache",
            path_str(&scratch.path("c")),
            path_str(&declared),
        ],
        "2147483648 voxels, more than the at most 268435456 accepted (--max-voxels raises it",
    );
    assert_little_memory(&run);
    // The same stream under an honest-looking small header: refused at
    // the first byte past the 64³ voxels it declares.
    let small = scratch.path("small.nrrd");
    let header = nrrd_header("64 64 64", "uchar", "gzip", "");
    std::fs::write(&small, [header.as_bytes(), &zeros].concat()).unwrap();
    let never = scratch.path("never.sgrid");
    for command in [
        vec![
            "prepare",
            "--cache",
            path_str(&scratch.path("c")),
            path_str(&small),
        ],
        vec![
            "build",
            "--volume",
            path_str(&small),
            "--level",
            "3",
            "-o",
            path_str(&never),
        ],
    ] {
        let run = refused_saying(
            &command,
            "inflates to more than the 262144 bytes that [64, 64, 64] voxels of u8 take",
        );
        assert_little_memory(&run);
    }
    assert!(!never.exists());
}

#[test]
fn fifos_devices_and_endless_lines_are_refused_by_name() {
    let scratch = Scratch::new();
    let fifo = scratch.path("data.nrrd");
    let name = std::ffi::CString::new(path_str(&fifo)).unwrap();
    assert_eq!(unsafe { libc::mkfifo(name.as_ptr(), 0o600) }, 0);
    let cache = scratch.path("c");
    let started = std::time::Instant::now();
    // A FIFO no one writes once hung the open forever.
    refused_saying(
        &["prepare", "--cache", path_str(&cache), path_str(&fifo)],
        "a FIFO (named pipe): only regular files are read",
    );
    refused_saying(&["info", path_str(&fifo)], "a FIFO");
    let run = refused_saying(
        &["prepare", "--cache", path_str(&cache), "/dev/zero"],
        "/dev/zero: a character device",
    );
    assert_little_memory(&run);
    let grid = blobs_grid(&scratch, "g.sgrid", 3);
    refused_saying(
        &["eval", path_str(&grid), "--points", "/dev/zero"],
        "a character device",
    );
    // On standard input an endless line (zeros, no newline) is refused
    // within its bound, not read to the end of memory.
    let zero = std::fs::File::open("/dev/zero").unwrap();
    let run = run_sgrid(&["eval", path_str(&grid), "--points", "-"], zero.into());
    assert_eq!(run.code, Some(1));
    assert!(
        run.stderr.contains("line 1 is longer than 4096 bytes"),
        "{}",
        run.stderr
    );
    assert_little_memory(&run);
    assert!(started.elapsed() < std::time::Duration::from_secs(30));
}

#[test]
fn a_detached_data_file_is_read_only_beside_its_header() {
    let scratch = Scratch::new();
    let inside = scratch.path("inside");
    let outside = scratch.path("outside");
    std::fs::create_dir_all(inside.join("sub")).unwrap();
    std::fs::create_dir_all(&outside).unwrap();
    std::fs::write(outside.join("ball.raw"), ball()).unwrap();
    std::fs::write(inside.join("sub/ball.raw"), ball()).unwrap();
    std::os::unix::fs::symlink(outside.join("ball.raw"), inside.join("link.raw")).unwrap();
    let cache = scratch.path("c");
    let header = |name: &str, data: &str| {
        let path = inside.join(name);
        let text = nrrd_header("16 16 16", "uchar", "raw", &format!("data file: {data}\n"));
        std::fs::write(&path, text).unwrap();
        path
    };
    for (name, data) in [
        ("up.nhdr", "../outside/ball.raw".to_string()),
        (
            "absolute.nhdr",
            path_str(&outside.join("ball.raw")).to_string(),
        ),
        ("link.nhdr", "link.raw".to_string()),
        ("system.nhdr", "/etc/passwd".to_string()),
    ] {
        let path = header(name, &data);
        refused_saying(
            &["prepare", "--cache", path_str(&cache), path_str(&path)],
            "outside the header's folder: a detached data file must lie beside its header",
        );
    }
    // Below the header's folder, or under a folder the user names, it reads.
    prepare(&[
        "--cache",
        path_str(&cache),
        path_str(&header("sub.nhdr", "sub/ball.raw")),
    ]);
    let up = inside.join("up.nhdr");
    prepare(&[
        "--cache",
        path_str(&cache),
        "--data-under",
        path_str(&outside),
        path_str(&up),
    ]);
}

/// `data` with 4 bytes at `at` changed so that its CRC-32 is `target`
/// (CRC-32 is linear: the register before the patch and the one the rest
/// needs after it fix the patch).
fn forge_crc32(data: &[u8], at: usize, target: u32) -> Vec<u8> {
    let table: Vec<u32> = (0..256u32)
        .map(|n| {
            (0..8).fold(n, |c, _| {
                if c & 1 == 1 {
                    (c >> 1) ^ 0xEDB8_8320
                } else {
                    c >> 1
                }
            })
        })
        .collect();
    let index_of_top = |register: u32| {
        (0..256)
            .find(|&x| table[x] >> 24 == register >> 24)
            .unwrap() as u32
    };
    let before = data[..at].iter().fold(0xFFFF_FFFFu32, |r, &b| {
        (r >> 8) ^ table[((r ^ b as u32) & 0xFF) as usize]
    });
    let mut after = target ^ 0xFFFF_FFFF;
    for &b in data[at + 4..].iter().rev() {
        let x = index_of_top(after);
        after = ((after ^ table[x as usize]) << 8) | (x ^ b as u32);
    }
    for _ in 0..4 {
        let x = index_of_top(after);
        after = ((after ^ table[x as usize]) << 8) | x;
    }
    let mut forged = data.to_vec();
    forged[at..at + 4].copy_from_slice(&(after ^ before).to_le_bytes());
    forged
}

fn crc32(data: &[u8]) -> u32 {
    let mut hasher = flate2::Crc::new();
    hasher.update(data);
    hasher.sum()
}

#[test]
fn the_cache_serves_only_the_grid_of_the_same_bytes_and_settings() {
    let scratch = Scratch::new();
    let cache = scratch.path("c");
    let cache_arg = path_str(&cache);
    // A detached NRRD: editing the data (not the header) converts again.
    std::fs::write(scratch.path("ball.raw"), ball()).unwrap();
    let header = scratch.path("ball.nhdr");
    std::fs::write(
        &header,
        nrrd_header("16 16 16", "uchar", "raw", "data file: ball.raw\n"),
    )
    .unwrap();
    let (first, stderr) = prepare(&["--cache", cache_arg, path_str(&header)]);
    assert!(converted(&stderr), "{stderr}");
    let (again, stderr) = prepare(&["--cache", cache_arg, path_str(&header)]);
    assert!(!converted(&stderr), "a hit converts nothing: {stderr}");
    assert_eq!(first, again);
    let mut edited = ball();
    edited[100] ^= 0x55;
    std::fs::write(scratch.path("ball.raw"), &edited).unwrap();
    let (changed, stderr) = prepare(&["--cache", cache_arg, path_str(&header)]);
    assert!(converted(&stderr), "{stderr}");
    assert_ne!(changed, first);
    // A forged file of the same name stem, length and CRC-32 is other data.
    let attached = |name: &str, voxels: &[u8]| {
        let path = scratch.path(name);
        let text = nrrd_header("16 16 16", "uchar", "raw", "");
        std::fs::write(&path, [text.as_bytes(), voxels].concat()).unwrap();
        path
    };
    let honest = attached("data.nrrd", &ball());
    let (honest_grid, _) = prepare(&["--cache", cache_arg, path_str(&honest)]);
    let honest_bytes = std::fs::read(&honest).unwrap();
    let mut other = ball();
    other.iter_mut().take(2000).for_each(|v| *v = 255 - *v);
    let head = honest_bytes.len() - other.len();
    let forged_bytes = forge_crc32(
        &[&honest_bytes[..head], &other].concat(),
        head + 3000,
        crc32(&honest_bytes),
    );
    assert_eq!(
        (forged_bytes.len(), crc32(&forged_bytes)),
        (honest_bytes.len(), crc32(&honest_bytes))
    );
    let forged_dir = scratch.path("forged");
    std::fs::create_dir_all(&forged_dir).unwrap();
    std::fs::write(forged_dir.join("data.nrrd"), &forged_bytes).unwrap();
    let (forged_grid, stderr) = prepare(&[
        "--cache",
        cache_arg,
        path_str(&forged_dir.join("data.nrrd")),
    ]);
    assert!(converted(&stderr), "{stderr}");
    assert_ne!(
        std::fs::read(&forged_grid).unwrap(),
        std::fs::read(&honest_grid).unwrap()
    );
    // A setting that names an existing file still counts: --tolerance 20
    // beside a file named 20 is not the default tolerance.
    std::fs::write(scratch.path("20"), "").unwrap();
    let in_scratch = |args: &[&str]| {
        let mut command = Command::new(bin("sgrid"));
        command
            .current_dir(scratch.path(""))
            .arg("prepare")
            .args(args);
        let output = command.output().unwrap();
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        String::from_utf8_lossy(&output.stdout)
            .lines()
            .last()
            .unwrap()
            .to_string()
    };
    let default = in_scratch(&["--cache", cache_arg, "data.nrrd"]);
    let twenty = in_scratch(&["--cache", cache_arg, "--tolerance", "20", "data.nrrd"]);
    assert_ne!(default, twenty);
    // Entries are private: the folder 0700, every file in it 0600.
    assert_eq!(std::fs::metadata(&cache).unwrap().mode() & 0o777, 0o700);
    for entry in std::fs::read_dir(&cache).unwrap() {
        let entry = entry.unwrap();
        assert_eq!(
            entry.metadata().unwrap().mode() & 0o777,
            0o600,
            "{:?}",
            entry.path()
        );
    }
}

#[test]
fn a_tampered_or_planted_cache_entry_is_converted_again_never_served() {
    let scratch = Scratch::new();
    let cache = scratch.path("c");
    let cache_arg = path_str(&cache);
    let data = ball_nrrd(&scratch);
    let (grid, _) = prepare(&["--cache", cache_arg, path_str(&data)]);
    let good = std::fs::read(&grid).unwrap();
    let other = blobs_grid(&scratch, "other.sgrid", 3);
    // Another grid written over the entry: its record no longer matches.
    std::fs::copy(&other, &grid).unwrap();
    let (served, stderr) = prepare(&["--cache", cache_arg, path_str(&data)]);
    assert!(converted(&stderr), "{stderr}");
    assert_eq!(std::fs::read(&served).unwrap(), good);
    // A link planted in place of the entry is not followed.
    std::fs::remove_file(&grid).unwrap();
    std::os::unix::fs::symlink(&other, &grid).unwrap();
    let (served, stderr) = prepare(&["--cache", cache_arg, path_str(&data)]);
    assert!(converted(&stderr), "{stderr}");
    assert!(!std::fs::symlink_metadata(&served)
        .unwrap()
        .file_type()
        .is_symlink());
    assert_eq!(std::fs::read(&served).unwrap(), good);
    assert_eq!(
        std::fs::read(&other).unwrap().len(),
        std::fs::metadata(&other).unwrap().len() as usize
    );
    // Nothing of a conversion is left behind but the entry and its lock.
    let leftovers: Vec<String> = std::fs::read_dir(&cache)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|name| name.contains("partial"))
        .collect();
    assert!(leftovers.is_empty(), "{leftovers:?}");
}

#[test]
fn concurrent_prepares_of_one_file_convert_it_once() {
    let scratch = Scratch::new();
    let cache = scratch.path("c");
    let data = ball_nrrd(&scratch);
    let runs: Vec<_> = (0..3)
        .map(|_| {
            let (cache, data) = (cache.clone(), data.clone());
            std::thread::spawn(move || prepare(&["--cache", path_str(&cache), path_str(&data)]))
        })
        .collect();
    let results: Vec<(PathBuf, String)> = runs.into_iter().map(|r| r.join().unwrap()).collect();
    let conversions = results
        .iter()
        .filter(|(_, stderr)| converted(stderr))
        .count();
    assert_eq!(conversions, 1, "{results:?}");
    assert!(results.iter().all(|(grid, _)| grid == &results[0].0));
}

/// As root: a cache folder someone else owns (so could fill) is refused;
/// the other user, running sgrid, gets a private folder of their own.
#[test]
#[ignore = "needs root (a second user): scripts/test.sh runs it as root"]
fn a_cache_folder_of_another_user_is_refused() {
    let scratch = Scratch::new();
    let shared = scratch.path("shared");
    std::fs::create_dir_all(shared.join("sparsecast")).unwrap();
    std::fs::set_permissions(scratch.path(""), std::fs::Permissions::from_mode(0o755)).unwrap();
    std::fs::set_permissions(&shared, std::fs::Permissions::from_mode(0o777)).unwrap();
    let status = Command::new("chown")
        .args(["nobody", path_str(&shared.join("sparsecast"))])
        .status()
        .unwrap();
    assert!(status.success());
    let data = ball_nrrd(&scratch);
    std::fs::set_permissions(&data, std::fs::Permissions::from_mode(0o644)).unwrap();
    let output = Command::new(bin("sgrid"))
        .env("XDG_CACHE_HOME", &shared)
        .args(["prepare", path_str(&data)])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert!(!output.status.success());
    assert!(stderr.contains("belongs to user"), "{stderr}");
    assert!(stderr.contains("not to you"), "{stderr}");
    // The other user's own run: a fresh private folder, its own files.
    std::fs::remove_dir(shared.join("sparsecast")).unwrap();
    let sgrid_copy = scratch.path("sgrid");
    std::fs::copy(bin("sgrid"), &sgrid_copy).unwrap();
    let output = Command::new("setpriv")
        .args(["--reuid=nobody", "--regid=nogroup", "--clear-groups", "--"])
        .arg(&sgrid_copy)
        .env("XDG_CACHE_HOME", &shared)
        .args(["prepare", path_str(&data)])
        .output()
        .unwrap();
    assert!(
        output.status.success(),
        "{}",
        String::from_utf8_lossy(&output.stderr)
    );
    let folder = std::fs::metadata(shared.join("sparsecast")).unwrap();
    assert_eq!(folder.mode() & 0o777, 0o700);
    assert_ne!(folder.uid(), 0);
}

#[test]
fn no_output_is_replaced_without_force() {
    let scratch = Scratch::new();
    let output = scratch.path("mine.sgrid");
    std::fs::write(&output, "a file I wrote by hand").unwrap();
    let build = [
        "build",
        "--function",
        "blobs",
        "--level",
        "3",
        "-o",
        path_str(&output),
    ];
    refused_saying(
        &build,
        "mine.sgrid exists: give another -o, or --force to replace it",
    );
    assert_eq!(
        std::fs::read_to_string(&output).unwrap(),
        "a file I wrote by hand"
    );
    // A dangling link counts as there too (it would be written through).
    let link = scratch.path("link.sgrid");
    std::os::unix::fs::symlink(scratch.path("elsewhere"), &link).unwrap();
    refused(&[
        "build",
        "--function",
        "blobs",
        "--level",
        "3",
        "-o",
        path_str(&link),
    ]);
    assert!(!scratch.path("elsewhere").exists());
    // The harness's sgrid() adds --force: now it replaces the file.
    let grid = sgrid(&build);
    assert!(grid.contains("wrote"), "{grid}");
    let (a, b) = (scratch.path("a.grid"), scratch.path("b.alpha"));
    std::fs::write(&b, "coefficients").unwrap();
    let export = ["export-sgpp", path_str(&output), path_str(&a), path_str(&b)];
    refused_saying(&export, "b.alpha exists");
    assert!(!a.exists());
}

/// A bounded run of `program` that must fail within seconds, saying
/// `words`, in little memory.
fn refused_program(program: &str, args: &[&str], words: &str) {
    let started = std::time::Instant::now();
    let output = Command::new("timeout")
        .args(["-k", "5", "30"])
        .arg(bin(program))
        .args(args)
        .stdin(Stdio::null())
        .output()
        .expect("running the program");
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(
        output.status.code(),
        Some(1),
        "{program} {args:?}: {stderr}"
    );
    assert!(stderr.contains(words), "{program} {args:?}: {stderr}");
    assert!(started.elapsed() < std::time::Duration::from_secs(20));
}

/// Scene, view and token files are small regular files: a FIFO no one
/// writes, `/dev/zero` and a directory are refused by name at once (a FIFO
/// hung the open, `/dev/zero` read until memory ran out), and so is a
/// scene file of more than 1 MiB.
#[test]
fn scene_view_and_token_files_are_small_regular_files() {
    let scratch = Scratch::new();
    let fifo = scratch.path("scene.toml");
    let name = std::ffi::CString::new(path_str(&fifo)).unwrap();
    assert_eq!(unsafe { libc::mkfifo(name.as_ptr(), 0o600) }, 0);
    let large = scratch.path("large.toml");
    std::fs::write(&large, vec![b'#'; (1 << 20) + 1]).unwrap();
    let folder = scratch.path("");
    let out = scratch.path("out.png");
    for (scene, words) in [
        (path_str(&fifo), "not a regular file"),
        ("/dev/zero", "not a regular file"),
        (path_str(&folder), "not a regular file"),
        (path_str(&large), "larger than 1048576 bytes"),
    ] {
        refused_program("render-node", &["check", scene], words);
        refused_program(
            "render-node",
            &["render", "--scene", scene, "-o", path_str(&out)],
            words,
        );
    }
    // A nodal budget whose bytes would wrap (MiB << 20) is refused by its
    // range, not taken as some other budget.
    let output = Command::new("timeout")
        .args(["-k", "5", "30"])
        .arg(bin("render-node"))
        .args([
            "render",
            "--nodal-budget",
            "18446744073709551",
            "-o",
            path_str(&out),
        ])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("--nodal-budget") && stderr.contains("1048576"),
        "{stderr}"
    );
    for token in [path_str(&fifo), "/dev/zero"] {
        refused_program(
            "viewer",
            &[
                "--connect",
                "127.0.0.1:9",
                "--token-file",
                token,
                "--headless",
                "-o",
                path_str(&out),
            ],
            "not a regular file",
        );
    }
}

/// A NIfTI-1 header of `dims` u8 voxels, 1 mm, at the origin.
fn nifti_header(dims: [i16; 3]) -> Vec<u8> {
    let unit = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
    ];
    sparsecast_tests::nifti1(dims, 2, 8, unit, &[])
}

fn gzip(bytes: &[u8]) -> Vec<u8> {
    let mut encoder = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::best());
    encoder.write_all(bytes).unwrap();
    encoder.finish().unwrap()
}

/// The NRRD gzip bomb's NIfTI twin: a .nii.gz of 2 MB whose header (inside
/// the gzip stream) declares 2^31 voxels is refused by its count, and under
/// an honest small header the stream is refused at its first byte too
/// many, in little memory, by every command that reads volumes.
#[test]
fn a_nifti_gzip_bomb_is_refused_by_name_in_little_memory() {
    let scratch = Scratch::new();
    let zeros = gzip_zeros(1 << 31);
    let declared = scratch.path("declared.nii.gz");
    let header = gzip(&nifti_header([2048, 1024, 1024]));
    std::fs::write(&declared, [&header[..], &zeros].concat()).unwrap();
    let cache = scratch.path("c");
    let never = scratch.path("never.sgrid");
    fn build<'a>(volume: &'a Path, never: &'a Path) -> Vec<&'a str> {
        let args = ["build", "--volume", path_str(volume), "--level", "3", "-o"];
        [&args[..], &[path_str(never)]].concat()
    }
    fn prepare<'a>(volume: &'a Path, cache: &'a Path) -> Vec<&'a str> {
        vec!["prepare", "--cache", path_str(cache), path_str(volume)]
    }
    for command in [
        prepare(&declared, &cache),
        build(&declared, &never),
        vec!["info", path_str(&declared)],
    ] {
        let run = refused_saying(
            &command,
            "sizes 2048 1024 1024: 2147483648 voxels, more than the at most 268435456 accepted",
        );
        assert_little_memory(&run);
    }
    let small = scratch.path("small.nii.gz");
    let header = gzip(&nifti_header([64, 64, 64]));
    std::fs::write(&small, [&header[..], &zeros].concat()).unwrap();
    for command in [prepare(&small, &cache), build(&small, &never)] {
        let run = refused_saying(
            &command,
            "inflates to more than the 262144 bytes that [64, 64, 64] voxels of u8 take",
        );
        assert_little_memory(&run);
    }
    assert!(!never.exists());
}

/// Every file sgrid cannot read is refused naming what it is (issue 33),
/// not by its first bytes in hex: by `sgrid prepare` (what `viewer --open`
/// and `sparsecast-remote --data` run), `sgrid build --volume` and
/// `sgrid info`.
#[test]
fn unreadable_files_are_refused_naming_their_kind() {
    let scratch = Scratch::new();
    let kinds: [(&str, Vec<u8>, &str); 9] = [
        (
            "image.png",
            b"\x89PNG\r\n\x1a\n\0\0\0\rIHDR".to_vec(),
            "this is a PNG image",
        ),
        (
            "photo.jpg",
            b"\xff\xd8\xff\xe0\0\x10JFIF".to_vec(),
            "this is a JPEG image",
        ),
        (
            "wheel.whl",
            b"PK\x03\x04\x14\0\0\0".to_vec(),
            "this is a zip archive",
        ),
        (
            "notes.txt.gz",
            gzip(b"hello, world\n"),
            "gzip-compressed (it starts with 1f 8b), and not a NIfTI volume",
        ),
        (
            "scene.toml",
            b"# a scene\ndataset = \"x.nii.gz\"\n".to_vec(),
            "render-node render --scene FILE",
        ),
        (
            "data.h5",
            b"\x89HDF\r\n\x1a\n\0\0".to_vec(),
            "this is an HDF5 file",
        ),
        (
            "data.vtk",
            b"# vtk DataFile Version 3.0\nball\nBINARY\n".to_vec(),
            "this is a legacy VTK file",
        ),
        ("empty.nrrd", Vec::new(), "this file is empty"),
        (
            "pair.nii",
            {
                let mut header = nifti_header([2, 2, 2]);
                header[344..348].copy_from_slice(b"ni1\0");
                [&header[..], &[0u8; 8]].concat()
            },
            "a .hdr/.img pair (magic ni1)",
        ),
    ];
    let cache = scratch.path("c");
    for (name, bytes, words) in kinds {
        let path = scratch.path(name);
        std::fs::write(&path, &bytes).unwrap();
        let file = path_str(&path);
        let out = scratch.path("out.sgrid");
        let volume = [
            "build",
            "--volume",
            file,
            "--level",
            "2",
            "-o",
            path_str(&out),
        ];
        let commands: Vec<Vec<&str>> = match name {
            // An SG++ or grid reader names the pair; prepare takes it as a volume.
            "pair.nii" => vec![
                vec!["prepare", "--cache", path_str(&cache), file],
                volume.to_vec(),
            ],
            _ => vec![
                vec!["prepare", "--cache", path_str(&cache), file],
                volume.to_vec(),
                vec!["info", file],
            ],
        };
        for command in commands {
            let run = refused_saying(&command, words);
            assert!(!run.stderr.contains("starts with ["), "{}", run.stderr);
        }
    }
}
