# Causeway — the two commands of the README are `make demo` and `make test`; both bootstrap
# what they need (`make setup`), and a second run reinstalls nothing.
SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
STAMPS := .stamps
ROS_SOURCES := $(shell find -L ros2_ws/src -path '*/__pycache__' -prune -o \( -name package.xml -o -name setup.py -o -name setup.cfg -o -name CMakeLists.txt -o -name '*.msg' -o -name '*.srv' \) -print 2>/dev/null)

.PHONY: setup test test-fast demo doctor clean

setup: $(STAMPS)/workspace

$(STAMPS)/venv: requirements/lock.txt .python-version scripts/bootstrap_venv.sh causeway_core/pyproject.toml
	scripts/bootstrap_venv.sh
	@mkdir -p $(STAMPS) && touch $@

$(STAMPS)/workspace: $(STAMPS)/venv scripts/build_ws.sh $(ROS_SOURCES)
	scripts/build_ws.sh
	@touch $@

# The whole suite: unit, integration (real DDS between processes), end-to-end sim, colcon tests.
test: setup
	scripts/run_tests.sh

# Everything but the tiers marked slow or e2e (for a quick local loop).
test-fast: setup
	scripts/run_tests.sh -m "not slow and not e2e"

demo: setup
	scripts/run_demo.sh

doctor: setup
	source scripts/env.sh && causeway doctor

clean:
	rm -rf $(STAMPS) ros2_ws/build ros2_ws/install ros2_ws/log
