# spinn-emu: two commands from a fresh clone, `make demo` and `make test`.
PYTHON ?= python3.11
VENV   := .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed

# Numba's on-disk cache lives in the project, so a second run does not recompile.
# One directory per state of the sources: numba checks only the file of a cached
# function, not those of the functions it calls (a batch call would keep running a
# kernel that was since changed).
SRC_HASH := $(shell cat $$(find spinn_emu -name '*.py' | LC_ALL=C sort) 2>/dev/null | sha1sum | cut -c1-12)
export NUMBA_CACHE_DIR := $(CURDIR)/.numba_cache/$(SRC_HASH)

.PHONY: demo test bench bench-spynnaker emu clean

$(STAMP): pyproject.toml
	@command -v $(PYTHON) >/dev/null 2>&1 || { echo "make: $(PYTHON) not found (Python 3.11 is required)"; exit 1; }
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install -q --upgrade pip
	$(PY) -m pip install -q -e ".[test,plot,pynn]" --config-settings editable_mode=compat
	@touch $(STAMP)

# Unmodified sPyNNaker 1!7.4.1 (tests/spynnaker) pins its own numpy and PyNN: a venv of its own,
# with NEST for the same scripts' reference rates (pyNN.nest).
SPY_VENV  := .venv-spynnaker
SPY_STAMP := $(SPY_VENV)/.installed

$(SPY_STAMP):
	@test -x $(SPY_VENV)/bin/python || $(PYTHON) -m venv $(SPY_VENV)
	$(SPY_VENV)/bin/python -m pip install -q --upgrade pip
	$(SPY_VENV)/bin/python -m pip install -q "sPyNNaker==1!7.4.1" "nest-simulator==3.10.0" "numpy<2.3"
	@touch $(SPY_STAMP)

demo: $(STAMP)
	$(PY) -m lsm_app.demo

# Unit tests first: they compile every numba kernel into .numba_cache, so the
# board processes of the later tests load them instead of compiling them.
# The board and interop tests run twice: with the default workers, then with one
# chip per worker process (--workers 4).
test: $(STAMP) $(SPY_STAMP)
	$(PY) -m spinn_emu golden-check
	$(PY) -m pytest -q -rs tests/spinn_emu tests/host_tools tests/lsm_app tests/board tests/interop
	SPINN_EMU_TEST_WORKERS=4 $(PY) -m pytest -q -rs tests/board tests/interop
	SPINN_EMU_SPYNNAKER_PYTHON=$(CURDIR)/$(SPY_VENV)/bin/python $(PY) -m pytest -q -rs tests/spynnaker
	SPINN_EMU_NEST_PYTHON=$(CURDIR)/$(SPY_VENV)/bin/python $(PY) -m pytest -q -rs tests/pynn

# The reference simulators live in a venv of their own, so make test never installs them.
BENCH_VENV  := .venv-bench
BENCH_STAMP := $(BENCH_VENV)/.installed

$(BENCH_STAMP):
	@test -x $(BENCH_VENV)/bin/python || $(PYTHON) -m venv $(BENCH_VENV)
	$(BENCH_VENV)/bin/python -m pip install -q --upgrade pip
	$(BENCH_VENV)/bin/python -m pip install -q "nest-simulator==3.10.0" "brian2==2.9.0" "numpy<2.3" cython
	@touch $(BENCH_STAMP)

bench: $(STAMP) $(BENCH_STAMP)
	$(PY) -m spinn_emu.bench --ref-python $(BENCH_VENV)/bin/python

# Wall time of the tests/spynnaker scripts on the board and in sPyNNaker's virtual-board
# mode (the table in docs/spynnaker.md).
bench-spynnaker: $(STAMP) $(SPY_STAMP)
	$(PY) -m tests.spynnaker.measure --python $(CURDIR)/$(SPY_VENV)/bin/python --repeats 3

emu: $(STAMP)
	$(VENV)/bin/spinn_emu boot --board spinn3

clean:
	rm -rf $(VENV) $(BENCH_VENV) $(SPY_VENV) .numba_cache .pytest_cache
