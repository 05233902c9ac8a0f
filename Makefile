# Two commands: `make run` (main job) and `make test` (test suite). Both create .venv if missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test sprint-sweep benchmark benchmark-sprint benchmark-sweep benchmark-startup opensim-reference opensim-geometry clean

$(STAMP): pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/cyclingocp workloop --out results/martin_nichols
	$(BIN)/cyclingocp demo --out results/demo
	$(BIN)/cyclingocp sprint --sweep $(SPRINT_SOLVED) --model both --stored-only --out results/van_soest
	$(BIN)/cyclingocp startup --skip-failed --out results/raasch

# the sprint cadences [rpm] whose points are committed in results/van_soest/points: make run
# regenerates their tables and figures in seconds from them (--stored-only: a cadence one model
# lacks is listed as not solved); make sprint-sweep solves missing points (2-25 min each)
SPRINT_SOLVED := 60:240:10

# extends the committed power-cadence sweep to 60-240 rpm (resumes; hours on 2 cores, see README)
# then the better local optima: the standard model's 230 rpm point from 200 rpm (its free-STIM
# walk crosses to another branch at 220 -> 225 rpm), walked down; the model without activation
# dynamics: the sweep's 220 -> 225 rpm step jumped to another branch, walked back down from 230 rpm
# (--follow-branch); then the standard points at 80 and 160 rpm rerouted (free STIM at their cadence,
# then on/off: another switch order) and walked where better (2026-12-20: 60-100 rpm +0.02-4 %)
sprint-sweep: $(STAMP)
	-$(BIN)/cyclingocp sprint --sweep 60:240:10 --model both --out results/van_soest
	-$(BIN)/cyclingocp sprint --cadence 230 --model standard --seed standard_200rpm --out results/van_soest
	$(BIN)/cyclingocp sprint --sweep 60:240:10 --model standard --out results/van_soest \
		--follow-branch standard_230rpm
	$(BIN)/cyclingocp sprint --sweep 60:240:10 --model no_activation_dynamics --out results/van_soest \
		--follow-branch no_activation_dynamics_230rpm
	$(BIN)/cyclingocp sprint --sweep 60:240:10 --model standard --out results/van_soest --reroute standard_80rpm
	$(BIN)/cyclingocp sprint --sweep 60:240:10 --model standard --out results/van_soest --reroute standard_160rpm

test: $(STAMP)
	$(BIN)/python -m pytest -q -n auto --dist loadgroup

benchmark: $(STAMP)
	$(BIN)/python benchmarks/workloop_single.py
	$(BIN)/python benchmarks/workloop_study.py

# collocation vs forward simulation + differential evolution at 120 rpm (~15 min)
benchmark-sprint: $(STAMP)
	$(BIN)/python benchmarks/sprint_120.py

# the power-cadence sweep from scratch, both models, timed point by point, with a cold start at
# every standard cadence as the baseline (about 24 min: 12 of sweep, 12 of baseline)
benchmark-sweep: $(STAMP)
	$(BIN)/python benchmarks/sprint_sweep.py

# the start-up from a cold start, stage by stage, the four-group continuation and the
# no-continuation baseline (~40 min)
benchmark-startup: $(STAMP)
	$(BIN)/python benchmarks/startup.py

# OpenSim lives in its own environment: it cannot share a process with PyPI casadi.
.venv-opensim/.installed: tools/requirements-opensim.txt
	test -d .venv-opensim || $(PYTHON) -m venv .venv-opensim
	.venv-opensim/bin/python -m pip install --quiet -r tools/requirements-opensim.txt
	touch $@

opensim-reference: .venv-opensim/.installed
	.venv-opensim/bin/python tools/opensim_thelen_reference.py

opensim-geometry: .venv-opensim/.installed
	.venv-opensim/bin/python tools/opensim_geometry_export.py
	.venv-opensim/bin/python tools/opensim_geometry_export.py --model muscles/data/gait10dof18musc.osim \
		--name gait10dof18musc --muscles hamstrings_r,bifemsh_r,glut_max_r,iliopsoas_r,rect_fem_r,vasti_r,gastroc_r,soleus_r,tib_ant_r

clean:
	rm -rf $(VENV) .venv-opensim
