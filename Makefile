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

.PHONY: install test test-fast lint bench worlds benchmark results safety safety-report dynabarn dynabarn-worlds dynabarn-full dynabarn-report calibrate train train-gazebo train-seeds seeds clean-venv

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
	$(BIN)/barn-eval bench episode --json | tee results/bench_episode.json
	$(BIN)/barn-eval bench trainer --out results/bench_trainer.json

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

# The paper's protocol on the real BARN worlds (worlds/barn_real), the built-in planners, both speeds,
# under both simulator profiles: `ideal` (the exact simulator) and `gazebo` (the challenge's Gazebo
# Jackal, calibrated: results/calibration). Each runs into $(BENCH_OUT)/<profile> (resumable: an
# interrupted `make benchmark` continues where it stopped) with --no-timing, so the committed files
# come out byte-identical on a rerun; then each episode file is installed under results/ and the
# tables and plots are regenerated: results/ (ideal), results/gazebo/ and results/profiles.md.
BENCH_OUT ?= runs
# install_run(FROM,TO): copy a finished benchmark folder into results/ (through TO.new: never half a folder)
define install_run
mkdir -p $(dir $(2)) && rm -rf $(2).new && cp -r $(1) $(2).new && rm -rf $(2) && mv $(2).new $(2)
endef
PLANNERS  ?= dwa,fast_dwa,eband,e2e,drl_vo,drl_nsuo,ipaprec
# the learned planners with their weights trained under the gazebo profile (make train-gazebo)
RETRAINED ?= e2e_gz,drl_vo_gz,drl_nsuo_gz,ipaprec_gz
benchmark: $(STAMP)
	$(BIN)/barn-eval benchmark --protocol paper --planners $(PLANNERS) --profile ideal \
	  --out $(BENCH_OUT)/ideal --resume --retry-errors --no-timing
	$(BIN)/barn-eval benchmark --protocol paper --planners $(PLANNERS) --profile gazebo \
	  --out $(BENCH_OUT)/gazebo --resume --retry-errors --no-timing
	$(BIN)/barn-eval benchmark --protocol paper --planners $(RETRAINED) --profile ideal \
	  --out $(BENCH_OUT)/ideal_retrained --resume --retry-errors --no-timing
	$(BIN)/barn-eval benchmark --protocol paper --planners $(RETRAINED) --profile gazebo \
	  --out $(BENCH_OUT)/gazebo_retrained --resume --retry-errors --no-timing
	$(call install_run,$(BENCH_OUT)/ideal,results/paper)
	$(call install_run,$(BENCH_OUT)/gazebo,results/gazebo/paper)
	$(call install_run,$(BENCH_OUT)/ideal_retrained,results/retrained/ideal)
	$(call install_run,$(BENCH_OUT)/gazebo_retrained,results/retrained/gazebo)
	$(MAKE) results

results: $(STAMP)
	$(BIN)/barn-eval report results/paper --out results --force
	$(BIN)/barn-eval report results/gazebo/paper --out results/gazebo --force
	$(BIN)/barn-eval report --compare-profiles results/paper results/gazebo/paper --out results --force
	$(BIN)/barn-eval report results/gazebo/paper results/retrained/gazebo --out results/retrained --force
	$(BIN)/barn-eval report --compare-profiles results/retrained/ideal results/retrained/gazebo --out results/retrained --force

