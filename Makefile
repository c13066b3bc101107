# hybridgen -- every target bootstraps .venv on first use. Every --out (and OUT) names the
# output folder itself.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
BENCH_STAMP := $(VENV)/.installed-bench
ARM ?= arms/an_hollerbach_2r.yaml
REAL ?= double
OUT ?=
# A URDF as ARM needs BASE and TIP (links); TASK (x,y,z,rx,ry,rz) and NAME are optional.
BASE ?=
TIP ?=
TASK ?=
NAME ?=
BUNDLED := $(wildcard arms/*.yaml)

.PHONY: help codegen test test-long test_update paper safety firmware-check robustness fuzz bench clean

## help: list the targets
help:
	@sed -n 's/^## \([^:]*\): \(.*\)/  \1  \2/p' $(MAKEFILE_LIST)

$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -e '.[test]'
	touch $@

## codegen: generate and compile ARM (default: the paper's 2-link arm; a .urdf with BASE= and TIP=) into OUT (default generated/<name>)
codegen: $(STAMP)
	$(BIN)/hybridgen codegen $(ARM) --real $(REAL) $(if $(OUT),--out $(OUT)) $(if $(BASE),--base $(BASE)) \
	  $(if $(TIP),--tip $(TIP)) $(if $(TASK),--task $(TASK)) $(if $(NAME),--name $(NAME))

## test: the test suite but its long checks, on TEST_WORKERS pytest-xdist workers (default: one per core; budget in docs/verification.md)
TEST_WORKERS ?= auto
test: $(STAMP)
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadscope -m "not long"

## test-long: the long checks: fuzzing, sanitizers, valgrind, Cortex-M builds under QEMU (CI runs both)
test-long: $(STAMP)
	$(BIN)/python -m pytest -n $(TEST_WORKERS) --dist loadscope -m long

## paper: reproduce Section 6 of Fisher & Mujtaba from the generated C library, and certify its results as docs/certify.md does (~60 min) -> build/paper/
CERTIFY := $(BIN)/hybridgen certify an_hollerbach_2r
# the wall, continuous: the Hurwitz test decides it to the end at 2^-14 (docs/certify.md)
WALL := --box "q2=1deg:179deg" --stiffness 1e3:1e6 --kf 1,0 --min-width 0.00006103515625 --workers 1
# the sampled-data loop at 1 kHz, delay 1: each formulation to the end (~12 and ~8 min, docs/certify.md)
WALL_SAMPLED := --box "q2=1deg:179deg" --stiffness 1e3:1e6 --kf 1,0 --rate 1000 --delay 1 \
  --min-width 0.001953125 --workers 1
# the Panda in contact (docs/certify.md): its bundled arm file with the task x, y, z, each joint
# +-1 deg around a working pose, k in [1e3, 1e5] N/m, on a LocalCluster of 2 workers (~40 min)
PANDA_XYZ := build/panda_xyz.yaml
PANDA_BOX := q1=-1deg:1deg,q2=-21deg:-19deg,q3=-1deg:1deg,q4=-121deg:-119deg,q5=-1deg:1deg,q6=99deg:101deg,q7=44deg:46deg
paper: $(STAMP)
	$(BIN)/hybridgen paper --folder generated/an_hollerbach_2r --out build/paper
	$(CERTIFY) --formulation original --box "q2=1deg:179deg" --out build/paper/certify/crossing
	$(CERTIFY) --formulation original --box "q2=-179deg:-1deg" --out build/paper/certify/mirror
	$(CERTIFY) --formulation original --box "q1=-60deg:60deg,q2=40deg:120deg" --min-width 0.015625 \
	  --out build/paper/certify/theta1_theta2
	$(CERTIFY) --formulation min_norm $(WALL) --out build/paper/certify/wall_min_norm
	$(CERTIFY) --formulation original $(WALL) --out build/paper/certify/wall_original
	$(CERTIFY) --formulation min_norm $(WALL_SAMPLED) --out build/paper/certify/wall_min_norm_sampled
	$(CERTIFY) --formulation original $(WALL_SAMPLED) --out build/paper/certify/wall_original_sampled
	sed -e 's/^task: \[x, y, z, rx, ry, rz\]$$/task: [x, y, z]/' -e 's/^name: panda$$/name: panda_xyz/' \
	  arms/panda.yaml > $(PANDA_XYZ)
	$(BIN)/hybridgen certify $(PANDA_XYZ) --formulation min_norm --selection x,y --stiffness 1e3:1e5 \
	  --kf 0,0,1 --box "$(PANDA_BOX)" --min-width 0.125 --out build/paper/certify/panda

## safety: MIN_NORM vs DAMPED near the Puma's wrist and the Panda's elbow singularity -> build/safety/<arm>/
safety: $(STAMP)
	$(BIN)/hybridgen safety puma560 --out build/safety/puma560
	$(BIN)/hybridgen safety panda --out build/safety/panda

## firmware-check: every bundled arm, both precisions, cross-compiled and run under QEMU
firmware-check: $(STAMP)
	$(BIN)/hybridgen firmware-check

## robustness: bad arm files, fault checks under ASan/UBSan and valgrind, 10 s of fuzzing per function
robustness: $(STAMP)
	$(BIN)/hybridgen robustness

## fuzz: the same with FUZZ_SECONDS (default 60) of libFuzzer per public function
FUZZ_SECONDS ?= 60
fuzz: $(STAMP)
	$(BIN)/hybridgen robustness --fuzz-seconds $(FUZZ_SECONDS)

$(BENCH_STAMP): $(STAMP)
	$(BIN)/pip install --quiet -e '.[test,bench]'
	touch $@

## bench: timings against LAPACK, Eigen and Pinocchio, flop floor -> build/bench/ (needs g++ liblapack-dev libeigen3-dev)
bench: $(BENCH_STAMP)
	$(BIN)/hybridgen bench --out build/bench

## test_update: regenerate every bundled arm's committed generated/ folder
test_update: $(STAMP)
	for arm in $(BUNDLED); do $(BIN)/hybridgen codegen $$arm || exit 1; done

## clean: remove build/ and the compiled libraries of generated/
clean:
	rm -rf build generated/*/lib*.so
