# prt — set up and run everything from a fresh clone:
#     make demo    # installs into .venv/, builds the demo scene, bakes, renders into out/
#     make test    # installs into .venv/ and runs the test suite
# Knobs: BANDS SAMPLES BOUNCES SPP WIDTH HEIGHT (see prt.mk), e.g. `make demo SAMPLES=1024`:
# each rebuilds what it changes.

PYTHON ?= python3
VENV   := .venv
PY     := $(VENV)/bin/python
PRT    := $(VENV)/bin/prt
STAMP  := $(VENV)/.installed-stamp

# The demo's own defaults; the other knobs (BOUNCES SPP WIDTH HEIGHT SEED OUT …) are prt.mk's.
# Every knob is a prerequisite of what it changes (prt.mk's $(OUT)/.prt-flags/), so e.g.
# `make demo BANDS=8` re-projects, rebakes and re-renders, and `make demo FRAMES=12` only
# re-renders the turntables.
BANDS   ?= 6
SAMPLES ?= 512
FRAMES  ?= 24
# One fixed exposure and camera for every picture of the demo, so that the comparison's
# images can be compared (prt's own automatic exposure would meter each one apart).
EXPOSURE ?= -5.5
SUN_ELEVATION ?= 30
SUN_AZIMUTH ?= 150
DEMO_MESH ?= knot_on_plane
CAMERA  ?= --camera-origin 0,1.9,6.8 --camera-target 0,0.45,0 --fov 52
# (the background is the sky the lighting was projected from: the lighting records it)
RENDER_FLAGS ?= $(CAMERA) --exposure $(EXPOSURE)

SCENE_MESHES := scenes/knot_on_plane.obj scenes/sphere_on_plane.obj scenes/open_box.obj \
                scenes/lowpoly_knot.obj
MODES := unshadowed shadowed interreflected

include prt.mk

.PHONY: all install browser clients test test-all demo bench scenes clean distclean

all: demo

$(STAMP): pyproject.toml
	test -x $(PY) || $(PYTHON) -m venv $(VENV)
	$(PY) -m pip install --quiet --upgrade pip
	$(PY) -m pip install --quiet -e '.[test]'
	touch $@

install: $(STAMP)

