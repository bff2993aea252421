#version 330
// Linear-blend skinning: 4 influences per vertex, skinning matrices uploaded per frame.
layout(std140) uniform Bones { mat4 bones[256]; };
layout(std140) uniform Tints { vec4 tints[256]; };

uniform mat4 view_proj;

in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in ivec4 in_joints;
in vec4 in_weights;

out vec3 v_world;
out vec3 v_normal;
out vec2 v_uv;
out vec4 v_tint;

void main() {
    mat4 skin = in_weights.x * bones[in_joints.x] + in_weights.y * bones[in_joints.y]
              + in_weights.z * bones[in_joints.z] + in_weights.w * bones[in_joints.w];
    vec4 world = skin * vec4(in_position, 1.0);
    v_world = world.xyz;
    v_normal = mat3(skin) * in_normal;
    v_uv = in_uv;
    v_tint = in_weights.x * tints[in_joints.x] + in_weights.y * tints[in_joints.y]
           + in_weights.z * tints[in_joints.z] + in_weights.w * tints[in_joints.w];
    gl_Position = view_proj * world;
}
