// The surface pass: each drawn vertex carries its exit radiance from the radiance pass
// (radiance.vert); the rasteriser interpolates it across the triangle (Gouraud, perspective-
// correct: the barycentrics of the ray through the pixel centre, as prt render's), with what
// the fragment shader needs besides: the UVs of a textured surface (TEXTURED), the albedo,
// normal and position for split-off lights (LIGHTS). The page compiles the variants it uses;
// a CPU rasteriser pays for every interpolated value of every triangle.

uniform mat4 u_viewProj;

in vec3 a_position;
in vec3 a_radiance;
out vec3 v_radiance;
#if TEXTURED
in vec2 a_uv;
out vec2 v_uv;
#endif
#if LIGHTS
in vec3 a_normal;
out vec3 v_normal;
out vec3 v_world;
#if !TEXTURED
in vec3 a_albedo;
out vec3 v_albedo;
#endif
#endif

void main() {
  v_radiance = a_radiance;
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
