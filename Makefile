# The two commands: `make demo` and `make test`. Both set up .venv on first use.
VENV := .venv
VENV_STAMP := $(VENV)/.msr-venv
IFACE_STAMP := $(VENV)/.msr-interfaces
CORES_STAMP := $(VENV)/.msr-cores
BIN := $(VENV)/bin

.PHONY: demo test test-slow bench soak clean

demo: $(CORES_STAMP)
	$(BIN)/msr-run scenarios/stuck_open.yaml --out runs/demo

test: $(CORES_STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

test-slow: $(CORES_STAMP)
	$(BIN)/python -m pytest -q -m slow

bench: $(CORES_STAMP)
	$(BIN)/msr-bench

soak: $(CORES_STAMP)
	$(BIN)/python tools/soak.py --runs 20

$(VENV_STAMP): pyproject.toml tools/requirements-ros.txt tools/bootstrap.sh
	tools/bootstrap.sh venv
	touch $@

$(IFACE_STAMP): $(VENV_STAMP) $(wildcard msr_interfaces/msg/*.msg) msr_interfaces/CMakeLists.txt msr_interfaces/package.xml
	tools/bootstrap.sh interfaces
	touch $@

# numba compiles the per-step cores into .numba-cache/<hash of their sources>/ once per change (msr_common/jit.py)
$(CORES_STAMP): $(IFACE_STAMP) $(wildcard msr_*/*.py)
	$(BIN)/python -m msr_orchestrator.warm_up
	touch $@

clean:
	rm -rf build runs
