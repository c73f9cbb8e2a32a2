# piaug_nav: set-up, tests and the demo. `make demo` and `make test` work on a fresh machine.
SHELL := /bin/bash
PYTHON ?= python3.11
VENV := $(CURDIR)/.venv
PY := $(VENV)/bin/python
BUILD := $(CURDIR)/build
MSG_SOURCES := $(wildcard piaug_msgs/msg/*.msg) piaug_msgs/CMakeLists.txt piaug_msgs/package.xml

# DDS stays on loopback in everything this Makefile starts (hard rule of these machines).
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST
export FASTRTPS_DEFAULT_PROFILES_FILE := $(CURDIR)/config/fastdds_loopback.xml
export AMENT_PREFIX_PATH := $(VENV)
export CMAKE_PREFIX_PATH := $(VENV)

.PHONY: setup test lint demo lock clean help mutation

help:
	@echo 'make setup  - .venv with pinned wheels, piaug_msgs built, piaug_nav installed'
	@echo 'make test   - set-up if needed, then lint and the whole test suite'
	@echo 'make demo   - set-up if needed, then the main job'
	@echo 'make lock   - re-resolve requirements.txt into requirements.lock'
	@echo 'make lint   - flake8 only (import-linter and vulture run in make test)'
	@echo 'make models - simulate, extract, fit the KBM, train Vanilla/PINN/PIAug, evaluate (resumable)'
	@echo 'make models-clean - remove $$(MODELS_BUILD) (after a size change)'
	@echo 'make scaling - the data-scaling study on the data of make models (resumable)'
	@echo 'make mutation - mutation score of the equation modules (not CI; hours on 2 cores)'
	@echo 'make clean  - remove the build folders'

setup: $(VENV)/.stamp-package

# 1. the venv and every pinned dependency
$(VENV)/.stamp-deps: requirements.lock
	@$(PYTHON) -c 'import sys; assert sys.version_info[:2] == (3, 11), "need Python 3.11"' \
	  || { echo "make setup: Python 3.11 is required (the ROS wheels are cp311)"; exit 2; }
	@echo '[setup] creating $(VENV) and installing pinned dependencies (about a minute)'
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	mkdir -p $(BUILD)
	$(PY) -m pip install --disable-pip-version-check -r requirements.lock > $(BUILD)/pip.log 2>&1 \
	  || { grep -v '^WARNING: Location' $(BUILD)/pip.log | tail -30; exit 1; }
	$(PY) tools/fix_cmake_exports.py $(VENV)
	touch $@

# 2. piaug_msgs, built with CMake and installed into the venv prefix
$(VENV)/.stamp-msgs: $(VENV)/.stamp-deps $(MSG_SOURCES)
	@echo '[setup] building piaug_msgs'
	$(PY) tools/fix_cmake_exports.py $(VENV)
	mkdir -p $(BUILD)
	PATH=$(VENV)/bin:$$PATH cmake -S piaug_msgs -B $(BUILD)/piaug_msgs -DBUILD_TESTING=OFF \
	  -DCMAKE_INSTALL_PREFIX=$(VENV) -DPython3_EXECUTABLE=$(PY) > $(BUILD)/piaug_msgs.log 2>&1 \
	  || { tail -30 $(BUILD)/piaug_msgs.log; exit 1; }
	PATH=$(VENV)/bin:$$PATH cmake --build $(BUILD)/piaug_msgs -j2 >> $(BUILD)/piaug_msgs.log 2>&1 \
	  || { tail -30 $(BUILD)/piaug_msgs.log; exit 1; }
	cmake --install $(BUILD)/piaug_msgs >> $(BUILD)/piaug_msgs.log 2>&1
	touch $@

# 2b. tf2_msgs (TFMessage only, tools/tf2_msgs) where the installation lacks it (the pip
# wheels do); with a system tf2_msgs (a real Jazzy install) nothing is built.
TF2_SOURCES := tools/tf2_msgs/msg/TFMessage.msg tools/tf2_msgs/CMakeLists.txt \
  tools/tf2_msgs/package.xml
$(VENV)/.stamp-tf2: $(VENV)/.stamp-msgs $(TF2_SOURCES)
	mkdir -p $(BUILD)
	@if $(PY) -c 'import tf2_msgs.msg' 2> /dev/null && [ ! -f $(VENV)/share/tf2_msgs/piaug_stand_in ]; \
	then echo '[setup] tf2_msgs is installed: not building tools/tf2_msgs'; else \
	  echo '[setup] building tools/tf2_msgs (TFMessage)' && \
	  PATH=$(VENV)/bin:$$PATH cmake -S tools/tf2_msgs -B $(BUILD)/tf2_msgs -DBUILD_TESTING=OFF \
	    -DCMAKE_INSTALL_PREFIX=$(VENV) -DPython3_EXECUTABLE=$(PY) > $(BUILD)/tf2_msgs.log 2>&1 && \
	  PATH=$(VENV)/bin:$$PATH cmake --build $(BUILD)/tf2_msgs -j2 >> $(BUILD)/tf2_msgs.log 2>&1 && \
	  cmake --install $(BUILD)/tf2_msgs >> $(BUILD)/tf2_msgs.log 2>&1 && \
	  touch $(VENV)/share/tf2_msgs/piaug_stand_in || { tail -30 $(BUILD)/tf2_msgs.log; exit 1; }; fi
	touch $@

# 3. piaug_nav itself, editable, so node executables and `piaug` land in .venv/bin
$(VENV)/.stamp-package: $(VENV)/.stamp-tf2 setup.py setup.cfg
	@echo '[setup] installing piaug_nav (editable)'
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
	  -e . 2>&1 | grep -v '^WARNING: Location' || true
	test -x $(VENV)/bin/piaug
	$(PY) -c 'import rclpy, piaug_msgs.msg, piaug_nav'
	touch $@

lint: setup
	$(PY) -m flake8 piaug_nav test tools launch setup.py

# Lint (the import-linter layer contracts, vulture; flake8 is test/test_lint.py, as in an
# ament package), then the core tests with every ROS package unimportable (test/no_ros), then
# the ROS ones. Every test is bounded by pytest-timeout (setup.cfg: timeout); the 10 slowest
# of each run are listed. The core tests run in TEST_WORKERS pytest-xdist workers (a module's
# tests in one worker: --dist loadscope; torch on one thread each; 0 = in this process, one
# after another). The ROS tests run one after another: their nodes answer in real time, and
# beside a second worker's node graph a PIAug solve ran over its 500 ms budget (measured).
TEST_WORKERS ?= 2
XDIST := -n $(TEST_WORKERS) $(if $(filter 0,$(TEST_WORKERS)),,--dist loadscope)
test: setup
	$(VENV)/bin/lint-imports --no-cache
	$(VENV)/bin/vulture piaug_nav test launch tools/vulture_whitelist.py --min-confidence 60
	$(if $(filter 0,$(TEST_WORKERS)),,OMP_NUM_THREADS=$${OMP_NUM_THREADS:-1}) \
	  PYTHONPATH=$(CURDIR)/test/no_ros$${PYTHONPATH:+:$$PYTHONPATH} \
	  $(PY) -m pytest -ra -m 'not ros' --durations=10 $(XDIST)
	$(PY) -m pytest -ra -m ros --durations=10

# Mutation testing (mutmut 2, its own venv) of the modules that carry the paper's equations,
# one after another, each against its fast unit tests (tools/mutation.py MODULES). Resumable:
# run it again to go on. Writes build/mutation/<module>.json and docs/results/mutation.md.
MUTATION_VENV := $(BUILD)/mutation/venv
MUTATION_MODULES ?= rotations losses state mppi critics kbm
$(MUTATION_VENV)/.stamp: requirements-mutation.txt
	test -x $(MUTATION_VENV)/bin/python || $(PYTHON) -m venv $(MUTATION_VENV)
	$(MUTATION_VENV)/bin/python -m pip install --quiet --disable-pip-version-check \
	  -r requirements-mutation.txt
	touch $@

mutation: setup $(MUTATION_VENV)/.stamp
	$(PY) tools/mutation.py run $(MUTATION_MODULES)
	$(PY) tools/mutation.py report

# The closed-loop figure-8 (Table III), PIAug vs KBM, 4 m and 1 m goals; DEMO_RUNS=3 is the
# paper's protocol (default 1 run each). DEMO_SAMPLES=512: fewer MPPI samples than the paper's
# 2048 (params/figure8.yaml), for slow machines. Output in reports/demo/.
DEMO_RUNS ?= 1
DEMO_SAMPLES ?= 0
demo: setup
	@DEMO_RUNS=$(DEMO_RUNS) DEMO_SAMPLES=$(DEMO_SAMPLES) $(PY) -m piaug_nav.tools.demo

lock:
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) tools/lock.py > requirements.lock.tmp && mv requirements.lock.tmp requirements.lock

clean:
	rm -rf $(BUILD) install log

# make models (issue 14): simulated bags -> extract -> fit the KBM -> train Vanilla, PINN,
# PIAug (validated on held-out worlds) -> evaluate on two sets -> coverage. Every step is a
# stamp in $(MODELS_BUILD)/stamps: a killed run continues where it stopped (`make models`
# again), finished steps are skipped; `make models-clean` starts afresh. Sets (worlds are
# seeds of the one world generator, so every set's worlds differ):
#   train  - `low` profile (<= 3 m/s), MODELS_TRAIN_WORLDS worlds x MODELS_TRAIN_SECONDS, each
#            from a random clear start outside the flat disc (--start random: the hills)
#   val    - `low` profile on MODELS_VAL_WORLDS held-out worlds: early stopping, model choice
#   eval_a - `balanced` profile on held-out worlds of the training distribution (set a)
#   eval_b - `balanced` profile on seeds 101-106 (set b, the evaluation set before issue 14;
#            MODELS_EVAL_B_WORLDS of them, the same bags as before for the same duration)
# Writes models/{kbm,vanilla,pinn,piaug}.{pt,md} (+ loss curves), docs/results/eval/set_a,
# set_b, docs/results/coverage and the wall time of every step (SIMULATED DATA).
# MODELS_SETUP= skips `make setup` (a worktree sharing another checkout's venv).
MODELS_SETUP ?= setup
MODELS_BUILD ?= build/models
MODELS_TRAIN_WORLDS ?= 16
MODELS_TRAIN_SECONDS ?= 240
MODELS_VAL_WORLDS ?= 4
MODELS_VAL_SECONDS ?= 120
MODELS_EVAL_A_WORLDS ?= 6
MODELS_EVAL_A_SECONDS ?= 150
MODELS_EVAL_B_WORLDS ?= 6
MODELS_EVAL_B_SECONDS ?= 150
MODELS_EPOCHS ?= 30
MODELS_PATIENCE ?= 6
MODELS_NPROC ?= 2
MODELS_JOBS ?= 2
MODELS_METHODS := vanilla pinn piaug
MODELS_OUT := models
MODELS_REPORT := docs/results/eval
MODELS_TRAIN_SEEDS := $(shell seq 1 $(MODELS_TRAIN_WORLDS))
MODELS_VAL_SEEDS := $(shell seq 61 $$((60 + $(MODELS_VAL_WORLDS))))
MODELS_EVAL_A_SEEDS := $(shell seq 201 $$((200 + $(MODELS_EVAL_A_WORLDS))))
MODELS_EVAL_B_SEEDS := $(wordlist 1,$(MODELS_EVAL_B_WORLDS),101 102 103 104 105 106)
MS := $(MODELS_BUILD)/stamps
MODELS_SIZES := train $(MODELS_TRAIN_WORLDS)x$(MODELS_TRAIN_SECONDS)s, val \
  $(MODELS_VAL_WORLDS)x$(MODELS_VAL_SECONDS)s, eval_a $(MODELS_EVAL_A_WORLDS)x$(MODELS_EVAL_A_SECONDS)s, \
  eval_b $(MODELS_EVAL_B_WORLDS)x$(MODELS_EVAL_B_SECONDS)s, epochs <= $(MODELS_EPOCHS) (patience $(MODELS_PATIENCE))
# $(call models_step,NAME,COMMAND): a progress line, the command, its wall time, the stamp
models_step = @mkdir -p $(MS) && echo "[models] $(1): start $$(date -u +%H:%M:%S)" && \
  t0=$$(date +%s) && { $(2); } && echo "$(1): $$(( $$(date +%s) - t0 )) s" >> $(MS)/timing.txt \
  && echo "[models] $(1): done in $$(( $$(date +%s) - t0 )) s" && touch $@
models_sim = $(PY) -m piaug_nav simulate --quiet --profile $(1) --seed $(2) --duration $(3) \
  --params $(MODELS_BUILD)/sim.yaml --out $(MODELS_BUILD)/bags/$(4) $(5) >/dev/null

.PHONY: models models-all models-clean scaling
models: $(MODELS_SETUP)
	@echo '[models] $(MODELS_SIZES); stamps in $(MS)'
	$(MAKE) --no-print-directory -j$(MODELS_JOBS) models-all

models-all: $(MS)/report

$(MODELS_BUILD)/sim.yaml:
	mkdir -p $(MODELS_BUILD)
	$(PY) -m piaug_nav.core.data.sim_params --out $@

$(MS)/sim-train-%: | $(MODELS_BUILD)/sim.yaml
	$(call models_step,simulate train $*,$(call models_sim,low,$*,$(MODELS_TRAIN_SECONDS),train,--start random))
$(MS)/sim-val-%: | $(MODELS_BUILD)/sim.yaml
	$(call models_step,simulate val $*,$(call models_sim,low,$*,$(MODELS_VAL_SECONDS),val,--start random))
$(MS)/sim-eval_a-%: | $(MODELS_BUILD)/sim.yaml
	$(call models_step,simulate eval_a $*,$(call models_sim,balanced,$*,$(MODELS_EVAL_A_SECONDS),eval_a))
$(MS)/sim-eval_b-%: | $(MODELS_BUILD)/sim.yaml
	$(call models_step,simulate eval_b $*,$(call models_sim,balanced,$*,$(MODELS_EVAL_B_SECONDS),eval_b))

# the simulation stamps are intermediate to make (pattern rules); keep them, so a run killed
# while extracting a bag goes on with that bag's extraction instead of simulating it again
.PRECIOUS: $(MS)/sim-train-% $(MS)/sim-val-% $(MS)/sim-eval_a-% $(MS)/sim-eval_b-%

# extract <set>: every bag on its own (in parallel, a finished bag is kept), then the bags are
# moved into $(MODELS_BUILD)/data/<set> and indexed (piaug extract skips finished bags)
models_bag = $(MODELS_BUILD)/bags/$(1)/$(2)_seed$(3).bag
$(MS)/xbag-train-%: $(MS)/sim-train-%
	$(call models_step,extract train $*,$(call models_xbag,train,low,$*))
$(MS)/xbag-val-%: $(MS)/sim-val-%
	$(call models_step,extract val $*,$(call models_xbag,val,low,$*))
$(MS)/xbag-eval_a-%: $(MS)/sim-eval_a-%
	$(call models_step,extract eval_a $*,$(call models_xbag,eval_a,balanced,$*))
$(MS)/xbag-eval_b-%: $(MS)/sim-eval_b-%
	$(call models_step,extract eval_b $*,$(call models_xbag,eval_b,balanced,$*))
models_xbag = rm -rf $(MODELS_BUILD)/parts/$(1)/$(3) && $(PY) -m piaug_nav extract --quiet \
  $(call models_bag,$(1),$(2),$(3)) --out $(MODELS_BUILD)/parts/$(1)/$(3) >/dev/null
models_extract = $(call models_step,index $(1),mkdir -p $(MODELS_BUILD)/data/$(1)/bags && \
  for d in $(MODELS_BUILD)/parts/$(1)/*/bags/*; do [ -d $$d ] && rm -rf $(MODELS_BUILD)/data/$(1)/bags/$$(basename $$d) \
  && mv $$d $(MODELS_BUILD)/data/$(1)/bags/; done; $(PY) -m piaug_nav extract --quiet \
  $(MODELS_BUILD)/bags/$(1)/*.bag --out $(MODELS_BUILD)/data/$(1) >/dev/null)
$(MS)/extract-train: $(addprefix $(MS)/xbag-train-,$(MODELS_TRAIN_SEEDS))
	$(call models_extract,train)
$(MS)/extract-val: $(addprefix $(MS)/xbag-val-,$(MODELS_VAL_SEEDS))
	$(call models_extract,val)
$(MS)/extract-eval_a: $(addprefix $(MS)/xbag-eval_a-,$(MODELS_EVAL_A_SEEDS))
	$(call models_extract,eval_a)
$(MS)/extract-eval_b: $(addprefix $(MS)/xbag-eval_b-,$(MODELS_EVAL_B_SEEDS))
	$(call models_extract,eval_b)

$(MS)/fit-kbm: $(MS)/extract-train $(MS)/extract-val
	$(call models_step,fit-kbm,$(PY) -m piaug_nav fit-kbm --data $(MODELS_BUILD)/data/train \
	  --split all --val-data $(MODELS_BUILD)/data/val --out $(MODELS_OUT)/kbm.pt)

# train <method>: resumes from its checkpoint (every epoch) when one is there
$(MS)/train-%: $(MS)/fit-kbm
	$(call models_step,train $*,ck=$(MODELS_BUILD)/train/$*/checkpoint.pt; \
	  $(PY) -m piaug_nav train --quiet --method $* --data $(MODELS_BUILD)/data/train \
	  --val-data $(MODELS_BUILD)/data/val --epochs $(MODELS_EPOCHS) --patience $(MODELS_PATIENCE) \
	  --kbm-model $(MODELS_OUT)/kbm.pt --nproc $(MODELS_NPROC) --checkpoint $$ck \
	  --out $(MODELS_OUT)/$*.pt $$([ -f $$ck ] && echo --resume))
