# The stage cell: `make demo` runs the main job, `make test` the whole test suite.
# Both bootstrap what they need: a venv with the pinned requirements, the
# stage_interfaces package built with CMake into the venv, and the stage_cell
# package installed editable. Each set-up step is redone only when its inputs
# change (stamp files under .venv/).

PYTHON ?= python3
VENV := .venv
VPY := $(VENV)/bin/python
BUILD := build
# Where stage_interfaces is installed: the venv (its libraries then sit in <venv>/lib, which the
# rclpy wheels' bootstrapper already puts on LD_LIBRARY_PATH). The set-up test builds into another
# prefix, on a copy of the tree.
IFACE_PREFIX ?= $(CURDIR)/$(VENV)

REQ_HASH := $(shell cat requirements.txt requirements-dev.txt | sha256sum | cut -c1-16)
VENV_STAMP := $(VENV)/.stamp-requirements-$(REQ_HASH)
IFACE_STAMP := $(VENV)/.stamp-interfaces
PKG_STAMP := $(VENV)/.stamp-stage-cell

IFACE_SRCS := stage_interfaces/CMakeLists.txt stage_interfaces/package.xml \
	$(wildcard stage_interfaces/msg/*.msg) $(wildcard stage_interfaces/srv/*.srv) \
	$(wildcard stage_interfaces/action/*.action)
PKG_SRCS := src/stage_cell/setup.py src/stage_cell/package.xml

.PHONY: all setup demo test lint clean prereqs
all: setup

prereqs:
	@scripts/check_prereqs.sh $(PYTHON)

# The venv: recreated from scratch when the pinned requirements change.
$(VENV_STAMP): requirements.txt requirements-dev.txt scripts/repair_cmake_exports.py
	@scripts/check_prereqs.sh $(PYTHON)
	@if [ -d $(VENV) ] && ! ls $(VENV_STAMP) >/dev/null 2>&1; then \
		echo "setup: requirements changed or venv incomplete; recreating $(VENV)"; rm -rf $(VENV) $(BUILD); fi
	@echo "setup: creating $(VENV) with $$($(PYTHON) --version)"
	$(PYTHON) -m venv $(VENV)
	@echo "setup: installing pinned requirements (log: $(VENV)/pip-install.log)"
	@$(VPY) -m pip install --disable-pip-version-check -r requirements.txt > $(VENV)/pip-install.log 2>&1 \
		|| { grep -v "^WARNING: Location" $(VENV)/pip-install.log | tail -n 40; exit 1; }
	@$(VPY) -m pip install --disable-pip-version-check -r requirements-dev.txt >> $(VENV)/pip-install.log 2>&1 \
		|| { grep -v "^WARNING: Location" $(VENV)/pip-install.log | tail -n 40; exit 1; }
	$(VPY) -m pip check >/dev/null || { $(VPY) -m pip check; exit 1; }
	$(VPY) scripts/repair_cmake_exports.py
	@touch $@

# stage_interfaces: plain CMake build installed into the venv prefix.
$(IFACE_STAMP): $(VENV_STAMP) $(IFACE_SRCS)
	@scripts/check_prereqs.sh $(PYTHON)
	@echo "setup: building stage_interfaces"
	@PATH="$(CURDIR)/$(VENV)/bin:$$PATH" AMENT_PREFIX_PATH="$(CURDIR)/$(VENV)" CMAKE_PREFIX_PATH="$(CURDIR)/$(VENV)" \
	  cmake -S stage_interfaces -B $(BUILD)/stage_interfaces -DCMAKE_INSTALL_PREFIX="$(IFACE_PREFIX)" \
	    -DPython3_EXECUTABLE="$(CURDIR)/$(VPY)" -DBUILD_TESTING=OFF > $(BUILD)/stage_interfaces.configure.log 2>&1 \
	  || { tail -n 40 $(BUILD)/stage_interfaces.configure.log; exit 1; }
	@cmake --build $(BUILD)/stage_interfaces -j2 > $(BUILD)/stage_interfaces.build.log 2>&1 \
	  || { tail -n 40 $(BUILD)/stage_interfaces.build.log; exit 1; }
	@cmake --install $(BUILD)/stage_interfaces > $(BUILD)/stage_interfaces.install.log 2>&1 \
	  || { tail -n 40 $(BUILD)/stage_interfaces.install.log; exit 1; }
	@$(VPY) -c "import stage_interfaces.msg" || { echo "error: stage_interfaces built but does not import"; exit 1; }
	@echo "setup: stage_interfaces installed into $(VENV)"
	@touch $@

# stage_cell: editable install, so `stagecell` exists in .venv/bin.
$(PKG_STAMP): $(VENV_STAMP) $(PKG_SRCS)
	@echo "setup: installing src/stage_cell (editable)"
	@$(VPY) -m pip install --disable-pip-version-check --no-deps -e src/stage_cell > $(VENV)/pip-stage-cell.log 2>&1 \
		|| { grep -v "^WARNING: Location" $(VENV)/pip-stage-cell.log | tail -n 40; exit 1; }
	@test -x $(VENV)/bin/stagecell || { echo "error: stagecell entry point was not installed"; exit 1; }
	@touch $@

setup: $(VENV_STAMP) $(IFACE_STAMP) $(PKG_STAMP)

$(BUILD):
	@mkdir -p $(BUILD)
$(IFACE_STAMP): | $(BUILD)

demo: setup
	$(VENV)/bin/stagecell demo

lint: setup
	$(VENV)/bin/ruff check src test scripts

test: setup
	@scripts/run_tests.sh

clean:
	rm -rf $(VENV) $(BUILD) runs
