//! The README's pictures are as new as the code that draws them. Each one
//! is listed in `docs/pictures.txt` with the script that drew it and a hash
//! of its code as it was then (`scripts/common.sh`: `sources_hash` of the
//! files `picture_sources` names for its kind, `render` or `window`). A
//! change of that code fails here until the script is run again, and
//! says which script.

use std::path::Path;
use std::process::Command;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/..");

/// What `sources_hash KIND` says of the work tree now.
fn sources_hash(kind: &str) -> String {
    let output = Command::new("bash")
        .arg("-c")
        .arg("source scripts/common.sh && sources_hash \"$0\"")
        .arg(kind)
        .current_dir(ROOT)
        .output()
        .expect("running bash");
    assert!(
        output.status.success(),
        "sources_hash {kind} (needs the git checkout): {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8(output.stdout).unwrap().trim().to_string()
}

/// `(picture, kind, script, hash)` of each line of `docs/pictures.txt`.
fn recorded() -> Vec<[String; 4]> {
    let text = std::fs::read_to_string(Path::new(ROOT).join("docs/pictures.txt"))
        .expect("docs/pictures.txt lists the README's pictures");
    text.lines()
        .filter(|line| !line.trim().is_empty())
        .map(|line| {
            let fields: Vec<String> = line.split(' ').map(String::from).collect();
            fields.try_into().unwrap_or_else(|_| {
                panic!("docs/pictures.txt: not 'FILE KIND SCRIPT HASH': {line}")
            })
        })
        .collect()
}

/// The pictures README.md shows: `](docs/....png)`.
fn shown_in_readme() -> Vec<String> {
    let readme = std::fs::read_to_string(Path::new(ROOT).join("README.md")).unwrap();
    readme
        .split("](")
        .skip(1)
        .filter_map(|rest| rest.split(')').next())
        .filter(|target| target.starts_with("docs/") && target.ends_with(".png"))
        .map(String::from)
        .collect()
}

#[test]
fn every_readme_picture_was_drawn_by_its_script_from_the_code_as_it_is() {
    let recorded = recorded();
    let shown = shown_in_readme();
    assert!(shown.len() >= 10, "README shows {} pictures?", shown.len());
    let mut stale = Vec::new();
    let mut hashes = std::collections::BTreeMap::new();
    for picture in &shown {
        let Some([_, kind, script, hash]) = recorded.iter().find(|r| r[0] == *picture) else {
            panic!("README shows {picture}, which docs/pictures.txt does not list: draw it with a committed script that calls record_picture");
        };
        assert!(
            Path::new(ROOT).join(picture).is_file(),
            "{picture} is missing"
        );
        assert!(
            Path::new(ROOT).join(script).is_file(),
            "{picture}: no script {script}"
        );
        let now = hashes
            .entry(kind.clone())
            .or_insert_with(|| sources_hash(kind));
        if hash != now {
            stale.push(format!("{picture} (bash {script})"));
        }
    }
    assert!(
        stale.is_empty(),
        "pictures older than the code that draws them; run their scripts again: {}",
        stale.join(", ")
    );
}

/// The hash moves with the code: a changed source file of a kind changes
/// its hash (checked on a copy of the hash's input, not the tree itself).
#[test]
fn the_sources_hash_changes_with_any_source_of_its_kind() {
    let output = Command::new("bash")
        .arg("-c")
        .arg(
            "source scripts/common.sh && picture_sources window && picture_sources nothing; echo \"status $?\"",
        )
        .current_dir(ROOT)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&output.stdout);
    assert!(stdout.contains("viewer/src"), "{stdout}");
    assert!(
        stdout.contains("status 2"),
        "an unknown kind is refused: {stdout}"
    );
    // The same files, one byte changed in one: another hash.
    let hash_of = |edit: &str| {
        let script = format!(
            "cd \"$(mktemp -d)\" && git init -q && mkdir -p viewer/src && echo a >viewer/src/x.rs \
             && echo b >viewer/src/y.rs && {edit} && git add -A && \
             SPARSECAST_ROOT=$PWD bash -c 'source {ROOT}/scripts/common.sh && SPARSECAST_ROOT=$0 sources_hash window' \"$PWD\""
        );
        let output = Command::new("bash").arg("-c").arg(script).output().unwrap();
        assert!(
            output.status.success(),
            "{}",
            String::from_utf8_lossy(&output.stderr)
        );
        String::from_utf8(output.stdout).unwrap().trim().to_string()
    };
    let (same, edited) = (hash_of("true"), hash_of("echo c >viewer/src/y.rs"));
    assert_eq!(same.len(), 16);
    assert_ne!(same, edited);
    assert_eq!(same, hash_of("true"));
}
