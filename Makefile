# Two commands for a newcomer on Debian 12: `make demo` and `make test`.
# Both install what they need (Debian packages incl. YADE, the project's venv) and are idempotent.

SHELL := /bin/bash
.DEFAULT_GOAL := help

SYSTEM_PYTHON := /usr/bin/python3.11
VENV          := .venv
PY            := $(VENV)/bin/python
# YADE and the Python it runs on; the rest of Debian's scientific stack YADE's scripts import;
# chromium renders the HTML report headless in its test (tests/test_report.py).
APT_PACKAGES  := yade python3.11 python3-venv python3-numpy python3-scipy python3-pandas chromium
SUDO          := $(shell [ "$$(id -u)" = 0 ] || echo sudo)

.PHONY: help system-deps venv lint test test-fast test-yade demo clean

help:
	@echo "make demo   - set up everything and run the showcase (outputs in runs/demo/)"
	@echo "make test   - set up everything and run the whole test suite"
	@echo "make test-fast / test-yade - only the pure-Python tests / only the YADE tests; make lint - ruff alone"
	@echo "make bench  - disintegration schemes: quasi-static default vs the thesis's real-time scheme (docs/validation/schemes.csv)"
	@echo "make report RUN=runs/<name> - HTML report of a run folder (RUN=\"runs/a runs/b\": one comparison report in runs/a)"
	@echo "make bench-analysis - thesis-scale pore-analysis benchmark + voxel-size convergence (docs/validation/analysis.md)"
	@echo "make bench-compaction - default vs thesis compaction schedule (docs/validation/compaction_bench.csv)"
	@echo "make bench-end-to-end - thesis-scale loose fill to a confirmed swelling maximum, baseline vs current defaults (docs/validation/end_to_end.csv)"
	@echo "make bench-speed-scan - quasi-static numerics candidates against the baseline on a 0.1-scale tablet (docs/validation/speed_scan.csv)"
	@echo "make bench-eta - how far off the logs' ETA was on the finished runs (seconds)"
	@echo "make bench-stop-rule - when other stop rules would have ended the finished runs, and whether early (seconds)"
	@echo "make bench-pore-cells - pore cells of the validation compacts: Delaunay of the centres vs the regular triangulation (seconds)"
	@echo "make bench-minor-step - macro-step bound of the fast-swelling disintegrant particles (docs/validation/minor_step.csv)"
	@echo "make bench-step-call - a relaxation chunk by O.run(n, True) against n O.step() calls, three tablet sizes (~15 min)"
	@echo "make bench-compaction-scale / bench-disintegration-scale - compaction / disintegration cost (and memory) at thesis scale"
	@echo "make validate-compaction / validate-disintegration - Table 5.3 formulations against the thesis (docs/validation.md)"
	@echo "make validate-ccs-trend - the disintegrant-trend decomposition, one ingredient at a time (docs/validation.md)"
	@echo "make validate-break-up - the wet-bond model: break-up study, convergence and cost (docs/validation.md)"
	@echo "make validate-z-calibration - z fitted to the penetration curves on our compacts, against Table 6.4"
	@echo "make validate - the pure-model part of docs/validation.md; validate-schemes - its schemes section from finished bench runs"
	@echo "make doe-tiny - 2 x 2 tiny DoE on a local Dask cluster; doe-thesis - the thesis DoE (days here)"

# Debian packages: installed only when one is missing (apt-get update first, as on a fresh machine).
system-deps:
	@missing=""; for p in $(APT_PACKAGES); do \
	  dpkg-query -W -f='$${Status}' $$p 2>/dev/null | grep -q "install ok installed" || missing="$$missing $$p"; \
	done; \
	if [ -n "$$missing" ]; then \
	  echo "== installing Debian packages:$$missing"; \
	  $(SUDO) apt-get update && DEBIAN_FRONTEND=noninteractive $(SUDO) apt-get install -y $$missing; \
	fi

# The project's venv: isolated from Debian's site-packages (numba/numpy there clash with porespy),
# exact pins from requirements.lock, the project installed editable. Rebuilt only when the pins change.
$(VENV)/.installed: requirements.lock pyproject.toml | system-deps
	@echo "== creating $(VENV) on $(SYSTEM_PYTHON)"
	@rm -rf $(VENV)
	$(SYSTEM_PYTHON) -m venv $(VENV)
	$(PY) -m pip install --disable-pip-version-check -q -r requirements.lock
	$(PY) -m pip install --disable-pip-version-check -q --no-deps -e .
	@touch $@

