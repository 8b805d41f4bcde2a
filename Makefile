# Two entry points: `make demo` builds every model into out/, `make test` runs the suite.
# Both create .venv when missing and install the pinned dependencies and the package.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench clean setup fuzz

$(STAMP): requirements.lock pyproject.toml
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.lock
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/cgdsl build models/*.cg -o out --report out/report.json

test: $(STAMP)
	$(BIN)/python -m pytest -q

lint: $(STAMP)
	$(BIN)/ruff check cgdsl tests bench fuzz

# A fuzzing campaign (not part of `make test`; one worker process): counts and minimized
# reproducers in fuzz-out/. Smaller runs: make fuzz FUZZ_ARGS="--scripts 2000 ...".
FUZZ_ARGS ?= --seed 1 --scripts 40000 --mutations 3000 --meshes 2000
fuzz: $(STAMP)
	$(BIN)/python -m fuzz.campaign $(FUZZ_ARGS) --out fuzz-out

bench: $(STAMP)
	for b in bench/bench_*.py; do $(BIN)/python $$b || exit 1; done

clean:
	rm -rf out .pytest_cache fuzz-out
