# Everything installs itself into .venv on first use.
PY ?= python3.11
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: demo test test-slow lint format bench clean venv

venv $(VENV): $(STAMP)  ## only set up .venv (make .venv works too)

$(STAMP): pyproject.toml
	@echo "setting up $(VENV): torch and the other dependencies (the first time: a few minutes)"
	test -x $(BIN)/python || $(PY) -m venv $(VENV)
	$(BIN)/pip install -q --upgrade pip
	# torch first, pinned: this exact version is a CPU build on local disk.
	$(BIN)/pip install -q torch==2.13.0
	$(BIN)/pip install -q -e '.[dev]'
	touch $(STAMP)

demo: $(STAMP)  ## the whole pipeline on small settings, then a trained agent at work
	$(BIN)/python -m sim.show scene=kitchen_01 out=view.png
	$(BIN)/python -m collect scenes=kitchens
	$(BIN)/python -m data.inspect dataset=datasets/kitchens
	$(BIN)/python -m train_nie data=datasets/kitchens
	$(BIN)/python -m rl.episodes task=obsnav split=train scenes=kitchens count=40 workers=2
	$(BIN)/python -m rl.episodes task=obsnav split=test scenes=kitchens count=10
	$(BIN)/python -m rl.train +nie=pretrained total_steps=3000
	$(BIN)/python -m rl.eval run=runs/rl/obsnav-nie-pretrained count=10 max_episode_steps=200
	# an agent that has learnt: the ladder's PPO at 300k steps (zoo/obsnav_ppo_300k), on unseen bedrooms
	$(BIN)/python -m rl.episodes task=obsnav split=test scenes=bedrooms count=20 generation.min_distance_m=1.0 \
		generation.max_distance_m=3.0 out=episodes/demo_bedrooms workers=2
	$(BIN)/python -m rl.eval run=zoo/obsnav_ppo_300k episodes=episodes/demo_bedrooms/test.jsonl count=20 \
		max_episode_steps=100 videos=3

TEST_WORKERS ?= 2  # pytest-xdist processes: these machines have 2 cores (0: one process)

test: $(STAMP)  ## the test suite (the slow tests left out), in TEST_WORKERS processes
	$(BIN)/python -m pytest -q -n $(TEST_WORKERS)

test-slow: $(STAMP)  ## only the slow tests: the committed suites' statistics recomputed from their records
	$(BIN)/python -m pytest -q -m slow

lint: $(STAMP)
	$(BIN)/ruff check .
	$(BIN)/ruff format --check .

format: $(STAMP)
	$(BIN)/ruff check --fix .
	$(BIN)/ruff format .

bench: $(STAMP)
	$(BIN)/pip install -q -e '.[bench]'
	$(BIN)/python bench/sim_step.py
	$(BIN)/python bench/collect.py
	$(BIN)/python bench/train_nie.py
	$(BIN)/python bench/rl.py

clean:
	rm -rf $(VENV) .pytest_cache .ruff_cache
