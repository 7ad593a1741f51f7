# prt.mk — reusable pattern rules for PRT pipelines. Include it from your own Makefile, in
# any project (give its path in prt's checkout, and which prt to run):
#
#     PRT := /path/to/prt/.venv/bin/prt     # or just prt, when it is on your PATH
#     MESHDIR := models
#     ENVDIR := hdri
#     LIGHT := out/studio.light.npz
#     include /path/to/prt/prt.mk
#     all: out/teapot.shadowed.png out/teapot.interreflected.png
#
# Naming convention (the stem carries the mesh name and the transport mode):
#     $(OUT)/NAME.light.npz          <- $(ENVDIR)/NAME.{exr,hdr,pfm,tif,tiff,png,jpg,jpeg}  (prt project)
#     $(OUT)/MESH.MODE.prt.npz       <- $(MESHDIR)/MESH.{obj,ply,stl,off,glb,gltf}          (prt bake,
#                                       MODE = unshadowed|shadowed|interreflected|glossy;
#                                       BOUNCES applies to interreflected only; glossy images
#                                       take the lobe from RENDER_FLAGS, e.g. --specular 0.3
#                                       --exponent 11)
#     $(OUT)/MESH.MODE.{png,exr}     <- MESH.MODE.prt.npz + the mesh + $(LIGHT)              (prt render)
#     $(OUT)/MESH.MODE.texels.prt.npz and .texels.{png,exr}: the same per texel of a
#                                       TEXELS x TEXELS UV atlas (prt bake --texels, --uv UV)
# The first existing file among the extensions, in that order, is the source. Every prt
# command writes atomically, so a failed step leaves no target and `make -j2` is safe.
#
# The knobs below are prerequisites too: each step's options are kept in a small file under
# $(OUT)/.prt-flags/, rewritten only when they change, so `make BANDS=8` rebakes and
# re-renders what 8 bands change (and `make SPP=8` only re-renders). (`make -n` cannot know
# that a step's options stay the same, so it lists every step as if they had changed.)
#
# prt's own defaults are a picture on the first try: an automatic camera and exposure, ACES
# tone mapping, the map the lighting came from as the background. RENDER_FLAGS overrides
# them (e.g. --exposure -1 --camera 40,15).

PRT      ?= prt
BANDS    ?= 6
SAMPLES  ?= 256
BOUNCES  ?= 2
SPP      ?= 4
WIDTH    ?= 640
HEIGHT   ?= 400
SEED     ?= 1
TEXELS   ?= 512
UV       ?= auto
OUT      ?= out
MESHDIR  ?= scenes
ENVDIR   ?= scenes
LIGHT    ?= $(OUT)/sky.light.npz
PROJECT_FLAGS ?=
BAKE_FLAGS    ?=
RENDER_FLAGS  ?=

#: What `prt project` and `prt bake` read, in the order a source is looked for.
PRT_ENV_EXTS  := exr hdr pfm tif tiff png jpg jpeg
PRT_MESH_EXTS := obj ply stl off glb gltf

# $(call prt_source,DIR,NAME,EXTS): the first DIR/NAME.EXT that exists, else DIR/NAME.<first
# ext> (so that a rule of the includer that generates it, or make's "no rule" message, applies).
prt_source = $(or $(firstword $(wildcard $(foreach e,$(3),$(1)/$(2).$(e)))),$(1)/$(2).$(firstword $(3)))
prt_mesh = $(call prt_source,$(MESHDIR),$(1),$(PRT_MESH_EXTS))

# Each step's options, as its recipe passes them (and as its flags file records them).
PRT_PROJECT_ARGS = --bands $(BANDS) $(PROJECT_FLAGS)
# $(call prt_bake_args,MODE): --bounces only for the mode that has bounces.
prt_bake_args = --mode $(1) --bands $(BANDS) --samples $(SAMPLES) \
    $(if $(filter interreflected,$(1)),--bounces $(BOUNCES)) --seed $(SEED) $(BAKE_FLAGS)
# $(call prt_texel_bake_args,MODE): the same per texel of a TEXELS x TEXELS atlas.
prt_texel_bake_args = $(call prt_bake_args,$(1)) --texels $(TEXELS) --uv $(UV)
PRT_RENDER_ARGS = --spp $(SPP) --width $(WIDTH) --height $(HEIGHT) $(RENDER_FLAGS)

