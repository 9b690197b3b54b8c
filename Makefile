# Two commands do all the set-up on a fresh clone (only Python 3.11 and make needed):
#   make reports [PROFILE=smoke|full]   regenerate every table and figure with papermill
#   make test                           run the test suite
PYTHON ?= python3.11
PROFILE ?= full
SEED ?= 0
VENV := .venv
PY := $(VENV)/bin/python
KERNEL := pedphone
STAMP := $(VENV)/.setup-stamp

SEEDS ?= 0 1 2

.PHONY: setup reports seeds test lab benchmarks clean-work

# Re-running set-up when the lock file and package metadata are unchanged is a no-op.
$(STAMP): environment.lock pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --disable-pip-version-check -r environment.lock
	$(PY) -m pip install --quiet --disable-pip-version-check --no-deps --no-build-isolation -e .
	$(PY) -m ipykernel install --sys-prefix --name $(KERNEL) --display-name "Python (pedphone)" >/dev/null
	touch $(STAMP)

setup: $(STAMP)

reports: $(STAMP)
	$(PY) -m pedphone_lib reproduce --profile $(PROFILE) --seed $(SEED)

# One run per seed (reports/seeds/s<N>/), then the paper's claims judged over them.
seeds: $(STAMP)
	$(PY) -m pedphone_lib seeds --profile $(PROFILE) --seeds $(SEEDS)

test: $(STAMP)
	$(PY) -m pytest -q

lab: $(STAMP)
	$(VENV)/bin/jupyter lab notebooks/

benchmarks: $(STAMP)
	for b in benchmarks/*.py; do echo "== $$b"; $(PY) $$b --profile $(PROFILE) || exit 1; done

clean-work:
	rm -rf data/work data/synthetic
