# Two entry points: `make demo` builds every model into out/, `make test` runs the suite.
# Both create .venv when missing and install the pinned dependencies and the package.
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test lint bench clean setup fuzz

$(STAMP): requirements.lock pyproject.toml setup.py cgdsl/kernel/subdivision/cc_kernels.c \
		cgdsl/kernel/intersection/cc_curves.c
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -r requirements.lock
	$(BIN)/python -m pip install --quiet --no-deps -e .
	touch $(STAMP)

setup: $(STAMP)

demo: $(STAMP)
	$(BIN)/cgdsl build models/*.cg -o out --report out/report.json

.PHONY: tools pictures vendor-three

# readers the tests use from npm (the Khronos glTF validator); tests skip, saying so, without
tools:
	command -v npm >/dev/null && npm install --prefix tests/tools --no-audit --no-fund --silent \
	  || echo "warning: npm missing: the glTF validator tests will be skipped"

# three.js for `cgdsl view`, copied into the package (no network at run time)
THREE_VERSION := 0.188.0
THREE_DIR := cgdsl/viewer/static/three
vendor-three:
	npm install --prefix tests/tools --no-audit --no-fund --no-save three@$(THREE_VERSION)
	rm -rf $(THREE_DIR) && mkdir -p $(THREE_DIR)/build $(THREE_DIR)/examples/jsm/loaders \
	  $(THREE_DIR)/examples/jsm/utils $(THREE_DIR)/examples/jsm/controls
	cd tests/tools/node_modules/three && cp LICENSE ../../../../$(THREE_DIR)/ && \
	  cp build/three.module.js build/three.core.js ../../../../$(THREE_DIR)/build/ && \
	  cp examples/jsm/loaders/GLTFLoader.js ../../../../$(THREE_DIR)/examples/jsm/loaders/ && \
	  cp examples/jsm/utils/BufferGeometryUtils.js examples/jsm/utils/SkeletonUtils.js \
	    ../../../../$(THREE_DIR)/examples/jsm/utils/ && \
	  cp examples/jsm/controls/OrbitControls.js ../../../../$(THREE_DIR)/examples/jsm/controls/
	echo "three $(THREE_VERSION) (npm), copied by make vendor-three" > $(THREE_DIR)/VERSION

# the README's pictures: every demo model drawn by `cgdsl render` (same bytes every run)
pictures: $(STAMP)
	mkdir -p docs/pictures
	for f in models/*.cg; do \
	  $(BIN)/cgdsl render $$f -o docs/pictures/$$(basename $$f .cg).png --size 560x420 --antialias 3 -q \
	    || exit 1; \
	done

test: $(STAMP) tools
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
