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
cargo test --release --workspace --locked
