# Two entry points on a fresh machine: `make demo` (the main job) and `make test`.
VENV ?= .venv
PY := $(VENV)/bin/python
STAMP := $(VENV)/.installed-stamp
OUT ?= out

.PHONY: demo test test-all lint docs results bench clean system-deps

$(STAMP): pyproject.toml
	python3 -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test,scale]'
	# the simulator's compiled loop, compiled once into its cache (twin/sim/kernel.py)
	$(PY) -c 'from twin.sim.simulator import compile_kernel; compile_kernel()'
	touch $(STAMP)

# `twin up` without a terminal: a generated 240 s field log (stick-slip, then a formation
# change) replayed at 10x through router, twin, alerts and recorder; prints where the
# recording and the diagnosis report are (the generated log is reused on the next run).
DEMO_RATE ?= 10

demo: $(STAMP)
	mkdir -p $(OUT)
	$(VENV)/bin/twin up --out $(OUT) --rate $(DEMO_RATE) --lines
	$(VENV)/bin/twin simulate twin/data/rigs/field-5200m.yaml \
	  --model twin/data/models/field-model1.yaml --srpm 120 --wob 244.2e3 --duration 60 \
	  --start rest --plot $(OUT)/field-stick-slip.png --out $(OUT)/field-stick-slip.mcap

# Headless Chromium renders the diagnosis report in tests/diagnose (Debian package; root).
system-deps:
	command -v chromium >/dev/null || (apt-get update -qq && apt-get install -y -qq chromium)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .

# The docs site (mkdocs.yml, docs/), built strictly: a broken link or include fails.
SITE ?= site
docs: $(STAMP)
	NO_MKDOCS_2_WARNING=1 $(VENV)/bin/mkdocs build --strict --site-dir $(SITE)

# CI and `make test` leave out the extra-seed acceptance runs marked slow. `make test` runs
# one pytest worker per core (pytest-xdist): many tests wait on subprocesses and sockets,
# and every test's ports, files and services are its own. `make test-all` adds the slow runs,
# the hour-long soak among them, one at a time: the soak measures the machine's capacity.
test: system-deps lint docs
	$(VENV)/bin/pytest -q -n auto -m "not slow" --durations=15

test-all: system-deps lint docs
	$(VENV)/bin/pytest -q

# The figures the docs quote, measured again: modes and maps, the bench and the acceptance
# tests (each of the last two takes minutes), written to docs/results/ with their tables.
results: $(STAMP)
	$(PY) docs/results/make_results.py

bench: $(STAMP)
	$(VENV)/bin/twin bench --json

clean:
	rm -rf $(VENV) $(OUT) $(SITE) .pytest_cache .ruff_cache
