# vbo: make-style reproduction of the paper's figures, plus the usual chores.

CARGO ?= cargo

.PHONY: all test bench check

all:
	$(CARGO) build --release

test:
	$(CARGO) test --workspace

bench:
	$(CARGO) bench --bench optim

check:
	$(CARGO) fmt --all --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
