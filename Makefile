# The two commands: `make demo` and `make test`. Both set up .venv on first use.
VENV := .venv
VENV_STAMP := $(VENV)/.msr-venv
IFACE_STAMP := $(VENV)/.msr-interfaces
BIN := $(VENV)/bin

.PHONY: demo test test-slow lint bench soak table1 clean

demo: $(IFACE_STAMP)
	$(BIN)/msr-run scenarios/stuck_open.yaml --out runs/demo

test: $(IFACE_STAMP)
	$(BIN)/ruff check .
	$(BIN)/python -m pytest -q

test-slow: $(IFACE_STAMP)
	$(BIN)/python -m pytest -q -m slow

bench: $(IFACE_STAMP)
	$(BIN)/msr-bench

soak: $(IFACE_STAMP)
	$(BIN)/python tools/soak.py --runs 20

$(VENV_STAMP): pyproject.toml tools/requirements-ros.txt tools/bootstrap.sh
	tools/bootstrap.sh venv
	touch $@

$(IFACE_STAMP): $(VENV_STAMP) $(wildcard msr_interfaces/msg/*.msg) msr_interfaces/CMakeLists.txt msr_interfaces/package.xml
	tools/bootstrap.sh interfaces
	touch $@

clean:
	rm -rf build runs