# Unexpected obstacles (issue 11): the scenario protocols for the built-in planners at both speeds, ideal
# profile, into $(SAFETY_OUT)/<suite> (resumable, --no-timing: byte-identical on a rerun): corner (25
# instances: Env2 with SRob1 over 3 lanes x 4 timings, its static control, REnv1/REnv2/REnv3-like x 4),
# crowd (20: REnv4/REnv5-like rooms, sequential-goal legs), dynamic (moving cylinders in BARN worlds:
# SAFETY_DYN_REAL of barn_real, SAFETY_DYN_GEN of the generated barn300). Then results/safety/: table.md
# (section "Unexpected obstacles"), safety.csv, the figures, and the episode files under results/safety/runs
# (`make safety-report` rebuilds the tables and figures from those alone). Sized for about 15 min on 2 cores.
# Under the gazebo profile, with the gazebo-trained planners too (results/safety_gazebo/):
#   make safety SAFETY_PROFILE=gazebo SAFETY_OUT=runs/safety_gazebo SAFETY_RESULTS=results/safety_gazebo \
#     PLANNERS=dwa,fast_dwa,eband,e2e,drl_vo,drl_nsuo,ipaprec,e2e_gz,drl_vo_gz,drl_nsuo_gz,ipaprec_gz
SAFETY_OUT      ?= runs/safety
SAFETY_RESULTS  ?= results/safety
SAFETY_PROFILE  ?= ideal
SAFETY_DYN_REAL ?= 0,6,12
SAFETY_DYN_GEN  ?= 0,6
SAFETY_SUITES   := corner crowd dynamic_real dynamic_gen
safety: $(STAMP)
	$(BIN)/barn-eval benchmark --protocol corner --planners $(PLANNERS) --profile $(SAFETY_PROFILE) \
	  --out $(SAFETY_OUT)/corner --resume --retry-errors --no-timing
	$(BIN)/barn-eval benchmark --protocol crowd --planners $(PLANNERS) --profile $(SAFETY_PROFILE) \
	  --out $(SAFETY_OUT)/crowd --resume --retry-errors --no-timing
	$(BIN)/barn-eval benchmark --protocol dynamic --worlds barn_real:$(SAFETY_DYN_REAL) --planners $(PLANNERS) \
	  --profile $(SAFETY_PROFILE) --out $(SAFETY_OUT)/dynamic_real --resume --retry-errors --no-timing
	$(BIN)/barn-eval benchmark --protocol dynamic --worlds barn300:$(SAFETY_DYN_GEN) --planners $(PLANNERS) \
	  --profile $(SAFETY_PROFILE) --out $(SAFETY_OUT)/dynamic_gen --resume --retry-errors --no-timing
	mkdir -p $(SAFETY_RESULTS) && rm -rf $(SAFETY_RESULTS)/runs.new && mkdir $(SAFETY_RESULTS)/runs.new
	for s in $(SAFETY_SUITES); do cp -r $(SAFETY_OUT)/$$s $(SAFETY_RESULTS)/runs.new/$$s && \
	  rm -f $(SAFETY_RESULTS)/runs.new/$$s/.lock; done
	rm -rf $(SAFETY_RESULTS)/runs && mv $(SAFETY_RESULTS)/runs.new $(SAFETY_RESULTS)/runs
	$(SAFETY_REPORT)

SAFETY_REPORT = $(BIN)/barn-eval report $(addprefix $(SAFETY_RESULTS)/runs/,$(SAFETY_SUITES)) --out $(SAFETY_RESULTS) --force
safety-report: $(STAMP)
	$(SAFETY_REPORT)

# DynaBARN (issue 21): the challenge's 60 dynamic worlds (worlds/dynabarn, imported from DYNABARN=DIR,
# by default ../shared/dynabarn, by `make dynabarn-worlds`), --protocol dynabarn (every world x
# DYNABARN_RUNS runs, empty = the protocol's 10, each run with its own phase of the movers drawn from the
# episode seed) for PLANNERS at both speeds under each of DYNABARN_PROFILES, into $(DYNABARN_OUT)/<profile>
# (resumable, --no-timing: byte-identical on a rerun); then results/dynabarn/runs/<profile> (the episode
# files) and results/dynabarn/<profile>/ (table.md, dynabarn.csv, the trajectory figure of hard world 56);
# under gazebo also the gazebo-trained planners (RETRAINED) into runs/gazebo_retrained, in the same table.
# The committed results were made with DYNABARN_RUNS=1 (README, DynaBARN).
DYNABARN          ?= $(wildcard ../shared/dynabarn)
DYNABARN_OUT      ?= runs/dynabarn
DYNABARN_RUNS     ?=
DYNABARN_PROFILES ?= ideal gazebo
DYNABARN_RESULTS  ?= results/dynabarn
dynabarn-worlds: $(STAMP)
ifneq ($(strip $(DYNABARN)),)
	$(BIN)/barn-eval worlds import $(DYNABARN) --out worlds/dynabarn --force
