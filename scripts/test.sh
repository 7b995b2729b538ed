#!/usr/bin/env bash
# The whole test suite: unit and property tests of every crate, and the
# end-to-end tests that run the real MPI job, real sockets and the real
# viewer window under Xvfb.
#
#   bash scripts/test.sh
set -euo pipefail
source "$(dirname "$0")/common.sh"

# shellcheck disable=SC2086
ensure_packages $MPI_PACKAGES $GUI_PACKAGES $TEST_PACKAGES
mpi_environment
cd "$SPARSECAST_ROOT"
cargo fmt --all -- --check
cargo clippy --release --workspace --all-targets --locked -- -D warnings
# The end-to-end tests run the binaries: build them first, same profile.
build_release
# The tests that need root (sshd, network namespaces, Slurm daemons) are
# #[ignore]d, so that a run without them reports them as ignored, never as
# passed; as root they run too, unless SPARSECAST_SKIP_ROOT_TESTS is set.
if [ "$(id -u)" -eq 0 ] && [ -z "${SPARSECAST_SKIP_ROOT_TESTS+set}" ]; then
    cargo test --release --workspace --locked -- --include-ignored
else
    if [ "$(id -u)" -ne 0 ]; then
        why="not running as root"
    else
        why="SPARSECAST_SKIP_ROOT_TESTS is set"
    fi
    echo "sparsecast: the root-only tests (sshd, network namespaces, Slurm) are left out: $why; cargo reports them as ignored"
    cargo test --release --workspace --locked
fi
