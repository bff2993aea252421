#version 330
// Lit shading of the skinned character; optional base-colour texture, torque tint and ghost alpha.
uniform sampler2D base_texture;
uniform bool use_texture;
uniform vec4 base_color;
uniform vec3 light_dir;
uniform float alpha;
uniform float tint_amount;

in vec3 v_world;
in vec3 v_normal;
in vec2 v_uv;
in vec4 v_tint;

out vec4 f_color;

void main() {
    vec3 n = normalize(v_normal);
    if (!gl_FrontFacing) n = -n;
    vec4 albedo = use_texture ? texture(base_texture, v_uv) * base_color : base_color;
    vec3 rgb = mix(albedo.rgb, v_tint.rgb, clamp(v_tint.a * tint_amount, 0.0, 1.0));
    float diffuse = max(dot(n, -normalize(light_dir)), 0.0);
    float sky = 0.5 + 0.5 * n.y;
    vec3 color = rgb * (0.3 + 0.25 * sky + 0.6 * diffuse);
    f_color = vec4(color, alpha);
}