# the three trainings (MODELS_NPROC processes each) run side by side up to MODELS_JOBS steps

# the paper's KBM baseline: the lab's constants (params/kbm.yaml), no data
$(MS)/kbm-lab:
	$(call models_step,export kbm_lab,$(PY) -m piaug_nav export kbm --params params/kbm.yaml \
	  --out $(MODELS_OUT)/kbm_lab.pt \
	  --data 'lab fitted constants: torch_mpc configs/old/kbm_50.yaml (TARTANDRIVE.md §3.2)' >/dev/null)

MODELS_FILES := $(MODELS_OUT)/kbm.pt $(MODELS_OUT)/kbm_lab.pt \
  $(addprefix $(MODELS_OUT)/,$(addsuffix .pt,$(MODELS_METHODS)))
$(MS)/evaluate-a: $(MS)/extract-eval_a $(addprefix $(MS)/train-,$(MODELS_METHODS)) $(MS)/kbm-lab
$(MS)/evaluate-b: $(MS)/extract-eval_b $(addprefix $(MS)/train-,$(MODELS_METHODS)) $(MS)/kbm-lab
$(MS)/evaluate-a $(MS)/evaluate-b:
	$(call models_step,evaluate set $(subst evaluate-,,$(notdir $@)),$(PY) -m piaug_nav evaluate --quiet \
	  --data $(MODELS_BUILD)/data/eval_$(subst evaluate-,,$(notdir $@)) --models $(MODELS_FILES) \
	  --out $(MODELS_REPORT)/set_$(subst evaluate-,,$(notdir $@)) >/dev/null)

