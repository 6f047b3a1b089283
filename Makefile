# `make` builds ./Raytracer exactly as the assignment compiles it.
CXX      ?= g++
CXXFLAGS ?= -std=c++17 -O3 -march=x86-64-v2 -ffp-contract=off -Wall -Wextra -pthread
LDFLAGS  ?= -pthread
SRCS     := $(wildcard native/*.cpp)
HDRS     := $(wildcard native/*.h)
VENV     := .venv
PY       := $(VENV)/bin/python
# The set-up steps (tracer builds, the mistake switches, the venv, apt installs) run side by
# side, and pytest runs in one process more than the cores (pytest-xdist: many tests wait on
# a child, a sandbox or a compiler; on 2 cores 3 workers took make check 182 -> 165 s). A test
# file stays in one process, so its module fixtures are built once (loadfile, as loadgroup's
# groups are lost on pytest 9).
MAKEFLAGS += -j$(shell nproc 2>/dev/null || echo 2)
PYTEST_WORKERS ?= $(shell echo $$(( $$(nproc 2>/dev/null || echo 2) + 1 )))
PYTEST   := $(PY) -m pytest -q -n $(PYTEST_WORKERS) --dist loadfile

.PHONY: all demo test check test-python test-native-sanitizers bench-native bench venv bytecode llvm sandbox chromium slurm clean mistake-variants bench-grade bench-diagnose bench-startup

all: Raytracer

Raytracer: $(SRCS) $(HDRS)
	$(CXX) $(CXXFLAGS) -o $@ $(SRCS) $(LDFLAGS)

# The native tests run once more against this build (AddressSanitizer + UBSan).
build/Raytracer-asan: $(SRCS) $(HDRS)
	@mkdir -p build
	$(CXX) -std=c++17 -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=undefined -Wall -Wextra -pthread -o $@ $(SRCS)

# Tracers with mistakes built in on purpose (the catalogue of `ceng2mi diagnose`): every id is a
# switch of native/mistakes.h. build/mistakes/switches/ holds one build with every switch read at
# run time (and its float twin, vec3.h); build/mistakes/Raytracer-<id>[+<id>...] (ids sorted) is a
# hard link to it, whose name turns those switches on.
MISTAKE_IDS = $(shell sed -n 's/^ *{"\([a-z0-9-]*\)", &Mistakes::.*/\1/p' native/mistakes.cpp)
SWITCHES = build/mistakes/switches

mistake-variants: $(addprefix build/mistakes/Raytracer-,$(MISTAKE_IDS))

# Both builds in one recipe and given one time stamp: a variant has the time stamp of the build it
# links to, and so it is never older than the other one. Written beside and renamed, so that a
# tracer run meanwhile never sees half a file.
$(SWITCHES)/Raytracer $(SWITCHES)/Raytracer-float-precision &: $(SRCS) $(HDRS)
	@mkdir -p $(SWITCHES)
	set -e; tmp=$(SWITCHES)/.$$$$; \
	$(CXX) $(CXXFLAGS) -DMISTAKES_AT_RUN_TIME -o $$tmp.double $(SRCS) $(LDFLAGS) & \
	$(CXX) $(CXXFLAGS) -DMISTAKES_AT_RUN_TIME -DMISTAKE_FLOAT_PRECISION -o $$tmp.float $(SRCS) $(LDFLAGS); \
	wait $$!; touch -r $$tmp.double $$tmp.float; \
	mv $$tmp.double $(SWITCHES)/Raytracer; mv $$tmp.float $(SWITCHES)/Raytracer-float-precision

build/mistakes/Raytracer-%: $(SWITCHES)/Raytracer $(SWITCHES)/Raytracer-float-precision
	@scripts/build-mistake-variant.sh '$*'

$(VENV)/.installed: pyproject.toml
	scripts/setup-venv.sh

venv: $(VENV)/.installed

# Our own modules byte-compiled, as pip does for an installed package (an editable install
# leaves them to each run, and where PYTHONDONTWRITEBYTECODE is set, as on the project's
# machines, every process compiled them again: about 50 ms of a `ceng2mi render`).
bytecode: venv
	@$(PY) -m compileall -q src custom_plugins > /dev/null

llvm:
	@scripts/ensure-libllvm.sh

# The sandbox of `ceng2mi grade` (and its tests): bubblewrap.
sandbox:
	@scripts/ensure-bubblewrap.sh

chromium:
	@scripts/ensure-chromium.sh

# grade --slurm's tests start a real one-node Slurm: slurm-wlm and munge.
slurm:
	@scripts/ensure-slurm.sh

# Render a bundled scene with both engines and show how they compare.
demo: Raytracer venv bytecode llvm
	scripts/demo.sh

test: Raytracer build/Raytracer-asan mistake-variants venv bytecode llvm sandbox chromium slurm
	$(PYTEST) tests

# The inner loop: everything not marked `slow` (pytest.ini markers in pyproject.toml).
check: Raytracer build/Raytracer-asan mistake-variants venv bytecode llvm sandbox chromium slurm
	$(PYTEST) -m "not slow" tests

bench-native: Raytracer venv
	$(PY) -m ceng2mi.scene.procedural bench-native

# `make bench`: every chart and table of docs/bench.md, measured again on this machine.
BENCH_OUT ?= docs/bench
bench: Raytracer venv bytecode llvm
	$(PY) -m ceng2mi.scene.procedural generate scenes/generated/bunny-5k.txt --bunny --width 512 --height 512 --lights 1
	$(VENV)/bin/ceng2mi bench scenes/demo.txt scenes/generated/bunny-5k.txt --stability --scaling --unseen 300 -o $(BENCH_OUT)

# `make bench-grade`: ceng2mi grade on 40 generated submissions x 3 course-sized scenes, 1 and 2
# workers, into docs/bench/grade/ (about 13 minutes on 2 cores).
bench-grade: Raytracer venv llvm
	$(PY) -m ceng2mi.grade.bench -o $(BENCH_OUT)/grade

# `make bench-startup`: the whole `ceng2mi render` of the course bunny against the floor (a bare
# Mitsuba import), numpy's import and stock Mitsuba's own renders, into docs/bench/startup.*
# (about a minute).
bench-startup: venv bytecode llvm
	$(PY) -m ceng2mi.bench.startup --out $(BENCH_OUT)

# `make bench-diagnose`: the catalogue sweep, 50 seeded combinations of 2 and 3 mistakes built
# into native tracers and diagnosed on the probes, into docs/bench/diagnose-combinations.md
# (about a minute warm; the tests run a sample that switches every mistake on once).
bench-diagnose: Raytracer venv llvm
	$(PY) -m ceng2mi.diagnose.bench -o $(BENCH_OUT)

clean:
	rm -rf Raytracer build out
