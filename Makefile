# coman-run: the two commands of the README quickstart.
#   make demo   set up .venv and run the demo (a 20 s run of tracking.json with a summary, and a video when possible)
#   make test   set up .venv and run the test suite
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench clean

$(STAMP): pyproject.toml
	$(PY) -m venv $(VENV)
	$(BIN)/pip install --upgrade pip
	$(BIN)/pip install torch==2.13.0
	$(BIN)/pip install -e ".[all]"
	touch $(STAMP)

demo: $(STAMP)
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m eval.demo

test: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/lint-imports
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -x

bench: $(STAMP)
	$(BIN)/python -m eval.bench

clean:
	rm -rf $(VENV) .pytest_cache build dist
