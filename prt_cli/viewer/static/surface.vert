// The surface pass: each drawn vertex carries its exit radiance from the radiance pass
// (radiance.vert); the rasteriser interpolates it across the triangle (Gouraud, perspective-
// correct: the barycentrics of the ray through the pixel centre, as prt render's), with the
// albedo, UVs, normal and position the fragment shader needs.

uniform mat4 u_viewProj;

in vec3 a_position;
in vec3 a_normal;
in vec3 a_albedo;
in vec2 a_uv;
in vec3 a_radiance;

out vec3 v_radiance;
out vec3 v_albedo;
out vec2 v_uv;
out vec3 v_normal;
out vec3 v_world;

void main() {
  v_radiance = a_radiance;
  v_albedo = a_albedo;
  v_uv = a_uv;
  v_normal = a_normal;
  v_world = a_position;
  gl_Position = u_viewProj * vec4(a_position, 1.0);
}
