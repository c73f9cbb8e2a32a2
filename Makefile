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

.PHONY: setup test lint demo lock colcon clean help

help:
	@echo 'make setup  - .venv with pinned wheels, piaug_msgs built, piaug_nav installed'
	@echo 'make test   - set-up if needed, then lint and the whole test suite'
	@echo 'make demo   - set-up if needed, then the main job'
	@echo 'make lock   - re-resolve requirements.txt into requirements.lock'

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

# 3. piaug_nav itself, editable, so node executables and `piaug` land in .venv/bin
$(VENV)/.stamp-package: $(VENV)/.stamp-msgs setup.py setup.cfg
	@echo '[setup] installing piaug_nav (editable)'
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation \
	  -e . 2>&1 | grep -v '^WARNING: Location' || true
	test -x $(VENV)/bin/piaug
	$(PY) -c 'import rclpy, piaug_msgs.msg, piaug_nav'
	touch $@

lint: setup
	$(PY) -m flake8 piaug_nav test tools launch setup.py

# The core tests first, with every ROS package unimportable (test/no_ros), then the ROS ones.
test: setup
	$(PY) -m flake8 piaug_nav test tools launch setup.py
	$(VENV)/bin/lint-imports --no-cache
	$(VENV)/bin/vulture piaug_nav test launch tools/vulture_whitelist.py --min-confidence 60
	PYTHONPATH=$(CURDIR)/test/no_ros$${PYTHONPATH:+:$$PYTHONPATH} $(PY) -m pytest -ra -m 'not ros'
	$(PY) -m pytest -ra -m ros

# The closed-loop figure-8 (Table III), PIAug vs KBM, 4 m and 1 m goals; DEMO_RUNS=3 is the
# paper's protocol (default 1 run each: 6.5 min measured on 2 cores). Output in reports/demo/.
DEMO_RUNS ?= 1
demo: setup
	@DEMO_RUNS=$(DEMO_RUNS) $(PY) -m piaug_nav.tools.demo

lock:
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet -r requirements.txt
	$(PY) tools/lock.py > requirements.lock.tmp && mv requirements.lock.tmp requirements.lock

clean:
	rm -rf $(BUILD) install log

# make models: simulated low-speed training bags and balanced evaluation bags -> extract ->
# fit the KBM -> train Vanilla, PINN, PIAug -> evaluate. Writes models/{kbm,vanilla,pinn,
# piaug}.{pt,md} and docs/results/eval/ (SIMULATED DATA). Sized for 2 CPU cores, < 45 min.
MODELS_BUILD := $(BUILD)/models
MODELS_TRAIN_SEEDS := 1 2 3 4
MODELS_EVAL_SEEDS := 101 102 103 104 105 106
MODELS_SIM_SECONDS := 150
MODELS_EPOCHS := 12
MODELS_NPROC := 2
MODELS_REPORT := docs/results/eval
models_lap = echo "$(1): $$(( $$(date +%s) - $$(cat $(MODELS_BUILD)/start) )) s" \
  | tee -a $(MODELS_BUILD)/timing.txt

.PHONY: models
models: setup
	rm -rf $(MODELS_BUILD) $(addprefix runs/train/,vanilla pinn piaug)
	mkdir -p $(MODELS_BUILD) $(MODELS_REPORT)
	date +%s > $(MODELS_BUILD)/start
	$(PY) -m piaug_nav.core.data.sim_params --out $(MODELS_BUILD)/sim.yaml
	@echo '[models] simulating $(words $(MODELS_TRAIN_SEEDS)) low and $(words $(MODELS_EVAL_SEEDS)) balanced runs of $(MODELS_SIM_SECONDS) s'
	(for s in $(MODELS_TRAIN_SEEDS); do $(PY) -m piaug_nav simulate --quiet --profile low \
	  --seed $$s --duration $(MODELS_SIM_SECONDS) --params $(MODELS_BUILD)/sim.yaml \
	  --out $(MODELS_BUILD)/bags/train || exit 1; done) & p1=$$!; \
	(for s in $(MODELS_EVAL_SEEDS); do $(PY) -m piaug_nav simulate --quiet --profile balanced \
	  --seed $$s --duration $(MODELS_SIM_SECONDS) --params $(MODELS_BUILD)/sim.yaml \
	  --out $(MODELS_BUILD)/bags/eval || exit 1; done) & p2=$$!; wait $$p1 && wait $$p2
	@$(call models_lap,simulate)
	$(PY) -m piaug_nav extract --quiet $(MODELS_BUILD)/bags/train/*.bag \
	  --out $(MODELS_BUILD)/data/train & p1=$$!; \
	$(PY) -m piaug_nav extract --quiet $(MODELS_BUILD)/bags/eval/*.bag \
	  --out $(MODELS_BUILD)/data/eval & p2=$$!; wait $$p1 && wait $$p2
	@$(call models_lap,extract)
	$(PY) -m piaug_nav fit-kbm --data $(MODELS_BUILD)/data/train --out models/kbm.pt
	@$(call models_lap,fit-kbm)
	for m in vanilla pinn piaug; do $(PY) -m piaug_nav train --quiet --method $$m \
	  --data $(MODELS_BUILD)/data/train --epochs $(MODELS_EPOCHS) --nproc $(MODELS_NPROC) \
	  --out models/$$m.pt || exit 1; $(call models_lap,train $$m); done
	$(PY) -m piaug_nav evaluate --quiet --data $(MODELS_BUILD)/data/eval \
	  --models models/kbm.pt models/vanilla.pt models/pinn.pt models/piaug.pt \
	  --out $(MODELS_REPORT)
	@$(call models_lap,evaluate)
	{ echo '# make models: wall time per step (s since start, cumulative)'; echo; \
	  echo '```'; cat $(MODELS_BUILD)/timing.txt; echo '```'; echo; uptime; } \
	  > $(MODELS_REPORT)/make_models_time.md
