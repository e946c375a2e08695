# The two commands of the README: `make demo` and `make test`.
# Each creates .venv when it is missing and installs the project into it.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test bench docs figures clean

$(BIN)/python:
	$(PYTHON) -m venv $(VENV)

$(STAMP): $(BIN)/python pyproject.toml
	$(BIN)/pip install --quiet --upgrade pip
	@# setuptools notes that an editable install reads the working tree; that is the point
	PYTHONWARNINGS="ignore:Editable installation" $(BIN)/pip install --quiet -e '.[test]'
	touch $(STAMP)

demo: $(STAMP)
	$(BIN)/tbz-drake run --out out/demo

# The documentation site, into docs/_build/html; any Sphinx warning is an error.
docs: $(STAMP)
	$(BIN)/sphinx-build -W --keep-going -q -b html docs docs/_build/html
	@echo "docs: open docs/_build/html/index.html"

# The pictures of the README and the docs (docs/figures): the default run's figures, a rendered run's camera
# views, a replay frame (needs chromium) and the diagram pictures beside diagrams/*.yaml.
figures: $(STAMP)
	-$(BIN)/tbz-drake run --out out/docs_default
	-$(BIN)/tbz-drake run diagrams/teach_by_zooming_rendered.yaml --no-replay --out out/docs_rendered
	mkdir -p docs/figures
	cp out/docs_default/*.png out/docs_rendered/camera_views.png docs/figures/
	chromium --headless=new --no-sandbox --disable-gpu --use-angle=swiftshader \
	    --enable-unsafe-swiftshader --window-size=1000,640 --virtual-time-budget=3000 \
	    --screenshot=docs/figures/replay.png file://$(CURDIR)/out/docs_default/replay.html
	for f in diagrams/*.yaml; do $(BIN)/tbz-drake diagram $$f; done

# The linter first (ruff, configured in pyproject.toml), then the whole suite on two worker
# processes, a test file to a worker (tests marked alone run with nothing beside them);
# `$(BIN)/python -m pytest -m "not slow"` skips the multi-minute rendered runs.
test: $(STAMP)
	$(BIN)/ruff check tbz_drake tests benchmarks docs/_ext
	$(BIN)/python -m pytest -n 2 --dist loadfile

bench: $(STAMP)
	$(BIN)/python benchmarks/bench_tick.py
	$(BIN)/python benchmarks/bench_features.py
	$(BIN)/python benchmarks/bench_sim.py
	$(BIN)/python benchmarks/bench_sim.py --camera rendered
	$(BIN)/python benchmarks/bench_sweep.py

clean:
	rm -rf $(VENV) build *.egg-info docs/_build
