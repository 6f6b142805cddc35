# feeddrive_ros: the two commands of the README, and the virtual environment they share.
# Every target that starts rclpy keeps DDS discovery on this machine.
PYTHON ?= $(shell command -v python3.11 || command -v python3)
VENV   ?= .venv
PY     := $(VENV)/bin/python
STAMP  := $(VENV)/.installed-$(shell cat requirements.txt setup.py setup.cfg pyproject.toml package.xml | sha256sum | cut -c1-12)
export ROS_AUTOMATIC_DISCOVERY_RANGE := LOCALHOST

.PHONY: demo test venv clean

## main job: F on the 9.5 mm/s circle (eq. 13) over DDS, prints the four metrics
demo: $(STAMP)
	$(PY) -m feeddrive_ros.experiment --configuration F --preset paper_circle_high

## the whole test suite
test: $(STAMP)
	$(PY) -m pytest $(PYTEST_ARGS)

venv: $(STAMP)

$(STAMP): requirements.txt setup.py setup.cfg pyproject.toml package.xml
	@test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --disable-pip-version-check -q -r requirements.txt
	$(PY) -m pip install --disable-pip-version-check -q --no-deps -e .
	@rm -f $(VENV)/.installed-*
	@touch $@

clean:
	rm -rf $(VENV) build install log
