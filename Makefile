PYTHON ?= $(shell command -v python3.11 || command -v python3)
MODE ?= quick
WHAT ?= calibration
ARGS ?=

.PHONY: help bootstrap reproduce book student test test-slow test-kernels test-packaging test-browser lab bench pretrain
.DEFAULT_GOAL := help

help:
	@echo "uanb targets:"
	@echo "  make bootstrap                            create .venv from environment.txt (no-op when up to date)"
	@echo "  make reproduce [MODE=quick|paper]         execute the notebooks, write figures/<mode>/"
	@echo "  make book [STUDENT=1]                     the executed notebooks as a static site, book/_build/"
	@echo "  make student                              write the student editions (nbgrader) to student/"
	@echo "  make test                                 fast tests + notebooks through nbval"
	@echo "  make test-slow                            heavier tests marked slow"
	@echo "  make test-kernels                         notebooks and key numbers under other CPU kernel paths"
	@echo "  make test-packaging                       build the wheel, install it into fresh environments"
	@echo "  make test-browser                         every notebook in JupyterLab, driven by Chromium (apt)"
	@echo "  make lab                                  register the uanb kernel and start JupyterLab"
	@echo "  make bench [WHAT=calibration] [ARGS=...]  run a benchmark (python -m uanb.bench)"
	@echo "  make pretrain [ARGS=...]                  retrain a committed head, ARGS='--name NAME' (hours on CPU)"

bootstrap:
	$(PYTHON) -m uanb bootstrap

reproduce: bootstrap
	.venv/bin/python -m uanb reproduce --mode $(MODE)

book: bootstrap
	.venv/bin/python -m uanb book $(if $(STUDENT),--student,)

student: bootstrap
	.venv/bin/python -m uanb student

test: bootstrap
	.venv/bin/python -m uanb test

test-slow: bootstrap
	.venv/bin/python -m uanb test --slow

test-kernels: bootstrap
	.venv/bin/python -m uanb test --kernel-paths

test-packaging: bootstrap
	.venv/bin/python -m uanb test --packaging

test-browser: bootstrap
	.venv/bin/python -m uanb test --browser

lab: bootstrap
	.venv/bin/python -m uanb lab

bench: bootstrap
	.venv/bin/python -m uanb bench $(WHAT) $(ARGS)

pretrain: bootstrap
	.venv/bin/python -m uanb pretrain $(ARGS)
