# vbo: make-style reproduction of the paper's figures, plus the usual chores.

CARGO ?= cargo

.PHONY: all test bench check

all:
	$(CARGO) build --release

test:
	$(CARGO) test --workspace

# Every criterion bench with short windows (the machine is shared), then the
# medians as a table in results/bench.md.
BENCHES := optim surrogates acquisition pendulum bo_iteration
BENCH_ARGS ?= --warm-up-time 1 --measurement-time 3

bench:
	for b in $(BENCHES); do $(CARGO) bench --bench $$b -- $(BENCH_ARGS) || exit 1; done
	mkdir -p results
	$(CARGO) run --release --example bench_table -- results/bench.md

check:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
