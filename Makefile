# Quick start: `make run` (set up + main job) and `make test` (set up + ruff, import-linter, mypy, pytest).
PY ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed
export MUJOCO_GL ?= egl
# PyOpenGL's platform must match MuJoCo's (egl | osmesa); modgait.sim.gl picks egl, else osmesa, when unset
export PYOPENGL_PLATFORM ?= $(MUJOCO_GL)

.PHONY: run test setup system-deps lint layers typecheck pytest bench clean firmware firmware-test

$(STAMP): pyproject.toml
	@bash scripts/system-deps.sh
	@test -d $(VENV) || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	$(BIN)/pip install -q -e '.[dev]'
	@touch $(STAMP)

setup: $(STAMP)

run: $(STAMP)
	$(BIN)/modgait optimize --out runs/default

lint: $(STAMP)
	$(BIN)/ruff check src tests benchmarks

layers: $(STAMP)
	$(BIN)/lint-imports

typecheck: $(STAMP)
	$(BIN)/mypy

pytest: $(STAMP)
	$(BIN)/pytest -q

# Host build of the leg-controller firmware core (firmware/README.md): compiled once into firmware/build
firmware: $(STAMP)
	cmake -S firmware -B firmware/build -DCMAKE_BUILD_TYPE=Release >/dev/null
	cmake --build firmware/build -j2

firmware-test: firmware
	ctest --test-dir firmware/build --output-on-failure

pytest: firmware

test: $(STAMP) lint layers typecheck firmware-test pytest

bench: $(STAMP)
	$(BIN)/modgait bench

clean:
	rm -rf $(VENV) runs .pytest_cache .mypy_cache firmware/build
