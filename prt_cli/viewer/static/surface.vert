// The surface pass: each drawn vertex carries its exit radiance from the radiance pass
// (radiance.vert); the rasteriser interpolates it across the triangle (Gouraud, perspective-
// correct: the barycentrics of the ray through the pixel centre, as prt render's), with what
// the fragment shader needs besides: the UVs of a textured surface (TEXTURED), the albedo,
// normal and position for split-off lights (LIGHTS). The page compiles the variants it uses;
// a CPU rasteriser pays for every interpolated value of every triangle.
//
// GLOSSY: the glossy term needs each pixel's triangle — its three corners' transport rows and
// the pixel's barycentrics — which an indexed draw cannot give a fragment (a vertex shared by
// several triangles has one set of outputs). So the glossy variant draws 3·F unindexed corners
// and pulls each corner's vertex from textures (u_faces: each face's drawn vertices and
// transport rows; u_points: each drawn vertex's position, normal, albedo or UV, and the
// radiance pass's result, copied there), all in the planar layout (planar.glsl); the corner
// k = gl_VertexID mod 3 of face ⌊gl_VertexID / 3⌋ passes the unit vector e_k, which the
// rasteriser interpolates into the pixel's barycentrics.

// TEXEL (a per-texel transport, conventions §11) is pulled the same way: each corner passes its
// face corner's atlas UV (u_cornerUV, per corner 3f + k), which the rasteriser interpolates
// into the fragment's atlas UV; the radiance is the fragment's (atlas.glsl), not the corners'.
//
// Every variant passes which way the triangle's winding relates to its front (v_agree, flat:
// the last corner's, data.py's split_provoking), so that the fragment knows its side as prt
// render does (conventions §12); TWO_SIDED also the back's radiance from its own pass.

#define PULLED (GLOSSY || TEXEL)
#define ALBEDO ((LIGHTS || PULLED) && !TEXTURED)

uniform mat4 u_viewProj;

flat out float v_agree;
#if !TEXEL
out vec3 v_radiance;
#endif
#if TWO_SIDED && !TEXEL
out vec3 v_backRadiance;
#endif
#if TEXTURED
out vec2 v_uv;
#endif
#if LIGHTS || GLOSSY
out vec3 v_normal;
out vec3 v_world;
#endif
#if ALBEDO
out vec3 v_albedo;
#endif
#if TEXEL
out vec2 v_atlas;
uniform highp sampler2DArray u_cornerUV;   // each face corner's atlas UV (planar, 3f + k)
uniform int u_cornerSlices;
#endif

#if PULLED
uniform highp usampler2DArray u_faces;   // plane 0 (a, b, c) drawn vertices, plane 1 transport rows
uniform highp sampler2DArray u_points;   // planes: (position, agree), normal, albedo | (u, v, 0), radiance
uniform int u_faceSlices;
uniform int u_pointSlices;
#if GLOSSY && !TEXEL
flat out ivec3 v_rows;
out vec3 v_bary;
#endif

void main() {
  int f = gl_VertexID / 3, k = gl_VertexID - 3 * f;
  uvec4 ids = texelFetch(u_faces, planar(f, 0, u_faceSlices), 0);
  int d = int(k == 0 ? ids.x : (k == 1 ? ids.y : ids.z));
#if GLOSSY && !TEXEL
  v_rows = ivec3(texelFetch(u_faces, planar(f, 1, u_faceSlices), 0).xyz);
  v_bary = vec3(k == 0 ? 1.0 : 0.0, k == 1 ? 1.0 : 0.0, k == 2 ? 1.0 : 0.0);
#endif
#if TEXEL
  v_atlas = texelFetch(u_cornerUV, planar(gl_VertexID, 0, u_cornerSlices), 0).xy;
#endif
  vec4 first = texelFetch(u_points, planar(d, 0, u_pointSlices), 0);
  vec3 position = first.xyz;
  v_agree = texelFetch(u_points, planar(int(ids.z), 0, u_pointSlices), 0).w;
#if LIGHTS || GLOSSY
  v_normal = texelFetch(u_points, planar(d, 1, u_pointSlices), 0).xyz;
  v_world = position;
#endif
  vec3 third = texelFetch(u_points, planar(d, 2, u_pointSlices), 0).xyz;
#if !TEXEL
  v_radiance = texelFetch(u_points, planar(d, 3, u_pointSlices), 0).xyz;
#endif
#if TEXTURED
  v_uv = third.xy;
#else
  v_albedo = third;
#endif
  gl_Position = u_viewProj * vec4(position, 1.0);
}

#else
in vec3 a_position;
in vec3 a_radiance;
in float a_agree;
#if TWO_SIDED
in vec3 a_backRadiance;
#endif
#if TEXTURED
in vec2 a_uv;
#endif
#if LIGHTS
in vec3 a_normal;
#if !TEXTURED
in vec3 a_albedo;
#endif
#endif

void main() {
  v_radiance = a_radiance;
  v_agree = a_agree;
#if TWO_SIDED
  v_backRadiance = a_backRadiance;
#endif
#if TEXTURED
  v_uv = a_uv;
#endif
#if LIGHTS
  v_normal = a_normal;
  v_world = a_position;
#if !TEXTURED
  v_albedo = a_albedo;
#endif
#endif
  gl_Position = u_viewProj * vec4(a_position, 1.0);
}
#endif
