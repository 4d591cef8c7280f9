# hyar: the commands a user runs.
.PHONY: test bench build fmt

build:
	cargo build --release

# Formatting, lints and the whole test suite in release mode (what CI runs).
test:
	cargo fmt --all -- --check
	cargo clippy --release --all-targets -- -D warnings
	cargo test --release

# Criterion benchmarks (decode and update throughput); figures go to docs/performance.md.
bench:
	cargo bench --bench decode --bench update --bench envs

fmt:
	cargo fmt --all
