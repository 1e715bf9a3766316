# Two commands set everything up on a fresh machine:
#   make run   - create .venv (if missing), install the pinned versions, run the main job
#   make test  - the same bootstrap, then the whole test suite (the docs site built among it)
#   make docs  - the documentation site, strict, into site/
# Neither needs root or a Fortran compiler: escnn's dependency py3nj builds from Fortran source,
# so where no gfortran is on PATH escnn is installed without it (escnn then computes its
# Clebsch-Gordan coefficients numerically; every feature of torchsym works the same).
# ESCNN_PY3NJ=yes|no overrides the detection.
PYTHON ?= python3
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed
EXTRAS := dev,plot,envs,docs,ray
ESCNN_PY3NJ ?= $(if $(shell command -v gfortran 2>/dev/null),yes,no)
# escnn's own dependencies but py3nj (escnn 1.0.11's metadata; versions from constraints.txt)
ESCNN_DEPS := lie_learn pymanopt autograd joblib scipy

.PHONY: run test bench docs venv clean

$(STAMP): pyproject.toml constraints.txt
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	# torch first and alone: pip then takes the CPU build on disk, not a multi-GB CUDA build.
	$(PY) -m pip install --quiet -c constraints.txt torch
	$(PY) -m pip install --quiet -c constraints.txt -e ".[$(EXTRAS)]"
ifeq ($(ESCNN_PY3NJ),yes)
	$(PY) -m pip install --quiet -c constraints.txt -e ".[$(EXTRAS),escnn]"
else
	@echo "no Fortran compiler found: installing escnn without py3nj (numerical Clebsch-Gordan)"
	$(PY) -m pip install --quiet -c constraints.txt $(ESCNN_DEPS)
	$(PY) -m pip install --quiet -c constraints.txt --no-deps --no-warn-conflicts escnn
endif
	$(PY) -c "import torch, sys; v = torch.__version__.split('+')[0]; sys.exit(0 if v == '2.13.0' else 'pip replaced torch: ' + v)"
	$(PY) -c "import escnn.group"
	@echo "$(ESCNN_PY3NJ)" > $(VENV)/.py3nj
	@touch $(STAMP)

venv: $(STAMP)

run: $(STAMP)
	$(VENV)/bin/torchsym discover

test: $(STAMP)
	$(PY) -m pytest -q

# the documentation site in strict mode (a broken link or reference fails): site/
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict

bench: $(STAMP)
	$(PY) benchmarks/discovery_speed.py

clean:
	rm -rf $(VENV) build *.egg-info
