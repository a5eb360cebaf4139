# barn-eval. Every target sets up what it needs (a local .venv with the CPU build of torch).
PY      ?= python3
VENV    ?= .venv
BIN     := $(VENV)/bin
STAMP   := $(VENV)/.installed
export MPLBACKEND := Agg

# Where torch comes from. Default: the PyTorch project's CPU wheel index when a 5 s probe reaches it,
# else pip's default index (as configured on this machine). `make install TORCH_INDEX=URL` picks another
# index; `TORCH_INDEX=` (empty) forces the default index. Evaluated only when the venv is (re)built.
TORCH_VERSION   ?= 2.13.0
TORCH_CPU_INDEX ?= https://download.pytorch.org/whl/cpu
TORCH_INDEX     ?= $(shell $(BIN)/python -c "import urllib.request as u; u.urlopen('$(TORCH_CPU_INDEX)/torch/', timeout=5).close(); print('$(TORCH_CPU_INDEX)')" 2>/dev/null)

.PHONY: install test test-fast lint bench worlds benchmark results train clean-venv

$(STAMP): pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch first and pinned, from the CPU wheel index when reachable: never a multi-GB CUDA build.
	@idx='$(TORCH_INDEX)'; echo "torch==$(TORCH_VERSION) from $${idx:-the default index}"; \
	  set -x; $(BIN)/pip install -q $${idx:+--index-url "$$idx"} torch==$(TORCH_VERSION)
	$(BIN)/pip install -q -e '.[dev,ray]'
	touch $(STAMP)

install: $(STAMP)

test: $(STAMP)
	$(BIN)/python -m pytest -q

test-fast: $(STAMP)
	$(BIN)/python -m pytest -q -m "not slow"

lint: $(STAMP)
	$(BIN)/ruff check barn_eval planners tests

bench: $(STAMP)
	$(BIN)/barn-eval bench sim --json | tee results/bench_sim.json
	$(BIN)/barn-eval bench planners --json | tee results/bench_planners.json

# The real BARN dataset (worlds/barn_real) is re-imported from BARN=DIR (a clone of the challenge
# repository, or a folder of world_N.world + path_files/path_N.npy), by default ../shared/barn_real
# when it exists. The import runs first and checks the layout before anything is replaced: a DIR
# without all 300 worlds and path files stops here (exit 2, naming what is missing).
BARN ?= $(wildcard ../shared/barn_real)
worlds: $(STAMP)
ifneq ($(strip $(BARN)),)
	$(BIN)/barn-eval worlds import $(BARN) --out worlds/barn_real --full --force
endif
	$(BIN)/barn-eval worlds generate --seed 0 --out worlds/barn300 --force
	$(BIN)/barn-eval worlds generate --seed 1 --out worlds/train --force

# The paper's protocol, every registered planner, both speeds. It runs into $(BENCH_OUT) (resumable:
# an interrupted `make benchmark` continues where it stopped), then that episode file becomes
# results/paper and the tables and plots are regenerated from it.
BENCH_OUT ?= runs/paper
benchmark: $(STAMP)
	$(BIN)/barn-eval benchmark --protocol paper --out $(BENCH_OUT) --resume --retry-errors
	rm -rf results/paper.new && cp -r $(BENCH_OUT) results/paper.new
	rm -rf results/paper && mv results/paper.new results/paper
	$(BIN)/barn-eval report results/paper --out results

results: $(STAMP)
	$(BIN)/barn-eval report results/paper --out results

train: $(STAMP)
	$(BIN)/barn-eval train drl_nsuo
	$(BIN)/barn-eval train ipaprec
	$(BIN)/barn-eval train e2e
	$(BIN)/barn-eval train drl_vo

clean-venv:
	rm -rf $(VENV)
