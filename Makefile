# Two commands do all the set-up on a fresh machine: `make demo` and `make test`.
PY := .venv/bin/python
PIP := .venv/bin/pip

.PHONY: venv demo test test-fast lint bench clean

.venv/.installed: pyproject.toml
	python3 -m venv .venv
	$(PIP) install -q --upgrade pip
	$(PIP) install -q -e ".[dev]"
	touch $@

venv: .venv/.installed

demo: venv
	$(PY) recipes/navigate.py method=lecropfollow scenario=tasks/gap_row.yaml runs=3 workers=3 out=outputs/demo rrd=outputs/demo/rollout.rrd

test: venv
	$(PY) -m pytest -q

test-fast: venv
	$(PY) -m pytest -q -m "not slow"

lint: venv
	.venv/bin/ruff check src recipes tests

bench: venv
	$(PY) recipes/bench.py section=env out=outputs/bench_env.json

clean:
	rm -rf outputs .pytest_cache
