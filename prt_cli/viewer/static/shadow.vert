// Depth of the mesh seen from a light (an orthographic view along −d over the bounding sphere).
uniform mat4 u_lightClip;
in vec3 a_position;
void main() { gl_Position = u_lightClip * vec4(a_position, 1.0); }
