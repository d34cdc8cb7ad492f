// The character: linear-blend skinning on the GPU (joint matrices in a storage buffer), then
// the model matrix (character units to mm) and a simple diffuse light.

struct Globals {
    view: mat4x4<f32>,
    proj: mat4x4<f32>,
    light: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;

struct Skin {
    model: mat4x4<f32>,
    color: vec4<f32>,
};

@group(1) @binding(0) var<uniform> skin: Skin;
@group(1) @binding(1) var<storage, read> joints: array<mat4x4<f32>>;

struct VsIn {
    @location(0) pos: vec3<f32>,
    @location(1) normal: vec3<f32>,
    @location(2) joint: vec4<u32>,
    @location(3) weight: vec4<f32>,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) normal_view: vec3<f32>,
};

@vertex
fn vs_main(v: VsIn) -> VsOut {
    let n_joints = arrayLength(&joints);
    var m = mat4x4<f32>(vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0), vec4<f32>(0.0));
    var total = 0.0;
    for (var k = 0u; k < 4u; k = k + 1u) {
        let j = v.joint[k];
        if (j < n_joints) {
            m = m + joints[j] * v.weight[k];
            total = total + v.weight[k];
        }
    }
    if (total <= 0.0) {
        m = mat4x4<f32>(vec4<f32>(1.0, 0.0, 0.0, 0.0), vec4<f32>(0.0, 1.0, 0.0, 0.0),
                        vec4<f32>(0.0, 0.0, 1.0, 0.0), vec4<f32>(0.0, 0.0, 0.0, 1.0));
    }
    let world = skin.model * m * vec4<f32>(v.pos, 1.0);
    let n = (g.view * skin.model * m * vec4<f32>(v.normal, 0.0)).xyz;
    var out: VsOut;
    out.clip = g.proj * g.view * world;
    out.normal_view = n;
    return out;
}

@fragment
fn fs_main(in: VsOut) -> @location(0) vec4<f32> {
    let n = normalize(in.normal_view);
    let l = normalize(g.light.xyz);
    let shade = 0.3 + 0.7 * abs(dot(n, l));
    return vec4<f32>(skin.color.rgb * shade, skin.color.a);
}
