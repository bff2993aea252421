#version 330
// Ground grid, skeleton lines and joint markers: world-space points with a colour each.
uniform mat4 view_proj;
uniform float point_size;

in vec3 in_position;
in vec4 in_color;

out vec4 v_color;

void main() {
    v_color = in_color;
    gl_Position = view_proj * vec4(in_position, 1.0);
    gl_PointSize = point_size;
}
