# shoal — the two commands of a fresh machine are `make demo` and `make test`.
# Everything they need is installed here: Debian packages (when run as root), the Rust build,
# and a Python venv with the pinned tools of tests/requirements.txt.

SHELL := /bin/bash
.SHELLFLAGS := -eu -o pipefail -c
CARGO ?= cargo
PYTHON ?= python3
VENV := .venv
PY := $(VENV)/bin/python
# The FMU shared libraries are built with each model crate's `export` feature into their own
# target folder, so that the shoal binary (which links the model crates as plain libraries)
# and the FMU binaries never overwrite each other.
FMU_TARGET := target/fmu
# The model crates built as FMUs: the root Cargo.toml's `fmu-crates` list.
FMU_CRATES := $(shell scripts/fmu-crates.sh)
SHOAL := target/release/shoal
DEB_PACKAGES := pkg-config libclang-dev libopenblas-dev libgfortran-12-dev python3-venv \
	libfontconfig1-dev fonts-dejavu-core gcc binutils
export SHOAL_FMU_BINARIES := $(CURDIR)/$(FMU_TARGET)/release
# clarabel's dense linear algebra runs in OpenBLAS: its own threads only fight the synthesis
# for the two cores (one solve measured 2.4x slower with them).
export OPENBLAS_NUM_THREADS := 1

.PHONY: all demo test deps venv build fmus wheel test-rust test-python test-light lint clean

all: build fmus

deps:
	@missing=""; \
	for p in $(DEB_PACKAGES); do dpkg -s $$p >/dev/null 2>&1 || missing="$$missing $$p"; done; \
	if [ -n "$$missing" ]; then \
	  if [ "$$(id -u)" = 0 ]; then \
	    echo "installing Debian packages:$$missing"; \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq $$missing >/dev/null; \
	  else \
	    echo "missing Debian packages:$$missing — run make as root or install them" >&2; exit 1; \
	  fi; \
	fi

$(VENV)/.installed: tests/requirements.txt
	$(PYTHON) -m venv $(VENV)
	$(VENV)/bin/pip install -q --disable-pip-version-check -r tests/requirements.txt
	touch $@

venv: $(VENV)/.installed

build: deps
	@# One invocation: the example builds with the workspace's features, on the units the bins
	@# use (alone, `-p fmu-auv` would resolve other features and compile fmu-auv again).
	$(CARGO) build --release --workspace --bins --example open_loop

fmus: deps
	@# One build per crate: swarm.fmu links fmu-auv as a plain library, which one build with
	@# every crate's `export` on would give auv.fmu's C symbols too.
	@for c in $(FMU_CRATES); do \
	  $(CARGO) build --release --target-dir $(FMU_TARGET) -p $$c --features $$c/export || exit 1; \
	done
	@# The tests' own field.fmu binary with its test hook (a panic on request, for the fmi2Fatal
	@# path), in a folder of its own so that it never replaces the product's.
	$(CARGO) build --release --target-dir target/fmu-test -p fmu-field --features "fmu-field/export fmu-field/test-hooks"

# The Python wheel (pyproject.toml): the light build of shoal (the one scripts/light-build.sh
# proves, in its target folder, so neither builds it twice) and the three FMU binaries, staged as
# the wheel's data (installed into <prefix>/share/shoal/fmu, where the installed shoal looks).
WHEEL_DIR := target/wheel
WHEEL_FMU_DATA := $(WHEEL_DIR)/shoal.data/data/share/shoal/fmu
FMU_LIBS := $(foreach c,$(FMU_CRATES),$(FMU_TARGET)/release/lib$(subst -,_,$(c)).so)

wheel: fmus venv
	rm -rf $(WHEEL_DIR)
	mkdir -p $(WHEEL_FMU_DATA)
	cp $(FMU_LIBS) $(WHEEL_FMU_DATA)/
	$(VENV)/bin/maturin build --target-dir target/light --out $(WHEEL_DIR)/dist
	@ls $(WHEEL_DIR)/dist/*.whl

test-rust: deps fmus
	$(CARGO) test --release --workspace

test-python: build fmus venv wheel
	SHOAL_BIN=$(CURDIR)/$(SHOAL) SHOAL_WHEEL="$$(ls $(CURDIR)/$(WHEEL_DIR)/dist/*.whl)" $(PY) -m pytest tests/python -q

# `shoal export` and `shoal check` built from Rust alone (no libclang, OpenBLAS, fontconfig), with
# those libraries hidden; into target/light, incremental after the first run.
test-light: fmus
	scripts/light-build.sh

# The FMU side (the model crates' `export` features, as `make fmus` builds them) and the light
# build of shoal are linted too, each into its own target folder as it is built.
lint: deps
	$(CARGO) fmt --all -- --check
	$(CARGO) clippy --workspace --all-targets -- -D warnings
	@for c in $(FMU_CRATES); do \
	  $(CARGO) clippy --target-dir $(FMU_TARGET) -p $$c --features $$c/export --lib -- -D warnings || exit 1; \
	done
	$(CARGO) clippy --target-dir target/light -p shoal --no-default-features -- -D warnings

# test-light before test-python: its build of target/light, with the libraries hidden, is the one
# that compiles; the wheel (test-python) then reuses it.
test: test-rust test-light test-python lint

# The paper's 3D scenario: 20 Hippocampus AUVs (auv.fmu with shoal's own controllers) seeking the
# source of F = (x-1)^2 + 2(y-8)^2 + 0.5(z-5)^2 (examples/scenarios/source-seeking-3d.toml), then
# the helix.
demo: build fmus venv
	$(SHOAL) export --out out/demo/fmu --agents 20
	$(SHOAL) check out/demo/fmu/field.fmu
	$(PY) examples/field_demo.py out/demo/fmu/field.fmu
	$(SHOAL) ssp examples/scenarios/source-seeking-3d.toml -o out/demo/system.ssp --fmus out/demo/fmu
	$(SHOAL) check out/demo/fmu/auv.fmu
	$(SHOAL) simulate examples/scenarios/source-seeking-3d.toml --out out/demo/run --fmus out/demo/fmu --threads 2 --animate
	@# The calm lattice in one figure: the same scenario with the paper's eq. (9) coupling and with
	@# perfect tracking beside it (out/demo/calm-lattice.png).
	sed 's/^coupling = "reference"/coupling = "measured"/' examples/scenarios/source-seeking-3d.toml > out/demo/measured.toml
	sed 's/^model = "hippocampus"/model = "perfect"/' examples/scenarios/source-seeking-3d.toml > out/demo/perfect.toml
	$(SHOAL) simulate out/demo/measured.toml --out out/demo/measured --fmus out/demo/fmu --threads 2 --quiet --no-plots
	$(SHOAL) simulate out/demo/perfect.toml --out out/demo/perfect --fmus out/demo/fmu --quiet --no-plots
	$(PY) examples/calm_lattice.py out/demo/calm-lattice.png measured=out/demo/measured \
	  reference=out/demo/run perfect=out/demo/perfect
	$(SHOAL) simulate examples/scenarios/helix.toml --out out/demo/helix --fmus out/demo/fmu

clean:
	rm -rf target out $(VENV)