endif

dynabarn: $(STAMP)
	for p in $(DYNABARN_PROFILES); do \
	  $(BIN)/barn-eval benchmark --protocol dynabarn --planners $(PLANNERS) --profile $$p \
	    $(if $(strip $(DYNABARN_RUNS)),--runs $(DYNABARN_RUNS)) --out $(DYNABARN_OUT)/$$p \
	    --resume --retry-errors --no-timing || exit 1; \
	  mkdir -p $(DYNABARN_RESULTS)/runs && rm -rf $(DYNABARN_RESULTS)/runs/$$p.new && \
	  cp -r $(DYNABARN_OUT)/$$p $(DYNABARN_RESULTS)/runs/$$p.new && rm -f $(DYNABARN_RESULTS)/runs/$$p.new/.lock && \
	  rm -rf $(DYNABARN_RESULTS)/runs/$$p && mv $(DYNABARN_RESULTS)/runs/$$p.new $(DYNABARN_RESULTS)/runs/$$p || exit 1; \
	done
ifneq ($(filter gazebo,$(DYNABARN_PROFILES)),)
	$(BIN)/barn-eval benchmark --protocol dynabarn --planners $(RETRAINED) --profile gazebo \
	  $(if $(strip $(DYNABARN_RUNS)),--runs $(DYNABARN_RUNS)) --out $(DYNABARN_OUT)/gazebo_retrained \
	  --resume --retry-errors --no-timing
	rm -rf $(DYNABARN_RESULTS)/runs/gazebo_retrained.new && \
	  cp -r $(DYNABARN_OUT)/gazebo_retrained $(DYNABARN_RESULTS)/runs/gazebo_retrained.new && \
	  rm -f $(DYNABARN_RESULTS)/runs/gazebo_retrained.new/.lock && rm -rf $(DYNABARN_RESULTS)/runs/gazebo_retrained && \
	  mv $(DYNABARN_RESULTS)/runs/gazebo_retrained.new $(DYNABARN_RESULTS)/runs/gazebo_retrained
endif
	$(MAKE) dynabarn-full
	$(MAKE) dynabarn-report

