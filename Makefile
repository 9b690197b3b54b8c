# Two commands do all the set-up on a fresh clone (Python 3.11, 3.12 or 3.13 and make needed):
#   make reports [PROFILE=smoke|class|full]   regenerate every table and figure with papermill
#   make student [STUDENT_PROFILE=full] the handout: student copies of the notebooks, in build/student/
#   make lab-pack / lab-unpack PACK=F   a trained run in one zip, made by the teacher, unpacked by students
#   make grade [NB=build/student]       the score table of filled-in, executed student copies
#   make test                           run the test suite
# TORCH=cpu (with either) installs torch's CPU build instead of PyPI's CUDA build.
# Without make, the same set-up: python -m pedphone_lib setup [--torch cpu].
PYTHON ?=
TORCH ?= default
PROFILE ?= full
SEED ?= 0
VENV := .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.setup-stamp
# Tried in this order when PYTHON is not given and $(VENV) does not exist yet.
PYTHON_CANDIDATES := python3 python3.13 python3.12 python3.11
# Exits 0 on a supported Python (pedphone_lib/install.py: SUPPORTED_PYTHONS); any Python can run it.
PY_OK := 'import sys; sys.exit(not ((3, 11) <= sys.version_info[:2] <= (3, 13)))'

SEEDS ?= 0 1 2

.PHONY: setup reports seeds test lab student grade lab-pack lab-unpack benchmarks clean-work FORCE

# Set-up is `python -m pedphone_lib setup` (pedphone_lib/install.py), run by $(PYTHON) if given,
# else by the environment's own python, else by the first supported candidate. make skips it
# while the stamp is newer than both lock files and pyproject.toml and TORCH is unchanged.
ifneq ($(shell sed -n 's/^torch=//p' $(STAMP) 2>/dev/null),$(TORCH))
$(STAMP): FORCE
endif
$(STAMP): environment.lock environment-landmarks.lock pyproject.toml
	@if [ -n "$(PYTHON)" ]; then try="$(PYTHON)"; elif [ -x $(PY) ]; then try=$(PY); \
	else try="$(PYTHON_CANDIDATES)"; fi; \
	py=; for p in $$try; do if $$p -c $(PY_OK) >/dev/null 2>&1; then py=$$p; break; fi; done; \
	if [ -z "$$py" ]; then \
	  echo "error: pedphone needs Python 3.11, 3.12 or 3.13; none of these is one:" >&2; \
	  for p in $$try; do echo "  $$p: $$($$p --version 2>&1 | head -n 1)" >&2; done; \
	  echo "Install one (python.org, or your system's packages), or name it: make test PYTHON=/path/to/python3.12" >&2; \
	  exit 1; \
	fi; \
	$$py -m pedphone_lib setup --venv $(VENV) --torch $(TORCH)

setup: $(STAMP)

reports: $(STAMP)
	$(PY) -m pedphone_lib reproduce --profile $(PROFILE) --seed $(SEED) $(if $(THREADS),--threads $(THREADS))

# One run per seed (reports/seeds/s<N>/), then the paper's claims judged over them.
seeds: $(STAMP)
	$(PY) -m pedphone_lib seeds --profile $(PROFILE) --seeds $(SEEDS) $(if $(THREADS),--threads $(THREADS))

test: $(STAMP)
	$(PY) -m pytest -q

# Student copies (pedphone_lib/student/): the lab profile, nbgrader's stubs for the solutions,
# empty predictions, checks that do not print the expected outcome, and a README.md. A copy
# changed since it was written (a student's work) stops it (nothing written) unless OVERWRITE=1.
STUDENT_PROFILE ?= class
student: $(STAMP)
	$(PY) -m pedphone_lib student --out build/student --profile $(STUDENT_PROFILE) $(if $(OVERWRITE),--overwrite)

# A lab pack (pedphone_lib/labpack.py): a run's trained networks, stage files and data in one
# zip. The teacher runs `make reports PROFILE=full`, then `make lab-pack`; each student machine
# runs `make lab-unpack PACK=...` (every file checked before any is placed), and the notebooks
# then skip the training. OVERWRITE=1 replaces an existing pack / differing data files.
PACK ?= build/lab-pack-$(PROFILE)-s$(SEED).zip
lab-pack: $(STAMP)
	$(PY) -m pedphone_lib lab-pack --profile $(PROFILE) --seed $(SEED) --out $(PACK) $(if $(OVERWRITE),--overwrite)

lab-unpack: $(STAMP)
	$(PY) -m pedphone_lib lab-unpack $(PACK) $(if $(OVERWRITE),--overwrite)

# The predictions and answers of filled-in, executed copies (a notebook or a folder of them).
NB ?= build/student
grade: $(STAMP)
	$(PY) -m pedphone_lib grade $(NB)

# The project's JupyterLab settings (jupyterlab/overrides.json: no news pop-up) become the
# environment's defaults; settings a user changes in JupyterLab still win.
lab: $(STAMP)
	$(PY) -m pedphone_lib.labsettings
	$(VENV)/bin/jupyter lab notebooks/

benchmarks: $(STAMP)
	for b in benchmarks/*.py; do echo "== $$b"; $(PY) $$b --profile $(PROFILE) || exit 1; done

clean-work:
	rm -rf data/work data/synthetic

FORCE:
