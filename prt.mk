# prt.mk — reusable pattern rules for PRT pipelines. Include it from your own Makefile:
#
#     PRT := prt                 # or .venv/bin/prt
#     BANDS := 4
#     include /path/to/prt.mk
#     all: out/mymesh.shadowed.png
#
# Naming convention (the stem carries the mesh name and the transport mode):
#     $(OUT)/NAME.light.npz          <- $(ENVDIR)/NAME.{exr,hdr,pfm,tif,tiff,png,jpg,jpeg}  (prt project)
#     $(OUT)/MESH.MODE.prt.npz       <- $(MESHDIR)/MESH.{obj,ply,stl,off,glb,gltf}          (prt bake,
#                                       MODE = unshadowed|shadowed|interreflected|glossy;
#                                       glossy ignores BOUNCES; its images take the lobe from
#                                       RENDER_FLAGS, e.g. --specular 0.3 --exponent 11)
#     $(OUT)/MESH.MODE.{png,exr}     <- MESH.MODE.prt.npz + the mesh + $(LIGHT)              (prt render)
#     $(OUT)/MESH.MODE.texels.prt.npz and .texels.{png,exr}: the same per texel of a
#                                       TEXELS x TEXELS UV atlas (prt bake --texels, --uv UV)
# The first existing file among the extensions, in that order, is the source. Every prt
# command writes atomically, so a failed step leaves no target and `make -j2` is safe.

PRT      ?= prt
BANDS    ?= 4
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

# Including this file must not change the includer's default goal (the first target it
# defines after the include, e.g. `all:`), so remember it and restore it at the end.
_prt_mk_saved_goal := $(.DEFAULT_GOAL)

.SECONDEXPANSION:
.DELETE_ON_ERROR:
# Keep baked files between runs (prt writes atomically, so they are never partial).
.PRECIOUS: $(OUT)/%.prt.npz $(OUT)/%.texels.prt.npz $(OUT)/%.light.npz

$(OUT):
	mkdir -p $@

$(OUT)/%.light.npz: $$(call prt_source,$(ENVDIR),$$*,$(PRT_ENV_EXTS)) | $(OUT)
	$(PRT) project $< -o $@ --bands $(BANDS) $(PROJECT_FLAGS)

# $(basename $*) of "knot.shadowed" is "knot"; $(suffix $*) is ".shadowed".
$(OUT)/%.prt.npz: $$(call prt_mesh,$$(basename $$*)) | $(OUT)
	$(PRT) bake $< -o $@ --mode $(patsubst .%,%,$(suffix $*)) --bands $(BANDS) \
	    --samples $(SAMPLES) --bounces $(BOUNCES) --seed $(SEED) $(BAKE_FLAGS)

# Per texel: the stem is MESH.MODE (make prefers this rule to the one above: its stem is
# shorter), so the mesh is $(basename $*) and the mode $(suffix $*) again.
$(OUT)/%.texels.prt.npz: $$(call prt_mesh,$$(basename $$*)) | $(OUT)
	$(PRT) bake $< -o $@ --mode $(patsubst .%,%,$(suffix $*)) --texels $(TEXELS) --uv $(UV) \
	    --bands $(BANDS) --samples $(SAMPLES) --bounces $(BOUNCES) --seed $(SEED) $(BAKE_FLAGS)

# One recipe for every image type: the transport is the first prerequisite, the mesh the second.
define prt_render_recipe
$(PRT) render $(word 2,$^) --transport $< --light $(LIGHT) -o $@ \
    --spp $(SPP) --width $(WIDTH) --height $(HEIGHT) $(RENDER_FLAGS)
endef

$(OUT)/%.texels.png: $(OUT)/%.texels.prt.npz $$(call prt_mesh,$$(basename $$*)) $(LIGHT)
	$(prt_render_recipe)

$(OUT)/%.texels.exr: $(OUT)/%.texels.prt.npz $$(call prt_mesh,$$(basename $$*)) $(LIGHT)
	$(prt_render_recipe)

$(OUT)/%.png: $(OUT)/%.prt.npz $$(call prt_mesh,$$(basename $$*)) $(LIGHT)
	$(prt_render_recipe)

$(OUT)/%.exr: $(OUT)/%.prt.npz $$(call prt_mesh,$$(basename $$*)) $(LIGHT)
	$(prt_render_recipe)

.DEFAULT_GOAL := $(_prt_mk_saved_goal)
