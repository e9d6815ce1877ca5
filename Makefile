# The two everyday commands are `make eval` (the main job) and `make test`; both set up first when needed.
PY := .venv/bin/python
SETUP_STAMP := .venv/.setup-done
export XDG_RUNTIME_DIR ?= /tmp/xdg-runtime-$(shell id -u)

.PHONY: setup eval test bench objects pictures clean-cache

$(SETUP_STAMP): requirements.txt requirements-dev.txt scripts/setup.sh
	bash scripts/setup.sh
	touch $(SETUP_STAMP)

setup:
	bash scripts/setup.sh
	touch $(SETUP_STAMP)

objects: $(SETUP_STAMP)
	$(PY) tools/make_objects.py

# The main job: score the shipped UserPolicy on train and test objects of all four tasks (leaderboard layout).
EVAL_EPISODES ?= 20
EVAL_WORKERS ?= 2
eval: $(SETUP_STAMP)
	@mkdir -p $(XDG_RUNTIME_DIR)
	$(PY) tools/local_eval.py --policy user_solution --episodes $(EVAL_EPISODES) --workers $(EVAL_WORKERS) --out results/eval

pictures: $(SETUP_STAMP)
	@mkdir -p $(XDG_RUNTIME_DIR)
	for env in OpenCabinetDoor-v0 OpenCabinetDrawer-v0 PushChair-v0 MoveBucket-v0; do \
	  for split in train test; do $(PY) tools/show_task.py $$env --split $$split --seed 3 --out results/pictures || exit 1; done; \
	done

test: $(SETUP_STAMP)
	@mkdir -p $(XDG_RUNTIME_DIR)
	$(PY) -m pytest -q tests

bench: $(SETUP_STAMP)
	$(PY) benchmarks/env_speed.py

clean-cache:
	rm -rf $${MS2021_CACHE:-$$HOME/.cache/maniskill2021}