venv: $(VENV)/.installed

test: venv lint
	REQUIRE_ALL=1 $(PY) -m pytest

# ruff (pyproject.toml [tool.ruff]): style, unused names, import order; part of make test
lint: venv
	$(PY) -m ruff check .

test-fast: venv
	$(PY) -m pytest -m "not yade"

test-yade: venv
	REQUIRE_ALL=1 $(PY) -m pytest -m yade

# The showcase of the pure models (seconds), then the pipeline: compact a small PH101/CCS tablet,
# disintegrate it with the chapter-6 front to the swelling maximum, report (runs/demo/disintegrate/report.html).
demo: venv
	$(PY) -m campaigns.model_showcase --out runs/demo/models
	$(PY) -m campaigns.demo --out runs/demo

clean:
	rm -rf $(VENV) .pytest_cache

.PHONY: validate
# Pure-model validation (seconds): closed-form swelling capacity vs Table 4.2, z regressions vs Tables 6.4/6.5.
validate: venv
	$(PY) -m campaigns.validation foundation

.PHONY: bench-compaction
# Benchmark (not a test, ~1.5 h; a matching finished thesis-schedule run is reused): default vs thesis compaction schedule on the same 400-sphere packing.
bench-compaction: venv
	$(PY) -m benchmarks.compaction

.PHONY: bench-compaction-scale
# Benchmark (~10 min per formulation): default compaction of each Table 5.3 formulation at thesis scale on 2 threads.
bench-compaction-scale: venv
	$(PY) -m benchmarks.compaction_scale $(if $(ONLY),--only $(ONLY))

.PHONY: bench-disintegration-scale
# Benchmark (a few minutes): disintegration cost and peak memory at thesis scale beside the reduced validation scale.
bench-disintegration-scale: venv
	$(PY) -m benchmarks.disintegration_scale

.PHONY: bench-end-to-end
# Benchmark (~75 min per formulation and variant here; resumable): thesis-scale loose fill -> confirmed swelling maximum,
# the frozen baseline numerics against the current defaults (docs/validation/end_to_end.csv). FORM=PH101_CCS5 runs one.
bench-end-to-end: venv
	$(PY) -m benchmarks.end_to_end $(if $(FORM),--formulation $(FORM))

.PHONY: bench-speed-scan
# Benchmark (~1-2 h; resumable): quasi-static numerics candidates against the baseline on one 0.1-scale PH101 + 5 % CCS
# tablet, model front to the stop rule (docs/validation/speed_scan.csv).
bench-speed-scan: venv
	$(PY) -m benchmarks.speed_scan

# docs/reliability.md: hostile inputs through every entry point, measured (about two minutes)
.PHONY: reliability
reliability: venv
	$(PY) -m benchmarks.reliability

.PHONY: bench-eta
# Benchmark (seconds, no simulation): the ETA of every finished run's log against the time it really still took.
bench-eta: venv
	$(PY) -m benchmarks.eta_accuracy

.PHONY: bench-stop-rule
# Benchmark (seconds, no simulation): stop-rule variants replayed over every finished stop = "max" run under runs/.
bench-stop-rule: venv
	$(PY) -m benchmarks.stop_rule

.PHONY: bench-pore-cells
# Measurement (seconds per compact): pore cells of the validation compacts, Delaunay of the centres vs PFV's regular
# triangulation (docs/validation/pore_cells_triangulation.csv).
bench-pore-cells: venv
	$(PY) -m benchmarks.pore_cells_regular

.PHONY: bench-step-call
# Benchmark (~15 min, mostly the 0.33-scale compaction; FULL=1 adds thesis scale): the cost of YADE's O.run wait
# against O.step on the relaxation's chunks (docs/validation/step_call.csv).
bench-step-call: venv
	$(PY) -m benchmarks.step_call $(if $(FULL),--full)

.PHONY: bench-minor-step
# Benchmark (~15 min): macro-step bound of the fast-swelling CCS particles (docs/validation/minor_step.csv).
bench-minor-step: venv
	$(PY) -m benchmarks.minor_step

