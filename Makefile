# vio-cli: user targets. `make help` lists them.
PYTHON ?= python3
VIO ?= vio

.PHONY: help install test bench

help:
	@echo "make install   install vio-cli (editable) with test extras"
	@echo "make test      run the test suite"
	@echo "make bench     run the benchmarks (speed figures, printed side by side with their references)"

install:
	$(PYTHON) -m pip install --quiet --disable-pip-version-check -e '.[test]'

test:
	$(PYTHON) -m pytest tests

bench:
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PYTHON) $$b || exit 1; done
