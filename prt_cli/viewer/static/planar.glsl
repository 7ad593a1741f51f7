// The planar layout of per-row data (prt_cli/viewer/glossy.py, PlanarLayout): row i's numbers
// 4p … 4p + 3 are texel (i mod 2048, ⌊i / 2048⌋ mod 2048) of layer p·slices + ⌊i / 2048²⌋ of a
// 2-D texture array — one plane per group of four numbers, one layer per plane and slice.
ivec3 planar(int i, int plane, int slices) {
  return ivec3(i & 2047, (i >> 11) & 2047, plane * slices + (i >> 22));
}