.PHONY: validate-compaction
# DEM=thesis (default): the thesis's Luding parameters; DEM=calibrated: the set fitted to Table 5.8 inside the tablet
# (its own section, compaction_calibrated; reduced scale + PH101 15 % and PH101 + 8 % CCS at thesis scale).
DEM ?= thesis
# Compaction validation (~30-60 min on 2 cores): Table 5.3 formulations at reduced scale + PH101 15 % at thesis scale.
validate-compaction: venv
	$(PY) -m campaigns.validation compaction --dem-params $(DEM)

.PHONY: validate-disintegration
# Disintegration validation (hours: 13 runs of 3,000-11,000 spheres to the swelling maximum; resumable, reuses
# finished runs): needs the compacts of validate-compaction (with the same DEM=). ONLY=<substring> runs a subset.
# DEM=calibrated: the re-run of issue 20 part 2 on the calibrated compacts with the flow cell's sample holder
# (14 runs, a day or more here; JOBS=2 runs two reduced-scale runs at a time; REPORT=1 only writes the section).
validate-disintegration: venv
ifeq ($(DEM),calibrated)
	$(PY) -m campaigns.disintegration_calibrated $(if $(REPORT),report,run) $(if $(ONLY),--only $(ONLY)) $(if $(JOBS),--jobs $(JOBS))
else
	$(PY) -m campaigns.validation disintegration $(if $(ONLY),--only $(ONLY))
endif

.PHONY: validate-ccs-trend
# The disintegrant-trend decomposition (issue 20; days here: 22 runs of 220-1,250 spheres, two in the thesis's real
# time; resumable, reuses finished runs, one job at a time unless JOBS=2). ONLY=<substring> runs a subset;
# REPORT=1 only writes the section from the finished runs.
validate-ccs-trend: venv
	$(PY) -m campaigns.ccs_trend $(if $(REPORT),report,run) $(if $(ONLY),--only $(ONLY)) $(if $(JOBS),--jobs $(JOBS))

.PHONY: validate-break-up
# The break-up study (issue 22): the wet-bond model on the six validation formulations at 0.1 scale under three
# assumed settings, and its convergence and cost on a 300-sphere tablet (hours here; resumable, reuses finished
# runs). ONLY=<substring> runs a subset; REPORT=1 only writes the section from the finished runs.
validate-break-up: venv
	$(PY) -m campaigns.break_up $(if $(REPORT),report,run) $(if $(ONLY),--only $(ONLY))

.PHONY: validate-z-calibration
# z of the chapter-6 front calibrated to the Table 5.6 curves on the finished compacts, against Table 6.4 (seconds)
validate-z-calibration: venv
	$(PY) -m campaigns.z_calibration

.PHONY: doe-tiny doe-thesis
# Virtual DoE (docs/doe.md). doe-tiny: 2 x 2 tiny tablets on a two-worker Dask local cluster, a few minutes.
doe-tiny: venv
	$(PY) -m doe run params/doe/tiny.toml --backend dask --workers 2 --out runs/doe_tiny

# The thesis DoE of Table 6.3 at thesis scale -> Figure 6.10. LONG: days on this 2-core machine (12 points,
# each 1-4 compactions of ~10-15 min and a disintegration of hours); resumable. On a cluster use
# `python -m doe run params/doe/thesis.toml --scheduler tcp://HOST:8786` (docs/doe.md).
doe-thesis: venv
	$(PY) -m doe run params/doe/thesis.toml --backend dask --workers 2 --out runs/doe_thesis

.PHONY: report
# HTML report of disintegration (or compaction) run folders: analysis tables and figures in <run>/analysis/,
# <run>/report.html that opens from disk. RUN="runs/a runs/b" -> one comparison report in runs/a.
report: venv
	@test -n "$(RUN)" || { echo 'usage: make report RUN=runs/<name>   (or RUN="runs/a runs/b")'; exit 2; }
	$(PY) -m analysis.report $(RUN)

.PHONY: bench-analysis
# Benchmark (not a test, a few minutes): full pore analysis + report of a synthetic thesis-scale run
# (~11,000 spheres) at the default voxel size, wall time and peak memory; then the voxel-size convergence check.
bench-analysis: venv
	$(PY) -m benchmarks.analysis

.PHONY: bench validate-schemes
# Benchmark (not a test, ~1-2 h): the quasi-static scheme, its convergence runs and the thesis's real-time scheme
# at three update intervals over the same physical time on one small compact; then the validation section.
bench: venv
	$(PY) -m benchmarks.schemes
	$(PY) -m campaigns.validation schemes

validate-schemes: venv
	$(PY) -m campaigns.validation schemes
