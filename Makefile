# Two entry points for users (README quick start): `make demo` and `make test`.
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
CLI := build/release/apps/treerecon/treerecon
OUT := out/demo

.PHONY: deps demo test asan bench fuzz format clean

deps:
	@bash scripts/setup-deps.sh

build/release/build.ninja: CMakeLists.txt CMakePresets.json
	cmake --preset release

release: deps build/release/build.ninja
	cmake --build --preset release -j $(JOBS)

demo: release
	@mkdir -p $(OUT)
	$(CLI) mesh examples/skeleton_oak.json -o $(OUT)/tree.glb --lod --report $(OUT)/mesh_report.json
	$(CLI) mesh examples/skeleton_oak.json -o $(OUT)/tree.obj
	$(CLI) info $(OUT)/tree.glb
	@echo "demo outputs in $(OUT)/: tree.glb (3 LODs, open in Blender or any glTF viewer), tree.obj + tree.mtl, mesh_report.json"

test: deps
	cmake --preset dev
	cmake --build --preset dev -j $(JOBS)
	ctest --preset dev

asan: deps
	cmake --preset asan
	cmake --build --preset asan -j $(JOBS)
	ctest --preset asan

bench: release
	bash bench/run_all.sh

fuzz: deps
	cmake --preset fuzz
	cmake --build --preset fuzz -j $(JOBS)
	bash fuzz/run_all.sh $(FUZZ_SECONDS)

format:
	clang-format -i $$(git ls-files '*.h' '*.cpp')

clean:
	rm -rf build out