$(MS)/coverage: $(MS)/extract-train $(MS)/extract-val $(MS)/extract-eval_a $(MS)/extract-eval_b
	$(call models_step,coverage,$(PY) -m piaug_nav coverage --train $(MODELS_BUILD)/data/train \
	  --eval $(MODELS_BUILD)/data/eval_a $(MODELS_BUILD)/data/eval_b --out docs/results/coverage)

$(MS)/report: $(MS)/evaluate-a $(MS)/evaluate-b $(MS)/coverage
	@mkdir -p $(MODELS_REPORT)
	{ echo '# make models: wall time per step'; echo; \
	  echo 'Sizes: $(MODELS_SIZES).'; echo; \
	  echo 'Seconds of wall time of each step as it ran (steps run MODELS_JOBS=$(MODELS_JOBS) at a time;'; \
	  echo 'a resumed run lists only the steps it ran again).'; echo; \
	  echo '```'; cat $(MS)/timing.txt; echo '```'; echo; echo "uptime at the end: $$(uptime)"; } \
	  > $(MODELS_REPORT)/make_models_time.md
	@echo '[models] done: $(MODELS_REPORT)/make_models_time.md'
	touch $@

models-clean:
	rm -rf $(MODELS_BUILD)

# scaling (issue 14): position error at V_low and V_high against minutes of training data for
# the fitted KBM, Vanilla, PINN and PIAug; needs the data of `make models`; resumable (every
# finished point is kept in $(MODELS_BUILD)/scaling). Output in docs/results/scaling.
SCALING_MINUTES ?= 5 15 30 60
SCALING_EPOCHS ?= $(MODELS_EPOCHS)
scaling: $(MS)/extract-train $(MS)/extract-val $(MS)/extract-eval_a
	$(PY) -m piaug_nav study scaling --data $(MODELS_BUILD)/data/train \
	  --val-data $(MODELS_BUILD)/data/val --eval-data $(MODELS_BUILD)/data/eval_a \
	  --minutes $(SCALING_MINUTES) --epochs $(SCALING_EPOCHS) --patience $(MODELS_PATIENCE) \
	  --nproc $(MODELS_NPROC) --work $(MODELS_BUILD)/scaling --out docs/results/scaling
