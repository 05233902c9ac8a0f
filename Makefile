# Two commands: `make run` (main job) and `make test` (test suite). Both create .venv if missing.
PYTHON ?= python3
VENV := .venv
BIN := $(VENV)/bin
STAMP := $(VENV)/.installed

.PHONY: run test sprint-sweep benchmark benchmark-sprint opensim-reference opensim-geometry clean

$(STAMP): pyproject.toml
	test -d $(VENV) || $(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install --quiet --upgrade pip
	$(BIN)/python -m pip install --quiet -e '.[test]'
	touch $(STAMP)

run: $(STAMP)
	$(BIN)/cyclingocp workloop --out results/martin_nichols
	$(BIN)/cyclingocp demo --out results/demo
	$(BIN)/cyclingocp sprint --cadence 120 --out results/van_soest

# the full power-cadence study of van Soest & Casius (19 cadences x 2 models; long: see README)
sprint-sweep: $(STAMP)
	$(BIN)/cyclingocp sprint --sweep 60:240:10 --out results/van_soest_full

test: $(STAMP)
	$(BIN)/python -m pytest -q

benchmark: $(STAMP)
	$(BIN)/python benchmarks/workloop_single.py
	$(BIN)/python benchmarks/workloop_study.py

# collocation vs forward simulation + differential evolution at 120 rpm (~15 min)
benchmark-sprint: $(STAMP)
	$(BIN)/python benchmarks/sprint_120.py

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
