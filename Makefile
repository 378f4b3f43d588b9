# outcrop: `make demo` runs the main job, `make test` the test suite.
# Both create .venv/ at the repo root and install what they need.
PYTHON ?= python3
VENV := .venv
STAMP := $(VENV)/.installed-stamp

.PHONY: demo test bench clean

$(STAMP): pyproject.toml
	@bash .ci/ensure-libusb
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install --quiet --upgrade pip
	$(VENV)/bin/pip install --quiet -e '.[dev]'
	@# numba's on-disk caches name the module they were compiled in; an install may have
	@# moved modules (e.g. into the outcrop namespace), so they are compiled afresh
	@find perception mapping planning flight -name '*.nb[ic]' -delete
	@touch $(STAMP)

demo: $(STAMP)
	$(VENV)/bin/outcrop fly --out out/demo/flight --json out/demo/flight.json --force
	@echo "wrote the recording and its pictures to out/demo/flight/"

test: $(STAMP)
	$(VENV)/bin/pytest -q --durations=15

bench: $(STAMP)
	$(VENV)/bin/outcrop bench planners --seeds 20 --out out/bench --force
	$(VENV)/bin/outcrop bench mapping --out out/bench --force
	$(VENV)/bin/outcrop bench flight --seeds 20 --out out/bench --force

clean:
	rm -rf out .pytest_cache .mypy_cache .ruff_cache
