# vio-cli. `make help` lists the targets.
#
# The pipeline targets are the stage files, so make re-runs only what is stale:
#   make OUT=results/V1_01 DATASET=/data/V1_01_easy evaluate
#   make -j2 sequences DATA_ROOT=/data/euroc RESULTS=results/euroc
PYTHON ?= python3
VIO ?= vio
CONFIGS ?= configs
DATASET ?= sample_data
OUT ?= results/$(notdir $(abspath $(DATASET)))
DATA_ROOT ?= data
RESULTS ?= results
# first state of the back end: groundtruth (studies; the dataset has it) or static
INIT ?= groundtruth
PREINTEGRATE_BIAS ?= --bias-gyro 0,0,0 --bias-acc 0,0,0
# USE_DATASET_TRACKS=1: take DATASET/tracks.csv (a simulated dataset's own) and skip the front end
USE_DATASET_TRACKS ?= 0
ifeq ($(USE_DATASET_TRACKS),1)
TRACKS = $(DATASET)/tracks.csv
else
TRACKS = $(OUT)/tracks.csv
endif

.PHONY: help install test bench sample sample-data track preintegrate optimize evaluate sequences

help:
	@echo "make install       install vio-cli (editable) with test extras"
	@echo "make test          run the test suite"
	@echo "make bench         run the benchmarks (figures side by side with their references)"
	@echo "make sample        install, then run the whole pipeline on sample_data/ and print the accuracy"
	@echo "make sample-data   regenerate sample_data/ bit for bit with vio simulate"
	@echo "make OUT=... DATASET=... track|preintegrate|optimize|evaluate   one stage (and what it needs)"
	@echo "make -j2 sequences DATA_ROOT=... RESULTS=...   every sequence folder under DATA_ROOT, then vio report"
	@echo "  (USE_DATASET_TRACKS=1: a simulated dataset's own tracks.csv instead of the front end; INIT=static)"

install:
	$(PYTHON) -m pip install --quiet --disable-pip-version-check -e '.[test]'

test:
	$(PYTHON) -m pytest tests

bench:
	@for b in benchmarks/bench_*.py; do echo "== $$b"; $(PYTHON) $$b || exit 1; done

sample: install
	$(VIO) run sample_data -o results/sample_data --config $(CONFIGS)/pipeline.yaml

# ---- the pipeline, one rule per stage file ------------------------------------------
$(OUT)/tracks.csv: $(DATASET)/mav0/cam0/data.csv $(DATASET)/mav0/cam0/sensor.yaml $(DATASET)/mav0/imu0/data.csv $(CONFIGS)/euroc.yaml
	$(VIO) track $(DATASET) -o $@ --config $(CONFIGS)/euroc.yaml

$(OUT)/preintegrated.npz: $(TRACKS) $(DATASET)/mav0/imu0/data.csv $(DATASET)/mav0/imu0/sensor.yaml $(CONFIGS)/imu.yaml
	$(VIO) preintegrate $(DATASET) --keyframes $(TRACKS) $(PREINTEGRATE_BIAS) -o $@ --config $(CONFIGS)/imu.yaml

$(OUT)/trajectory.tum: $(OUT)/preintegrated.npz $(TRACKS) $(DATASET)/mav0/cam0/sensor.yaml $(DATASET)/mav0/imu0/sensor.yaml $(CONFIGS)/optimize.yaml
	$(VIO) optimize $(DATASET) --preintegrated $(OUT)/preintegrated.npz --tracks $(TRACKS) -o $(OUT) --init $(INIT) --config $(CONFIGS)/optimize.yaml

$(OUT)/evaluation/metrics.json: $(OUT)/trajectory.tum $(DATASET)/mav0/state_groundtruth_estimate0/data.csv $(CONFIGS)/evaluate.yaml
	$(VIO) evaluate $(OUT) $(DATASET) -o $(OUT)/evaluation --config $(CONFIGS)/evaluate.yaml

track: $(TRACKS)
preintegrate: $(OUT)/preintegrated.npz
optimize: $(OUT)/trajectory.tum
evaluate: $(OUT)/evaluation/metrics.json

# ---- many sequences: one recursive make per folder under DATA_ROOT, in parallel with -j --
SEQUENCES := $(patsubst %/mav0,%,$(wildcard $(DATA_ROOT)/*/mav0))
sequences: $(addprefix seq/,$(notdir $(SEQUENCES)))
	$(VIO) report $(RESULTS)

seq/%:
	$(MAKE) --no-print-directory DATASET=$(DATA_ROOT)/$* OUT=$(RESULTS)/$* evaluate

sample-data:
	$(VIO) simulate -o sample_data --config $(CONFIGS)/sample.yaml --seed 0 --render
