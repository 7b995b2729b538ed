//! The dependency rules of ARCHITECTURE.md, checked on the resolved graph
//! (`cargo tree`, offline, from Cargo.lock): a workstation build of the
//! viewer must never need MPI, and the crates point one way.

use std::process::Command;

/// Every package `package` depends on (normal dependencies, transitively).
fn dependencies(package: &str) -> Vec<String> {
    let manifest = concat!(env!("CARGO_MANIFEST_DIR"), "/../Cargo.toml");
    let output = Command::new(env!("CARGO"))
        .args([
            "tree",
            "--offline",
            "--locked",
            "--manifest-path",
            manifest,
            "-e",
            "normal",
            "--prefix",
            "none",
            "-p",
            package,
        ])
        .output()
        .expect("running cargo tree");
    assert!(
        output.status.success(),
        "cargo tree failed: {}",
        String::from_utf8_lossy(&output.stderr)
    );
    String::from_utf8_lossy(&output.stdout)
        .lines()
        .skip(1)
        .filter_map(|line| line.split_whitespace().next().map(str::to_string))
        .collect()
}

fn assert_none_of(package: &str, forbidden: &[&str]) {
    let deps = dependencies(package);
    for name in forbidden {
        assert!(
            !deps.iter().any(|d| d == name),
            "{package} depends on {name}"
        );
    }
}

/// What a workstation build (viewer and protocol) must never pull in.
const CLUSTER_SIDE: &[&str] = &[
    "mpi",
    "mpi-sys",
    "cluster",
    "render-node",
    "relay",
    "sparse-grid",
];

#[test]
fn crates_depend_one_way_and_the_viewer_never_links_mpi() {
    assert_none_of("viewer", CLUSTER_SIDE);
    assert_none_of("protocol", CLUSTER_SIDE);
    assert_none_of("protocol", &["viewer"]);
    assert_none_of(
        "sparse-grid",
        &[
            "protocol",
            "cluster",
            "render-node",
            "relay",
            "viewer",
            "glam",
        ],
    );
    assert_none_of("render-node", &["relay", "viewer", "tokio"]);
    assert_none_of("relay", &["render-node", "viewer", "sparse-grid"]);
    assert_none_of(
        "cluster",
        &["render-node", "relay", "viewer", "sparse-grid", "tokio"],
    );
}
