# axisid: `make demo` and `make test` work on a fresh Debian 12 machine as root.
.PHONY: deps build test demo bench clean sanitize guide

deps:
	@bash .ci/deps.sh

build: deps
	cmake --preset release
	cmake --build --preset release

test: build
	ctest --preset release

demo: build
	bash apps/demo.sh

bench: build
	./build/apps/axisid-bench

# axisid's EMPS fits against a plain scipy least_squares peer, in one run (issue 11); needs
# ../shared/datasets/emps (else it says so and skips). Options: make bench-fit ARGS="--repeat 5"
.PHONY: bench-fit
bench-fit: build
	/usr/bin/python3 apps/bench/fit_vs_scipy.py $(ARGS)

# A Python call of simulate on the EMPS log against the C++ call, in one run (issue 12; needs
# ../shared/datasets/emps). Options: make bench-python ARGS="--repetitions 25"
.PHONY: bench-python
bench-python: build
	/usr/bin/python3 apps/bench/python_vs_cpp.py $(ARGS)

# The outputs of the user guide's examples (and of docs/validation.md's compare examples)
# written from the current build (docs/tools/guide.py --update; the checks are the ctest tests
# docs.guide_check and docs.validation_check). One example: make guide ARGS="--only fit-theta4"
guide: build
	/usr/bin/python3 docs/tools/guide.py --update $(ARGS)
	/usr/bin/python3 docs/tools/guide.py --update --guide docs/validation.md

sanitize: deps
	cmake --preset sanitize
	cmake --build --preset sanitize
	ctest --preset sanitize

clean:
	rm -rf build build-debug build-sanitize
