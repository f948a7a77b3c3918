# The two commands (see README): `make demo` runs hybridcam on the built-in simulated site,
# `make test` runs the whole test suite. Both install missing system packages first.
CARGO ?= cargo
DEMO_OUT ?= out/demo

.PHONY: demo render test deps bench eval eval-ptz eval-sparse model
HYBRIDCAM = $(CARGO) run --release --quiet --bin hybridcam --
TRAIN_SEEDS ?= 1,2,3,4,5,6
TEST_SEEDS ?= 101,102,103,104,105,106
DATA_SECONDS ?= 300
# Background model the kNN training blobs come from (site, site-colour, exact).
ABL ?= site
KNN_OUT ?= training/models/knn.json
deps:
	@scripts/install-deps.sh

# Runs the service on the built-in simulated site; the dashboard is at http://127.0.0.1:8080/
# (Ctrl-C stops it). `make render` writes a short video pair of the site instead.
demo: deps
	$(CARGO) build --release --bin hybridcam
	$(CARGO) run --release --bin hybridcam -- serve

render: deps
	$(CARGO) run --release --bin hybridcam -- sim render --seconds 20 --out $(DEMO_OUT)

test: deps
	$(CARGO) test --all-targets --no-fail-fast

bench: deps
	$(CARGO) bench

eval: deps
	$(CARGO) run --release --bin hybridcam -- eval --json

# The PTZ-side figures of the README (issue #4): hybrid classification on four seeds, following a
# pedestrian (all three leads, HTML report) and cars with and without zoom. About 15 min here.
EVAL_OUT ?= out/eval
# Seeds 201–212 are the ones the shipped choices were made on; 213–220 were first run on
# 2026-12-24 (README, "Seeds 213–220"): make eval-ptz EVAL_SEEDS="213 214 215 216".
EVAL_SEEDS ?= 201 202 203 204
eval-ptz: deps
	$(CARGO) build --release --bin hybridcam
	mkdir -p $(EVAL_OUT)
	for s in $(EVAL_SEEDS); do $(HYBRIDCAM) eval --seconds 120 --seed $$s --json > $(EVAL_OUT)/hybrid_$$s.json || exit 1; done
	$(HYBRIDCAM) eval --seconds 120 --seed 201 --target-class pedestrian --report $(EVAL_OUT)/follow_pedestrian --json > $(EVAL_OUT)/follow_pedestrian.json
	$(HYBRIDCAM) eval --seconds 60 --seed 201 --target-class car --report $(EVAL_OUT)/follow_car_zoom --json > $(EVAL_OUT)/follow_car_zoom.json
	$(HYBRIDCAM) eval --seconds 60 --seed 201 --target-class car --no-follow-zoom --report $(EVAL_OUT)/follow_car_no_zoom --json > $(EVAL_OUT)/follow_car_no_zoom.json

# The hybrid figures in a quarter of the default traffic (10 objects a minute, the same mix), 300 s
# per seed: how far crowding explains the gap to the paper. About 12 min here.
SPARSE = --set traffic.van.rate_per_min=1.5 --set traffic.car.rate_per_min=4.5 \
	--set traffic.motorcycle.rate_per_min=1.5 --set traffic.pedestrian.rate_per_min=2.5
eval-sparse: deps
	$(CARGO) build --release --bin hybridcam
	mkdir -p $(EVAL_OUT)
	for s in $(EVAL_SEEDS); do $(HYBRIDCAM) eval --seconds 300 --seed $$s $(SPARSE) --json > $(EVAL_OUT)/hybrid_sparse_$$s.json || exit 1; done

# Rebuilds the shipped omni kNN model from simulated traffic: training samples from TRAIN_SEEDS,
# held-out samples from TEST_SEEDS (used to pick the H/W mode and report test accuracy).
model: deps
	$(HYBRIDCAM) dataset --seeds $(TRAIN_SEEDS) --seconds $(DATA_SECONDS) --abl $(ABL) --out out/data/train
	$(HYBRIDCAM) dataset --seeds $(TEST_SEEDS) --seconds $(DATA_SECONDS) --abl $(ABL) --out out/data/test
	$(HYBRIDCAM) train knn --data out/data/train --test out/data/test --hw auto --out $(KNN_OUT)
