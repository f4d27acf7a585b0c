# The README's two commands: `make demo` and `make test`.
# Both create .venv when it is missing and install the package into it: `make demo` only what
# it runs (hnbf with the plot and fast extras), `make test` the dev stack (which holds both).
PYTHON ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# One stamp per install: a venv made by `make demo` has only DEMO_STAMP, so `make test` still
# installs dev; installing dev also touches DEMO_STAMP (dev includes plot and fast).
STAMP := $(VENV)/.installed
DEMO_STAMP := $(VENV)/.installed-demo

.PHONY: demo test lint typecheck pytest docs bench fuzz clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[dev]"
	touch $(STAMP) $(DEMO_STAMP)

$(DEMO_STAMP): $(BIN)/python pyproject.toml
	$(BIN)/python -m pip install --quiet -e ".[plot,fast]"
	touch $(DEMO_STAMP)

demo: $(DEMO_STAMP)
	$(BIN)/hnbf demo --out out/demo

lint: $(STAMP)
	$(BIN)/ruff check src tests examples benchmarks
	$(BIN)/ruff format --check src tests examples benchmarks

typecheck: $(STAMP)
	$(BIN)/mypy

pytest: $(STAMP) ros-env
	$(BIN)/python -m pytest

docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict --site-dir out/site

test: lint typecheck pytest docs

# ROS 1 Noetic from Debian packages (docs/ros.md): apt puts rospy and the message packages in
# the system Python's dist-packages. When that Python has the venv's minor version, a .pth file
# appends the folder to the END of the venv's sys.path: rospy imports, and every package of the
# venv still wins over a system copy. Otherwise the .pth is removed and the live ROS tests skip.
.PHONY: ros-env
ROS_DIST_PACKAGES ?= /usr/lib/python3/dist-packages
ROS_SYSTEM_PYTHON ?= /usr/bin/python3
ros-env: $(STAMP)
	@pth="$$($(BIN)/python -c 'import sysconfig; print(sysconfig.get_path("purelib"))')/hnbf-ros-system.pth"; \
	minor='import sys; print("%d.%d" % sys.version_info[:2])'; \
	if [ -d "$(ROS_DIST_PACKAGES)/rospy" ] && [ -x "$(ROS_SYSTEM_PYTHON)" ] \
		&& [ "$$($(ROS_SYSTEM_PYTHON) -c "$$minor")" = "$$($(BIN)/python -c "$$minor")" ]; then \
		echo "$(ROS_DIST_PACKAGES)" > "$$pth"; echo "ros-env: $(ROS_DIST_PACKAGES) appended to the venv's path"; \
	else \
		rm -f "$$pth"; echo "ros-env: no ROS 1 for this Python in $(ROS_DIST_PACKAGES): live ROS tests skip"; \
	fi

bench: $(STAMP)
	$(BIN)/python -m benchmarks --out out/bench

# Coverage-guided fuzzing (issue 11): each target for FUZZ_SECONDS under atheris (the
# optional `fuzz` extra, installed here; without it the random engine runs instead).
# Prints executions and findings per target; reproducers in out/fuzz/<target>.json.
FUZZ_SECONDS ?= 60
FUZZ_TARGETS ?=
FUZZ_STAMP := $(VENV)/.fuzz-installed
$(FUZZ_STAMP): $(STAMP)
	$(BIN)/python -m pip install --quiet -e ".[dev,fuzz]" \
		|| echo "atheris did not install: fuzzing with the random engine instead"
	touch $(FUZZ_STAMP)

fuzz: $(FUZZ_STAMP)
	$(BIN)/python -m tests.fuzz $(FUZZ_TARGETS) --seconds $(FUZZ_SECONDS) --out out/fuzz

clean:
	rm -rf $(VENV) out build dist .mypy_cache .pytest_cache .ruff_cache
