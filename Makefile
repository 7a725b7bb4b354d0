# aslam — two commands do everything on a fresh machine: `make demo` and `make test`.
SHELL := /bin/bash
ACTIVATE := source scripts/activate.sh
PYTEST_ARGS ?=

.PHONY: setup demo test lint bench clean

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

clean:
	rm -rf build install log
