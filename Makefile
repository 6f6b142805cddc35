# Convenience wrappers around run.py (the README's commands need only Python 3.11).
.PHONY: demo test venv clean
demo:
	python3.11 run.py demo
test:
	python3.11 run.py test $(PYTEST_ARGS)
venv:
	python3.11 run.py venv
clean:
	rm -rf .venv build install log
