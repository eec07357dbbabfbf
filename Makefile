# The two set-up commands of the README: `make demo` and `make test`. Both install what is
# missing (Debian packages, via scripts/install-deps.sh) and build first.
JOBS ?= $(shell nproc)
BUILD ?= build
DEMO_DIR ?= $(BUILD)/demo

.PHONY: all deps build demo test test-sanitize fuzz bench clean

all: build

deps:
	@bash scripts/install-deps.sh

build: deps
	cmake -S . -B $(BUILD) -DCMAKE_BUILD_TYPE=Release
	cmake --build $(BUILD) -j $(JOBS)

demo: build
	@bash scripts/demo.sh $(BUILD) $(DEMO_DIR)

test: build
	cd $(BUILD) && ctest --output-on-failure -j $(JOBS)

# The whole suite again under AddressSanitizer + UndefinedBehaviorSanitizer.
test-sanitize: deps
	cmake -S . -B build-sanitize -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSURFELWAVE_SANITIZE=ON -DSURFELWAVE_BENCH=OFF -DSURFELWAVE_PYTHON=OFF
	cmake --build build-sanitize -j $(JOBS)
	cd build-sanitize && ASAN_OPTIONS=detect_leaks=1 UBSAN_OPTIONS=print_stacktrace=1 ctest --output-on-failure -j $(JOBS) -E open3d

# libFuzzer on the PLY reader for FUZZ_SECONDS (clang).
FUZZ_SECONDS ?= 60
fuzz: deps
	CXX=clang++ cmake -S . -B build-fuzz -DCMAKE_BUILD_TYPE=RelWithDebInfo -DSURFELWAVE_FUZZ=ON -DSURFELWAVE_TESTS=OFF -DSURFELWAVE_BENCH=OFF -DSURFELWAVE_PYTHON=OFF
	cmake --build build-fuzz -j $(JOBS) --target fuzz_ply_reader fuzz_zerotree_decoder fuzz_sfw_decoder
	@mkdir -p build-fuzz/corpus-ply build-fuzz/corpus-zerotree build-fuzz/corpus-sfw
	cp fuzz/corpus/ply/* build-fuzz/corpus-ply/
	cp fuzz/corpus/sfw/* build-fuzz/corpus-sfw/
	build-fuzz/fuzz/fuzz_ply_reader -max_total_time=$(FUZZ_SECONDS) -max_len=4096 -rss_limit_mb=2048 -print_final_stats=1 build-fuzz/corpus-ply
	build-fuzz/fuzz/fuzz_zerotree_decoder -max_total_time=$(FUZZ_SECONDS) -max_len=4096 -rss_limit_mb=2048 -print_final_stats=1 build-fuzz/corpus-zerotree
	build-fuzz/fuzz/fuzz_sfw_decoder -max_total_time=$(FUZZ_SECONDS) -max_len=4096 -rss_limit_mb=2048 -print_final_stats=1 build-fuzz/corpus-sfw

bench: build
	$(BUILD)/bench/io_bench

clean:
	rm -rf $(BUILD) build-sanitize build-fuzz
