// The pulled geometry: the surface drawn unindexed, 3 corners per triangle, each corner pulling
// its vertex and its triangle from textures (surface.vert's PULLED variant). The glossy term
// needs each fragment's triangle — its three corners' transport rows and the fragment's
// barycentrics — and a per-texel transport each corner's atlas UV, which an indexed draw cannot
// give a fragment (a vertex shared by several triangles has one set of outputs).
//
// Textures (planar layout, glutil.js), made once per scene: unit 7 faces (RGB32UI: plane 0 the
// three drawn vertices, plane 1 their transport rows), unit 8 points (RGBA32F: plane 0 the
// position and whether the triangles whose last corner it is are wound as their fronts (data.py:
// split_provoking), 1 the normal, 2 the albedo or (u, v, 0), 3 the radiance pass's result,
// copied there for the per-vertex glossy surface).

import { PLANAR_WIDTH, SLICE_ROWS, bytesOf, planarLayout, planarTexels, planarTexture,
         sliceHeight } from "./glutil.js";

export const UNIT = { faces: 7, points: 8 };

/** Copy `buffer` (rows × RGBA float32, in the planar layout's row order) into plane `plane`
 *  of the planar texture `tex` (layout `L`): on the GPU, no read-back. `unit`: where to bind. */
export function copyIntoPlane(gl, unit, tex, L, plane, buffer) {
  gl.activeTexture(gl.TEXTURE0 + unit);
  gl.bindTexture(gl.TEXTURE_2D_ARRAY, tex);
  gl.bindBuffer(gl.PIXEL_UNPACK_BUFFER, buffer);
  gl.pixelStorei(gl.UNPACK_ALIGNMENT, 4);
  for (let s = 0; s < L.slices; s++) {
    gl.texSubImage3D(gl.TEXTURE_2D_ARRAY, 0, 0, 0, plane * L.slices + s, PLANAR_WIDTH,
                     sliceHeight(L, s), 1, gl.RGBA, gl.FLOAT, s * SLICE_ROWS * 16);
  }
  gl.bindBuffer(gl.PIXEL_UNPACK_BUFFER, null);
  gl.activeTexture(gl.TEXTURE0);
}

export class PulledGeometry {
  constructor(gl, scene) {
    this.gl = gl;
    this.scene = scene;
    this.tex = null;
  }

  /** The faces and points textures (made on first use). */
  textures() {
    if (this.tex) return this.tex;
    const gl = this.gl, a = this.scene.arrays, h = this.scene.header;
    const drawn = a.position.length / 3, faces = a.index.length / 3;
    const rows = a.vid ? Uint32Array.from(a.index, (d) => a.vid[d]) : a.index;
    const faceL = planarLayout(faces, 2), pointL = planarLayout(drawn, 4);
    const faceData = new Uint32Array(faceL.layers * faceL.height * PLANAR_WIDTH * 3);
    const half = faceData.length / 2;
    faceData.set(planarTexels(Uint32Array, a.index, faces, 3, 1, 3));
    faceData.set(planarTexels(Uint32Array, rows, faces, 3, 1, 3), half);
    const third = h.texture ? Float32Array.from({ length: drawn * 3 },
      (_, k) => (k % 3 === 2 ? 0 : a.uv[(k / 3 | 0) * 2 + (k % 3)])) : a.albedo;
    const constant = h.mesh.winding === "disagrees" ? 0 : 1;
    const first = Float32Array.from({ length: drawn * 4 }, (_, k) => (k % 4 === 3
      ? (a.agree ? a.agree[k >> 2] : constant) : a.position[(k >> 2) * 3 + (k % 4)]));
    const plane = pointL.height * PLANAR_WIDTH * 4 * pointL.slices;
    const pointData = new Float32Array(4 * plane);
    pointData.set(planarTexels(Float32Array, first, drawn, 4, 1, 4), 0);
    [a.normal, third].forEach((values, p) => {
      pointData.set(planarTexels(Float32Array, values, drawn, 3, 1, 4), (p + 1) * plane);
    });
    const faceTex = planarTexture(gl, UNIT.faces, faceL, faceData,
                                  { internal: gl.RGB32UI, format: gl.RGB_INTEGER, type: gl.UNSIGNED_INT });
    const pointTex = planarTexture(gl, UNIT.points, pointL, pointData);
    this.tex = { faceTex, pointTex, faceL, pointL, faces,
                 bytes: bytesOf(faceL, 12) + bytesOf(pointL, 16) };
    return this.tex;
  }

  /** GPU bytes of the textures (0 before they are made). */
  bytes() { return this.tex ? this.tex.bytes : 0; }

  /** Copy the radiance pass's buffer (drawn vertices × RGBA float32, rows padded to whole
   *  texture rows) into the points' plane 3. */
  copyRadiance(buffer) {
    const g = this.textures();
    copyIntoPlane(this.gl, UNIT.points, g.pointTex, g.pointL, 3, buffer);
  }

  /** Bind the textures for program `p` (a PULLED surface variant); returns the corners to
   *  draw (3 per triangle). */
  bind(p) {
    const gl = this.gl, g = this.textures();
    gl.activeTexture(gl.TEXTURE0 + UNIT.faces);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, g.faceTex);
    gl.activeTexture(gl.TEXTURE0 + UNIT.points);
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, g.pointTex);
    gl.activeTexture(gl.TEXTURE0);
    gl.uniform1i(p.u.u_faces, UNIT.faces);
    gl.uniform1i(p.u.u_points, UNIT.points);
    gl.uniform1i(p.u.u_faceSlices, g.faceL.slices);
    gl.uniform1i(p.u.u_pointSlices, g.pointL.slices);
    return g.faces * 3;
  }
}
