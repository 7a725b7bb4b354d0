# aslam — two commands do everything on a fresh machine: `make demo` and `make test`.
SHELL := /bin/bash
ACTIVATE := source scripts/activate.sh
PYTEST_ARGS ?=

.PHONY: setup demo test lint bench bench-explore clean

setup:
	bash scripts/setup.sh

demo: setup
	$(ACTIVATE) && install/aslam_bringup/lib/aslam_bringup/demo $(DEMO_ARGS)

test: setup
	$(ACTIVATE) && bash scripts/run_tests.sh $(PYTEST_ARGS)

lint: setup
	$(ACTIVATE) && ruff check .

bench: setup
	$(ACTIVATE) && bash scripts/run_bench.sh

# the standard exploration suite through the sweep (BENCH_ARGS=--smoke for the quick one)
bench-explore: setup
	$(ACTIVATE) && python bench/bench_explore.py $(BENCH_ARGS)

clean:
	rm -rf build install log
