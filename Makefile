# The two commands (see README): `make demo` runs hybridcam on the built-in simulated site,
# `make test` runs the whole test suite. Both install missing system packages first.
CARGO ?= cargo
DEMO_OUT ?= out/demo

.PHONY: demo test deps bench eval
deps:
	@scripts/install-deps.sh

demo: deps
	$(CARGO) build --release --bin hybridcam
	$(CARGO) run --release --bin hybridcam -- sim render --seconds 20 --out $(DEMO_OUT)

test: deps
	$(CARGO) test --all-targets --no-fail-fast

bench: deps
	$(CARGO) bench

eval: deps
	$(CARGO) run --release --bin hybridcam -- eval --json
