# Two entry points for users (README quick start): `make demo` and `make test`.
JOBS ?= $(shell nproc 2>/dev/null || echo 2)
CLI := build/release/apps/treerecon/treerecon
OUT := out/demo

.PHONY: deps release demo test asan bench fuzz format clean

deps:
	@bash scripts/setup-deps.sh

build/release/build.ninja: CMakeLists.txt CMakePresets.json
	cmake --preset release

release: deps build/release/build.ninja
	cmake --build --preset release -j $(JOBS)

demo: release
	@mkdir -p $(OUT)
	$(CLI) image examples/tree_mask.png -o $(OUT)/tree.glb --species oak --season summer --seed 1 --lod \
	    --preview $(OUT)/tree_preview.png --volume-out $(OUT)/volume.json --report $(OUT)/image_report.json
	$(CLI) render $(OUT)/volume.json -o $(OUT)/volume.png --azimuth 30
	$(CLI) mesh examples/skeleton_oak.json -o $(OUT)/skeleton_oak.glb --lod --report $(OUT)/mesh_report.json
	$(CLI) clean examples/scan_small.xyz -o $(OUT)/scan_clean.ply --normals --report $(OUT)/clean_report.json
	$(CLI) skeleton $(OUT)/scan_clean.ply -o $(OUT)/scan_skeleton.ply --report $(OUT)/skeleton_report.json
	$(CLI) cloud examples/scan_small.xyz -o $(OUT)/scan_tree.glb --qsm $(OUT)/scan_cylinders.csv \
	    --error-map $(OUT)/scan_errors.ply --report $(OUT)/cloud_report.json
	$(CLI) info $(OUT)/tree.glb
	@echo "demo outputs in $(OUT)/: tree.glb (grown from examples/tree_mask.png, 3 LODs) + tree_preview.png," \
	      "volume.json + volume.png, skeleton_oak.glb, scan_clean.ply, scan_skeleton.ply," \
	      "scan_tree.glb + scan_cylinders.csv + scan_errors.ply (treerecon cloud), *_report.json"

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