# The protocol's full 10 runs per world for every built-in planner under DYNABARN_FULL_PROFILES: the learned
# ones (DYNABARN_FULL) into <profile>_10runs, the move_base ones (DYNABARN_FULL_MB, about 30 min per profile
# on 2 cores) into <profile>_10runs_movebase; one table of both in results/dynabarn/<profile>_10runs.
DYNABARN_FULL          ?= e2e,drl_vo,drl_nsuo,ipaprec
DYNABARN_FULL_MB       ?= dwa,fast_dwa,eband
DYNABARN_FULL_PROFILES ?= ideal gazebo
dynabarn-full: $(STAMP)
	for p in $(DYNABARN_FULL_PROFILES); do for part in 10runs:$(DYNABARN_FULL) 10runs_movebase:$(DYNABARN_FULL_MB); do \
	  d=$${p}_$${part%%:*}; \
	  $(BIN)/barn-eval benchmark --protocol dynabarn --planners $${part#*:} --profile $$p \
	    --out $(DYNABARN_OUT)/$$d --resume --retry-errors --no-timing || exit 1; \
	  mkdir -p $(DYNABARN_RESULTS)/runs && rm -rf $(DYNABARN_RESULTS)/runs/$$d.new && \
	  cp -r $(DYNABARN_OUT)/$$d $(DYNABARN_RESULTS)/runs/$$d.new && \
	  rm -f $(DYNABARN_RESULTS)/runs/$$d.new/.lock && rm -rf $(DYNABARN_RESULTS)/runs/$$d && \
	  mv $(DYNABARN_RESULTS)/runs/$$d.new $(DYNABARN_RESULTS)/runs/$$d || exit 1; \
	done; done

# under gazebo, the gazebo-trained planners (RETRAINED, their own folder) in the same table
dynabarn-report: $(STAMP)
	for p in $(DYNABARN_PROFILES); do test ! -d $(DYNABARN_RESULTS)/runs/$$p || \
	  $(BIN)/barn-eval report $(DYNABARN_RESULTS)/runs/$$p \
	    $$(test $$p = gazebo && test -d $(DYNABARN_RESULTS)/runs/gazebo_retrained && \
	       echo $(DYNABARN_RESULTS)/runs/gazebo_retrained) --out $(DYNABARN_RESULTS)/$$p --force || exit 1; done
	for p in $(DYNABARN_FULL_PROFILES); do test ! -d $(DYNABARN_RESULTS)/runs/$${p}_10runs || \
	  $(BIN)/barn-eval report $(DYNABARN_RESULTS)/runs/$${p}_10runs \
	    $$(test -d $(DYNABARN_RESULTS)/runs/$${p}_10runs_movebase && echo $(DYNABARN_RESULTS)/runs/$${p}_10runs_movebase) \
	    --out $(DYNABARN_RESULTS)/$${p}_10runs --force || exit 1; done

# The gazebo profile's one fitted value (the planning latency) against the challenge's Gazebo DWA log
# (../shared/gazebo_dwa_calibration), with the rigid-body drive (wheel_mu 0.5, from jackal.urdf.xacro)
# in place of issue 9's kinematic lag/slip; about 15 min on 2 cores. Writes results/calibration/
# (the kinematic fit it replaced: results/calibration/issue18_kinematic).
CALIB_DATA ?= ../shared/gazebo_dwa_calibration
calibrate: $(STAMP)
	$(BIN)/barn-eval calibrate --data $(CALIB_DATA) --out results/calibration --force \
	  --fixed wheel_mu=0.5 --param plan_latency_s=0.05,0,0.1 \
	  --search-runs 4 --runs 10 | tee results/calibration/search.log

train: $(STAMP)
	$(BIN)/barn-eval train drl_nsuo --force
	$(BIN)/barn-eval train ipaprec --force
	$(BIN)/barn-eval train e2e --force
	$(BIN)/barn-eval train drl_vo --force

# The learned planners retrained under the gazebo profile (issue 9): the *_gz planners' weights, in
# planners/*/weights/gazebo/ (the ideal-trained weights stay where they are).
train-gazebo: $(STAMP)
	$(BIN)/barn-eval train drl_nsuo --profile gazebo --out planners/drl_nsuo/weights/gazebo --force
	$(BIN)/barn-eval train ipaprec --profile gazebo --out planners/drl_nsuo/weights/gazebo --force
	$(BIN)/barn-eval train e2e --profile gazebo --out planners/e2e/weights/gazebo --force
	$(BIN)/barn-eval train drl_vo --profile gazebo --out planners/drl_vo/weights/gazebo --force

# The paper's safety claim over training seeds (issue 11): DRL-NSUO and IPAPRec, seed 0 = the shipped
# networks, seeds 1 and 2 trained with the same command and another --seed (make train-seeds, ~12 min each
# on one core), each network through the corner suite and the paper protocol; results/seeds/table.md.
SEEDS ?= 0 1 2
TRAIN_SEEDS ?= 1 2
train-seeds: $(STAMP)
	for s in $(TRAIN_SEEDS); do for a in drl_nsuo ipaprec; do \
	  $(BIN)/barn-eval train $$a --seed $$s --out planners/drl_nsuo/weights/seeds/seed$$s --force || exit 1; \
	done; done

seeds: $(STAMP)
	for a in drl_nsuo ipaprec; do for s in $(SEEDS); do \
	  if [ $$s = 0 ]; then w=planners/drl_nsuo/weights/$$a.pt; else w=planners/drl_nsuo/weights/seeds/seed$$s/$$a.pt; fi; \
	  for p in corner paper; do \
	    $(BIN)/barn-eval benchmark --protocol $$p --planners $$a --set $$a.weights=$$w --profile ideal \
	      --out $(BENCH_OUT)/seeds/$$a/seed$$s/$$p --resume --retry-errors --no-timing --quiet || exit 1; \
	  done; done; done
	$(call install_run,$(BENCH_OUT)/seeds,results/seeds/runs)
	$(BIN)/barn-eval seeds results/seeds/runs --out results/seeds

clean-venv:
	rm -rf $(VENV)
