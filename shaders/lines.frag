#version 330
uniform bool round_points;

in vec4 v_color;
out vec4 f_color;

void main() {
    if (round_points) {
        vec2 d = gl_PointCoord - vec2(0.5);
        if (dot(d, d) > 0.25) discard;
    }
    f_color = v_color;
}
