# Two commands set everything up: `make demo` and `make test`. Each bootstraps .venv itself.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
# The Makefile pins torch first: where the machine provides a CPU wheel of this release
# (this project's machines do), pip takes it instead of a multi-GB CUDA build.
TORCH_VERSION ?= 2.13.0

.PHONY: demo test test-fast tutorials typecheck bench docs lint clean

$(VENV)/.installed: pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet "torch==$(TORCH_VERSION)"
	$(PY) -m pip install --quiet -e ".[dev,ray]"
	touch $@

demo: $(VENV)/.installed
	$(VENV)/bin/ccgp collect configs/collect/linear.yaml --set label=swept --set samples=2000 --out runs/demo/data
	$(PY) -m train configs/train/exact_rbf.yaml --data runs/demo/data --out runs/demo/model
	$(PY) -m plan configs/plan/ccgp_rrt.yaml --checkpoint runs/demo/model --out runs/demo/plan
	$(PY) -m plan configs/plan/ccgp_risk.yaml --checkpoint runs/demo/model --out runs/demo/plan_risk
	@echo "demo done: open runs/demo/plan/plan.png and runs/demo/plan_risk/plan.png, or view a recording with '$(VENV)/bin/rerun runs/demo/plan/plan.rrd'"

# The whole suite but the tutorials, on two workers (each test file on one of them).
test: $(VENV)/.installed
	$(PY) -m pytest -n 2 --dist loadfile

# The tests that start no subprocess, process pool or Ray: under a minute.
test-fast: $(VENV)/.installed
	$(PY) -m pytest -n 2 --dist loadfile -m "not slow and not tutorial"

# Every command of the tutorial pages, against what the pages show (minutes; CI runs it).
tutorials: $(VENV)/.installed
	$(PY) -m pytest -m tutorial -p no:xdist -v

typecheck: $(VENV)/.installed
	$(VENV)/bin/mypy ccgp_torch

bench: $(VENV)/.installed
	$(PY) -m pip install --quiet -e ".[paper]"
	$(PY) benchmarks/edge_eval.py --paper-stack
	$(PY) benchmarks/validator_soundness.py
	$(PY) benchmarks/model_quality.py
	$(PY) benchmarks/planning.py
	$(PY) benchmarks/shared_machine.py
	$(PY) benchmarks/train.py
	$(PY) benchmarks/collect.py

# The config reference regenerated from the schemas, then the site built strictly into site/.
docs: $(VENV)/.installed
	$(PY) -m ccgp_torch.docs docs/config.md
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

lint: $(VENV)/.installed
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

clean:
	rm -rf runs