# The viewer's browser tests drive the system's Chromium through playwright (its own browser
# download cannot work offline). As root, install Debian's when it is missing; elsewhere say
# what to install (or point PRT_CHROMIUM at a Chrome/Chromium binary).
browser:
	@if [ -n "$$PRT_CHROMIUM" ] || command -v chromium >/dev/null 2>&1; then :; \
	elif [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then \
	  echo "installing Debian's chromium for the viewer's browser tests"; \
	  export DEBIAN_FRONTEND=noninteractive; \
	  apt-get install -y -qq --no-install-recommends chromium >/dev/null 2>&1 || \
	  { apt-get update -qq && apt-get install -y -qq --no-install-recommends chromium >/dev/null; }; \
	else \
	  echo "note: the viewer's browser tests need Chromium: apt-get install chromium" \
	       "(as root), or set PRT_CHROMIUM=/path/to/chromium" >&2; \
	fi


# ---------------------------------------------------------------- the interop tests' clients
# The real programs tests/test_interop_clients.py runs prt's exports through, kept out of
# prt's own dependencies: three.js, glTF-Validator and Babylon under node (versions pinned in
# tests/clients/package.json and its lockfile, into tests/clients/node_modules), and Blender
# as a Python module (bpy, ~1 GB installed, CPython 3.11 wheels) in its own .venv-blender/.
# Each is installed once and kept (stamp files) until its pin changes.
CLIENTS        := tests/clients
NODE_STAMP     := $(CLIENTS)/node_modules/.installed-stamp
BLENDER_VENV   := .venv-blender
BLENDER_STAMP  := $(BLENDER_VENV)/.installed-stamp
BLENDER_PYTHON ?= $(shell command -v python3.11 || echo python3.11)

$(NODE_STAMP): $(CLIENTS)/package.json $(CLIENTS)/package-lock.json
	cd $(CLIENTS) && npm ci --no-audit --no-fund --loglevel=error
	touch $@

$(BLENDER_STAMP): $(CLIENTS)/requirements-blender.txt
	test -x $(BLENDER_VENV)/bin/python || $(BLENDER_PYTHON) -m venv $(BLENDER_VENV)
	$(BLENDER_VENV)/bin/python -m pip install --quiet --upgrade pip
	$(BLENDER_VENV)/bin/python -m pip install --quiet -r $(CLIENTS)/requirements-blender.txt
	touch $@

clients: $(NODE_STAMP) $(BLENDER_STAMP)

test: $(STAMP) browser clients
	$(PY) -m pytest -q

# Includes the slow cases that a faster test already covers.
test-all: $(STAMP) browser clients
	$(PY) -m pytest -q -m ''

# ---------------------------------------------------------------- the bundled scene
$(SCENE_MESHES) &: scenes/make_scenes.py $(STAMP)
	$(PY) scenes/make_scenes.py scenes

SKY_ARGS = --width 512 --sun-elevation $(SUN_ELEVATION) --sun-azimuth $(SUN_AZIMUTH)

$(OUT)/.prt-flags/sky: prt-force | $(OUT)/.prt-flags
	$(call prt_keep,$(SKY_ARGS))

scenes/sky.exr: $(STAMP) $(OUT)/.prt-flags/sky
	$(PRT) sky -o $@ $(SKY_ARGS)

scenes: $(SCENE_MESHES) scenes/sky.exr

$(LIGHT): scenes/sky.exr

DEMO_IMAGES := $(foreach m,$(MODES),$(OUT)/$(DEMO_MESH).$(m).png)

# The same sky with everything in SH (no light split off): the "before" of the comparison.
$(OUT)/sky.sh-only.light.npz: scenes/sky.exr $(OUT)/.prt-flags/project | $(OUT)
	$(PRT) project $< -o $@ $(PRT_PROJECT_ARGS) --lights 0

$(OUT)/$(DEMO_MESH).sh-only.png: $(OUT)/$(DEMO_MESH).shadowed.prt.npz $(OUT)/sky.sh-only.light.npz \
                                 $(OUT)/.prt-flags/render
	$(PRT) render scenes/$(DEMO_MESH).obj --transport $< --light $(OUT)/sky.sh-only.light.npz \
	    -o $@ $(PRT_RENDER_ARGS)

$(OUT)/comparison.png: $(OUT)/$(DEMO_MESH).sh-only.png $(DEMO_IMAGES) scenes/montage.py
	$(PY) scenes/montage.py -o $@ $(OUT)/$(DEMO_MESH).sh-only.png $(DEMO_IMAGES) \
	    --labels "shadowed, sun in SH" $(foreach m,$(MODES),"$(m), sun split off")

TURNTABLE_ARGS = --frames $(FRAMES) --spin-axis y --gif --width 320 --height 200 --spp 2 \
    $(RENDER_FLAGS)

$(OUT)/.prt-flags/turntable: prt-force | $(OUT)/.prt-flags
	$(call prt_keep,$(TURNTABLE_ARGS) $(GLOSSY_SPECULAR) $(GLOSSY_TURNTABLE_EXPONENT))

$(OUT)/turntable/.done: $(OUT)/$(DEMO_MESH).shadowed.prt.npz $(LIGHT) \
                        $(OUT)/.prt-flags/turntable | $(OUT)
	$(PRT) render scenes/$(DEMO_MESH).obj --transport $< --light $(LIGHT) \
	    -o $(OUT)/turntable/frame.png $(TURNTABLE_ARGS)
	touch $@

# The glossy knot (docs/glossy.md): one glossy bake (prt.mk's MESH.glossy.prt.npz), the lobe
# chosen at render time. 6 bands hold exponents up to 11 well; the sun, split off the map, gets
# its highlight exactly with shadow rays at any exponent.
GLOSSY_SPECULAR  ?= 0.3
GLOSSY_EXPONENTS ?= 4 11
GLOSSY_TURNTABLE_EXPONENT ?= 11
GLOSSY_IMAGES := $(foreach s,$(GLOSSY_EXPONENTS),$(OUT)/$(DEMO_MESH).glossy-s$(s).png)

$(OUT)/$(DEMO_MESH).glossy-s%.png: $(OUT)/$(DEMO_MESH).glossy.prt.npz $(LIGHT) \
                                   $(OUT)/.prt-flags/render $(OUT)/.prt-flags/turntable
	$(PRT) render scenes/$(DEMO_MESH).obj --transport $< --light $(LIGHT) -o $@ \
	    $(PRT_RENDER_ARGS) --specular $(GLOSSY_SPECULAR) --exponent $*

$(OUT)/glossy.png: $(OUT)/$(DEMO_MESH).shadowed.png $(GLOSSY_IMAGES) scenes/montage.py
	$(PY) scenes/montage.py -o $@ $(OUT)/$(DEMO_MESH).shadowed.png $(GLOSSY_IMAGES) \
	    --labels "diffuse (shadowed)" $(foreach s,$(GLOSSY_EXPONENTS),"glossy, ks $(GLOSSY_SPECULAR), s = $(s)")

$(OUT)/turntable-glossy/.done: $(OUT)/$(DEMO_MESH).glossy.prt.npz $(LIGHT) \
                               $(OUT)/.prt-flags/turntable | $(OUT)
	$(PRT) render scenes/$(DEMO_MESH).obj --transport $< --light $(LIGHT) \
	    -o $(OUT)/turntable-glossy/frame.png $(TURNTABLE_ARGS) \
	    --specular $(GLOSSY_SPECULAR) --exponent $(GLOSSY_TURNTABLE_EXPONENT)
	touch $@

# Per vertex vs per texel on a low-poly scene (docs/texels.md): the knot's 1,536 triangles
# and a ground of 2, whose 4 vertices cannot hold the knot's shadow. With the sun kept in the
# SH the shadow is all the transport's: missing per vertex, there per texel (prt.mk's texel
# rules bake the same scene in a TEXELS² atlas); then per texel with the sun split off.
TEXEL_MESH ?= lowpoly_knot
# A 256² atlas holds this shadow (23 texels per unit); 2,048 rays a texel keep the grain of the
# sun's high SH bands (it carries half the sky's energy) below what the eye sees.
$(OUT)/$(TEXEL_MESH).shadowed.texels.prt.npz: TEXELS := 256
$(OUT)/$(TEXEL_MESH).shadowed.texels.prt.npz: SAMPLES := 2048
$(OUT)/$(TEXEL_MESH).%.sun-in-sh.png: $(OUT)/$(TEXEL_MESH).%.prt.npz $(OUT)/sky.sh-only.light.npz
	$(PRT) render scenes/$(TEXEL_MESH).obj --transport $< --light $(OUT)/sky.sh-only.light.npz \
	    -o $@ --spp $(SPP) --width $(WIDTH) --height $(HEIGHT) $(RENDER_FLAGS)

TEXEL_IMAGES := $(OUT)/$(TEXEL_MESH).shadowed.sun-in-sh.png \
                $(OUT)/$(TEXEL_MESH).shadowed.texels.sun-in-sh.png \
                $(OUT)/$(TEXEL_MESH).shadowed.texels.png
$(OUT)/texels.png: $(TEXEL_IMAGES) scenes/montage.py
	$(PY) scenes/montage.py -o $@ $(TEXEL_IMAGES) --labels "per vertex, sun in SH" \
	    "per texel (256x256), sun in SH" "per texel, sun split off"

demo: $(STAMP) scenes $(OUT)/comparison.png $(OUT)/turntable/.done $(OUT)/glossy.png \
      $(OUT)/turntable-glossy/.done $(OUT)/texels.png
	@echo
	@echo "demo done:"
	@echo "  $(OUT)/comparison.png     sun in SH | unshadowed | shadowed | interreflected, sun split off ($(DEMO_MESH), $(BANDS) bands)"
	@echo "  $(OUT)/turntable/         $(FRAMES) frames of a rotating sky (+ animated GIF)"
	@echo "  $(OUT)/glossy.png         diffuse | glossy s = $(GLOSSY_EXPONENTS) (one glossy bake, the lobe chosen at render time)"
	@echo "  $(OUT)/turntable-glossy/  the glossy knot under the rotating sky: the sun's highlight moves (+ GIF)"
	@echo "  $(OUT)/texels.png         per vertex | per texel (sun in SH), per texel (sun split off): a low-poly knot on 2 triangles"
	@echo "  $(OUT)/*.prt.npz, $(OUT)/sky.light.npz   transport and lighting (see: $(PRT) info FILE)"

bench: $(STAMP)
	@for b in bench/bench_*.py; do echo "== $$b"; $(PY) $$b || exit 1; done

clean:
	rm -rf $(OUT) .pytest_cache

distclean: clean
	rm -rf $(VENV) $(BLENDER_VENV) $(CLIENTS)/node_modules $(SCENE_MESHES) scenes/sky.exr
