// Lambert shading of instanced unit meshes under one directional light plus ambient.

struct Camera {
    view_projection: mat4x4<f32>,
    // xyz: unit vector towards the light.
    light_direction: vec4<f32>,
    // x: ambient strength, y: diffuse strength.
    light_strength: vec4<f32>,
};

@group(0) @binding(0) var<uniform> camera: Camera;

struct VertexIn {
    @location(0) position: vec3<f32>,
    @location(1) normal: vec3<f32>,
};

struct InstanceIn {
    @location(2) model_0: vec4<f32>,
    @location(3) model_1: vec4<f32>,
    @location(4) model_2: vec4<f32>,
    @location(5) model_3: vec4<f32>,
    @location(6) normal_0: vec4<f32>,
    @location(7) normal_1: vec4<f32>,
    @location(8) normal_2: vec4<f32>,
    @location(9) colour: vec4<f32>,
};

struct VertexOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal: vec3<f32>,
    @location(1) colour: vec3<f32>,
};

@vertex
fn vs_main(vertex: VertexIn, instance: InstanceIn) -> VertexOut {
    let model = mat4x4<f32>(instance.model_0, instance.model_1, instance.model_2, instance.model_3);
    let normal_matrix = mat3x3<f32>(instance.normal_0.xyz, instance.normal_1.xyz, instance.normal_2.xyz);
    var out: VertexOut;
    out.clip = camera.view_projection * model * vec4<f32>(vertex.position, 1.0);
    out.normal = normal_matrix * vertex.normal;
    out.colour = instance.colour.rgb;
    return out;
}

@fragment
fn fs_main(in: VertexOut) -> @location(0) vec4<f32> {
    let lambert = max(dot(normalize(in.normal), camera.light_direction.xyz), 0.0);
    let shade = camera.light_strength.x + camera.light_strength.y * lambert;
    return vec4<f32>(min(in.colour * shade, vec3<f32>(1.0)), 1.0);
}
