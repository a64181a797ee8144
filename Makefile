# coop_annr: the two quick-start commands, plus helpers. Every target bootstraps first (idempotent).
SHELL := /bin/bash
.PHONY: bootstrap demo test reproduce reproduce-beyond reproduce-n readme-view bench soak mutate lint clean

bootstrap:
	@bash scripts/bootstrap.sh

demo: bootstrap
	@scripts/with_env.sh python -m coop_bringup.graph --law annr --trajectory circle --name demo_$$(date -u +%Y%m%d_%H%M%S) --figures

test: bootstrap
	@scripts/with_env.sh scripts/test.sh $(PYTEST_ARGS)

reproduce: bootstrap
	@scripts/with_env.sh python scripts/reproduce.py
	@scripts/with_env.sh python scripts/reproduce_beyond.py
	@scripts/with_env.sh python scripts/reproduce_engines.py
	@scripts/with_env.sh python scripts/readme_view.py

readme-view: bootstrap
	@scripts/with_env.sh python scripts/readme_view.py

reproduce-beyond: bootstrap
	@scripts/with_env.sh python scripts/reproduce_beyond.py

reproduce-n: bootstrap
	@scripts/with_env.sh python scripts/reproduce_n_arms.py

bench: bootstrap
	@scripts/with_env.sh python bench/run_all.py
	@scripts/with_env.sh python bench/n_arms.py
	@scripts/with_env.sh python bench/netns.py

clean:
	rm -rf build install log
mutate: bootstrap
	@scripts/with_env.sh python scripts/mutate.py --json bench/mutants.json
lint: bootstrap
	@scripts/with_env.sh ruff check .
soak: bootstrap
	@scripts/with_env.sh python bench/soak.py
	@scripts/with_env.sh python bench/stall_flood.py
