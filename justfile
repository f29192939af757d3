# spacemanip tasks: thin wrappers over cargo. `cargo install just --locked` to get just.

# List the recipes.
default:
    @just --list

# The test suite (what CI runs after fmt and clippy). Benchmarks are compiled by clippy and
# run by `just bench`, not here.
test:
    cargo test --workspace --lib --bins --tests --examples
    cargo test --workspace --doc
    cargo run --release -p spacemanip-control --example two_link_arm

# Run a scenario: `just sim configs/paper.toml [--set KEY=VALUE …]`.
sim scenario *args:
    cargo run --release -- sim {{scenario}} {{args}}

# Benchmarks (criterion): dynamics, closed-loop right-hand side, whole runs. Built for this
# machine's CPU, as a JIT would (`-C target-cpu=native`: wider vectors, the same bits — no
# floating-point contraction in Rust), in their own target directory; `just bench-portable`
# measures the default x86-64 build. `just bench -p spacemanip-sim --bench closed_loop -- rk4`
# runs one group.
bench *args:
    RUSTFLAGS="-C target-cpu=native" CARGO_TARGET_DIR="{{justfile_directory()}}/target/native" cargo bench {{ if args == "" { "--workspace" } else { args } }}

# The benchmarks with the default (portable) code generation.
bench-portable *args:
    cargo bench {{ if args == "" { "--workspace" } else { args } }}

# Where Pinocchio's C++ timing program lives (`just pinocchio_bench=DIR bench-pinocchio`).
pinocchio_bench := justfile_directory() + "/../shared/bench/pinocchio"

# Pinocchio 4.1 (C++) and ours side by side on the reference robots: ns per call of CRBA,
# nle, ABA, CRBA + nle + solve, FK + a frame Jacobian, and the ratios. Our default
# (portable) release build against build.sh's (-O3, no -march=native). Needs
# `pip install pin==4.1.0` and `apt-get install -y libeigen3-dev liburdfdom-headers-dev g++`.
bench-pinocchio *args:
    cargo build --release --bin spacemanip
    mkdir -p "{{justfile_directory()}}/target/pinocchio-bench"
    bash "{{pinocchio_bench}}/build.sh" "{{justfile_directory()}}/target/pinocchio-bench" >&2
    python3 "{{justfile_directory()}}/crates/model/benches/compare_pinocchio.py" "{{justfile_directory()}}/target/pinocchio-bench/bench_urdf" "${CARGO_TARGET_DIR:-{{justfile_directory()}}/target}/release/spacemanip" {{args}}

# Mutation testing (cargo-mutants, installed if absent): every mutant of the linalg, control, model,
# disturbance and closed-loop (sim) crates against its crate's tests, one job at a time, in
# its own target directory; results in mutants.out/ (caught.txt, missed.txt, …). Slow (hours
# on two cores): not run by CI. A part: `just mutants -p spacemanip-control`, or
# `just mutants -f crates/sim/src/monitor.rs`; `just mutants --list` counts the mutants.
# Survivors and their reasons: docs/testing.md.
mutants *args:
    command -v cargo-mutants >/dev/null 2>&1 || cargo install cargo-mutants --locked
    CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-{{justfile_directory()}}/target}/mutants" cargo mutants --jobs 1 {{ if args == "" { "-p spacemanip-linalg -p spacemanip-control -p spacemanip-model -p spacemanip-disturbance -p spacemanip-sim" } else { args } }}

# Formatting and lints, as CI checks them.
lint:
    cargo fmt --all --check
    cargo clippy --workspace --all-targets -- -D warnings
    RUSTDOCFLAGS="-D warnings" cargo doc --workspace --no-deps

# The Python package (crates/python): builds the CLI (the tests compare with it; `cargo test
# --workspace --no-run` reuses `just test`'s build, whose features it shares) and the
# extension (maturin), both in the dev profile, whose timeseries.csv of configs/paper.toml
# equals the release build's byte for byte; installs it with pip, runs its pytest
# suite. Needs `pip install maturin pytest numpy pin matplotlib pandas` and Debian's
# `parallel`. `pip install ./crates/python` alone builds the release extension.
test-python *args:
    cargo test --workspace --no-run
    PIP_BREAK_SYSTEM_PACKAGES=1 MATURIN_PEP517_ARGS="--profile dev" python3 -m pip install --no-build-isolation --no-deps ./crates/python
    cd crates/python && SPACEMANIP_BIN="${CARGO_TARGET_DIR:-{{justfile_directory()}}/target}/debug/spacemanip" python3 -m pytest {{ if args == "" { "tests" } else { args } }}


# The wheel as a user gets it (issue 23): built by maturin (users: `maturin build --release`;
# here the dev profile, reusing the suite's build), installed with pip into a fresh virtual
# environment (NumPy from PyPI), imported and run there with no Rust toolchain on PATH and
# nothing of the environment but HOME and PATH. CI runs it after `test-python`.
test-wheel:
    #!/usr/bin/env bash
    set -euo pipefail
    target="${CARGO_TARGET_DIR:-{{justfile_directory()}}/target}"
    rm -rf "$target/wheels" "$target/wheel-venv"
    MATURIN_PEP517_ARGS="--profile dev" python3 -m pip wheel --quiet --no-build-isolation --no-deps ./crates/python -w "$target/wheels"
    python3 -m venv "$target/wheel-venv"
    "$target/wheel-venv/bin/python" -m pip install --quiet "$target"/wheels/spacemanip-*.whl
    env -i HOME="$target/wheel-venv" PATH="$target/wheel-venv/bin:/usr/bin:/bin" "$target/wheel-venv/bin/python" crates/python/scripts/check_wheel.py configs/paper.toml