# Including this file must not change the includer's default goal (the first target it
# defines after the include, e.g. `all:`), so remember it and restore it at the end.
_prt_mk_saved_goal := $(.DEFAULT_GOAL)

.SECONDEXPANSION:
.DELETE_ON_ERROR:
# Keep baked files between runs (prt writes atomically, so they are never partial).
.PRECIOUS: $(OUT)/%.prt.npz $(OUT)/%.texels.prt.npz $(OUT)/%.light.npz \
          $(OUT)/.prt-flags/bake.% $(OUT)/.prt-flags/bake-texels.%
.PHONY: prt-force

$(OUT) $(OUT)/.prt-flags:
	mkdir -p $@

# $(call prt_keep,TEXT): a recipe that writes TEXT into the target only when it differs, so
# the target's time changes exactly when its step's options do.
prt_keep = @printf '%s\n' '$(subst ','\'',$(strip $(1)))' | cmp -s - $@ 2>/dev/null \
    || printf '%s\n' '$(subst ','\'',$(strip $(1)))' > $@

$(OUT)/.prt-flags/project: prt-force | $(OUT)/.prt-flags
	$(call prt_keep,$(PRT_PROJECT_ARGS))

$(OUT)/.prt-flags/bake.%: prt-force | $(OUT)/.prt-flags
	$(call prt_keep,$(call prt_bake_args,$*))

$(OUT)/.prt-flags/bake-texels.%: prt-force | $(OUT)/.prt-flags
	$(call prt_keep,$(call prt_texel_bake_args,$*))

$(OUT)/.prt-flags/render: prt-force | $(OUT)/.prt-flags
	$(call prt_keep,$(PRT_RENDER_ARGS))

$(OUT)/%.light.npz: $$(call prt_source,$(ENVDIR),$$*,$(PRT_ENV_EXTS)) \
                    $(OUT)/.prt-flags/project | $(OUT)
	$(PRT) project $< -o $@ $(PRT_PROJECT_ARGS)

# $(basename $*) of "knot.shadowed" is "knot"; $(suffix $*) is ".shadowed".
$(OUT)/%.prt.npz: $$(call prt_mesh,$$(basename $$*)) \
                  $(OUT)/.prt-flags/bake$$(suffix $$*) | $(OUT)
	$(PRT) bake $< -o $@ $(call prt_bake_args,$(patsubst .%,%,$(suffix $*)))

# Per texel: the stem is MESH.MODE (make prefers this rule to the one above: its stem is
# shorter), so the mesh is $(basename $*) and the mode $(suffix $*) again.
$(OUT)/%.texels.prt.npz: $$(call prt_mesh,$$(basename $$*)) \
                         $(OUT)/.prt-flags/bake-texels$$(suffix $$*) | $(OUT)
	$(PRT) bake $< -o $@ $(call prt_texel_bake_args,$(patsubst .%,%,$(suffix $*)))

# One recipe for every image type: the transport is the first prerequisite, the mesh the second.
define prt_render_recipe
$(PRT) render $(word 2,$^) --transport $< --light $(LIGHT) -o $@ $(PRT_RENDER_ARGS)
endef

$(OUT)/%.texels.png: $(OUT)/%.texels.prt.npz $$(call prt_mesh,$$(basename $$*)) $(LIGHT) \
                     $(OUT)/.prt-flags/render
	$(prt_render_recipe)

$(OUT)/%.texels.exr: $(OUT)/%.texels.prt.npz $$(call prt_mesh,$$(basename $$*)) $(LIGHT) \
                     $(OUT)/.prt-flags/render
	$(prt_render_recipe)

$(OUT)/%.png: $(OUT)/%.prt.npz $$(call prt_mesh,$$(basename $$*)) $(LIGHT) \
              $(OUT)/.prt-flags/render
	$(prt_render_recipe)

$(OUT)/%.exr: $(OUT)/%.prt.npz $$(call prt_mesh,$$(basename $$*)) $(LIGHT) \
              $(OUT)/.prt-flags/render
	$(prt_render_recipe)

.DEFAULT_GOAL := $(_prt_mk_saved_goal)
