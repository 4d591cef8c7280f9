# hyar: the commands a user runs.
.PHONY: test python-test venv cluster bench build fmt reproduce reproduce-status reproduce-quick ablations ablations-status mutants mutants-summary mutants-record

JOBS ?= $(shell nproc)

build:
	cargo build --release

# The Python the tests call (.venv with scripts/requirements.txt: tensorboard).
venv:
	scripts/python-env.sh

# A one-node Slurm cluster on this machine (as root: installs slurm-wlm and munge, starts munged,
# slurmctld and slurmd) for tests/slurm.rs; CI starts it before `make test`.
cluster:
	scripts/slurm-cluster.sh

# Formatting, lints, docs without warnings and the whole test suite in release mode, then the
# Python package's (what CI runs).
test: venv
	cargo fmt --all -- --check
	cargo clippy --release --workspace --all-targets -- -D warnings
	RUSTDOCFLAGS="-D warnings" cargo doc --no-deps
	cargo test --release
	$(MAKE) python-test

# The Python package (python/) built from source into .venv by pip (with maturin), then its
# pytest suite; the trajectory tests step the Rust envs through target/release/hyar.
python-test: venv
	cargo build --release --bin hyar
	PATH="$(CURDIR)/.venv/bin:$$PATH" .venv/bin/python -m pip install --quiet --disable-pip-version-check --no-build-isolation ./python
	HYAR_BIN=target/release/hyar .venv/bin/python -m pytest -q python/tests

# Criterion benchmarks (decode and update throughput); figures go to docs/performance.md.
bench:
	cargo bench --bench decode --bench update --bench gemm --bench envs --bench adam --bench tanh --bench logs -- --noplot

fmt:
	cargo fmt --all

# The paper's Table 2 (all nine algorithms and MP-DQN, 8 envs x 5 seeds): runs/ and results/.
# Resumable: rerun after an interruption. ALGOS= and ENVS= (comma-separated) select a subset
# (the table covers every finished run under runs/, so subsets add up),
# PROFILE=paper uses the paper's hyperparameter table, PROFILE=release the baselines' release
# bugs. MP-DQN is left out on Hard Move n >= 6 unless ALGOS and ENVS both name it.
reproduce: build
	./target/release/hyar reproduce --jobs $(JOBS) $(if $(ALGOS),--algos $(ALGOS)) $(if $(ENVS),--envs $(ENVS)) $(if $(SEEDS),--seeds $(SEEDS)) $(if $(PROFILE),--profile $(PROFILE))

# Where the same grid stands (finished / started / not started, env steps left); runs nothing.
reproduce-status: build
	./target/release/hyar reproduce --status $(if $(ALGOS),--algos $(ALGOS)) $(if $(ENVS),--envs $(ENVS)) $(if $(SEEDS),--seeds $(SEEDS)) $(if $(PROFILE),--profile $(PROFILE))

# A reduced grid (4 envs, 1 seed, short budgets) in about 11 minutes on 2 cores (655 s measured).
reproduce-quick: build
	./target/release/hyar reproduce --quick --jobs $(JOBS) $(if $(ALGOS),--algos $(ALGOS))

# The paper's Table 8: HyAR-TD3 and its nine ablations (built-in profiles ablation-*, runs under
# runs/<profile>/; the first row is Table 2's HyAR-TD3 runs, shared) on Goal and Hard Move 8,
# 5 seeds, into results/ablations.md and results/ablations/<env>.{png,svg}. The same ENVS=,
# SEEDS=, JOBS=, PROFILE= and resume as `make reproduce`.
ablations: build
	./target/release/hyar reproduce --ablations --jobs $(JOBS) $(if $(ENVS),--envs $(ENVS)) $(if $(SEEDS),--seeds $(SEEDS)) $(if $(PROFILE),--profile $(PROFILE))

# Where Table 8's runs stand; runs nothing.
ablations-status: build
	./target/release/hyar reproduce --ablations --status $(if $(ENVS),--envs $(ENVS)) $(if $(SEEDS),--seeds $(SEEDS)) $(if $(PROFILE),--profile $(PROFILE))

# Mutation testing (cargo-mutants, installed if missing) of the numerics, the representation and
# the latent learners' updates, against the tests that pin them (docs/mutation-testing.md).
# SHARD=k/n runs every n-th mutant from the k-th (round-robin), so a long pass splits across
# sessions or machines; without it, every mutant. A pass stopped at any point resumes where it
# stopped when run again (scripts/mutants.sh), on this machine or a fresh clone: every call's lists
# go to results/mutants/ (commit them; `make mutants-record` copies a running call's there).
# `make mutants-summary [SHARD=k/n]` counts each mutant's latest outcome per file.
# MUTANTS_FILES='src/nn/** src/repr/**' (globs) narrows both to those files.
# MUTANTS_SKIP_MISSED=1 skips the mutants last recorded missed (judged in the doc) for one call.
mutants:
	scripts/mutants.sh $(SHARD)

mutants-summary:
	scripts/mutants.sh --summary $(SHARD)

mutants-record:
	scripts/mutants.sh --record
