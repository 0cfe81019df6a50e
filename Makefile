# Two entry points for a newcomer: `make demo` (main job: the simulated stack delivers to three people)
# and `make test`.
# Both create the virtual environment in .venv on first use.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: setup demo sim test lint bench sample settings-doc clean

setup: $(STAMP)

$(STAMP): pyproject.toml constraints.txt
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --quiet --upgrade pip
	$(BIN)/pip install --quiet -c constraints.txt -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/htmpc-stack demo

sim: $(STAMP)
	$(BIN)/htmpc sim --out results/sim

# The second, independent MCAP reader of the recording tests (@mcap/core, from the npm registry's lock file).
JS_READER := tests/mcap_js/node_modules/.package-lock.json
$(JS_READER): tests/mcap_js/package.json tests/mcap_js/package-lock.json
	@if command -v npm >/dev/null; then npm ci --prefix tests/mcap_js --no-audit --no-fund --loglevel=error; \
	else echo "npm not found: the TypeScript MCAP reader test is skipped"; fi

test: $(STAMP) $(JS_READER)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/mypy
	$(BIN)/lint-imports

bench: $(STAMP)
	$(BIN)/htmpc bench --json

# The shipped sample recording (recordings/samples/delivery-sim.mcap): the demo in simulation with today's recorder.
sample: $(STAMP)
	$(BIN)/python -m recordings.make_sample

# docs/SETTINGS.md, generated from the nodes' settings declarations (tests/test_settings_doc.py checks it is current).
settings-doc: $(STAMP)
	$(BIN)/htmpc-stack settings --markdown > docs/SETTINGS.md

clean:
	rm -rf $(VENV) results
