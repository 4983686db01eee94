# axisid: `make demo` and `make test` work on a fresh Debian 12 machine as root.
.PHONY: deps build test demo bench clean sanitize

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

sanitize: deps
	cmake --preset sanitize
	cmake --build --preset sanitize
	ctest --preset sanitize

clean:
	rm -rf build build-debug build-sanitize
