# coman-run: the two commands of the README quickstart.
#   make demo   set up .venv and run the demo (a 20 s run of tracking.json with a summary, and a video when possible)
#   make test   set up .venv and run the test suite (TEST_WORKERS=2 processes)
#   make results  regenerate the committed tables and plots of eval/results (hours on 2 cores; `make -n results`
#                 lists every command; eval/results/README.md gives the time of each)
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
# test processes (pytest-xdist; whole files per process, so a file's module fixtures and the README's ordered shell
# blocks stay in one process); 0 runs the suite in this process
TEST_WORKERS ?= 2

.PHONY: demo test lint bench clean results $(RESULTS)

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
	MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m pytest -x -n $(TEST_WORKERS) --dist loadfile

RUN := MUJOCO_GL=$${MUJOCO_GL:-egl} $(BIN)/python -m
R := eval/results
RESULTS := results-fidelity results-bench results-tracking-survival results-tracking-track \
	results-tracking-features results-transient results-speed-study

results: $(RESULTS)

results-fidelity: $(STAMP)
	$(RUN) eval.fidelity --workers 2 --steps 1.25e-4,6.25e-5 --out $(R)

results-bench: $(STAMP)
	$(RUN) eval.bench --out $(R)

results-tracking-survival: $(STAMP)
	$(RUN) eval.survival --params tracking --speeds 1.2,1.25,1.3,1.4,1.5,1.6,1.65,1.7,1.75,1.8 --seeds 20 \
		--duration 70 --workers 2 --out $(R)/tracking

results-tracking-track: $(STAMP)
	$(RUN) eval.track --params tracking --seeds 20 --commands 20 --duration 70 --workers 2 --out $(R)/tracking

results-tracking-features: $(STAMP)
	$(RUN) eval.features --params tracking --speeds 1.2:1.75:0.05 --seeds 10 --duration 30 --workers 2 \
		--out $(R)/tracking

results-transient: $(STAMP)
	$(RUN) eval.fidelity --transient --seeds 40 --workers 2 --out $(R)/transient

results-speed-study: $(STAMP)
	$(RUN) eval.speed_study $(R)/speed_study/results --out $(R)/speed_study/analysis

bench: $(STAMP)
	$(BIN)/python -m eval.bench

clean:
	rm -rf $(VENV) .pytest_cache build dist
