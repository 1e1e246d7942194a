# The two commands of the README: `make run` and `make test`. Both install what is missing.
VENV := .venv
STAMP := $(VENV)/.installed
ARGS ?=

.PHONY: setup run test lint format bench clean

$(STAMP): pyproject.toml constraints.txt scripts/setup.sh tools/foxglove-check/package-lock.json
	bash scripts/setup.sh
	touch $(STAMP)

setup: $(STAMP)

## Start the console on the simulated home; prints the URL and the access token.
run: $(STAMP)
	$(VENV)/bin/hri run $(ARGS)

## Run the whole test suite.
test: $(STAMP)
	$(VENV)/bin/python -m pytest --durations=15 $(ARGS)

lint: $(STAMP)
	$(VENV)/bin/ruff check .
	$(VENV)/bin/ruff format --check .
	$(VENV)/bin/mypy

format: $(STAMP)
	$(VENV)/bin/ruff format .
	$(VENV)/bin/ruff check --fix .

bench: $(STAMP)
	$(VENV)/bin/python benchmarks/stream.py

clean:
	rm -rf $(VENV) build *.egg-info
