// Marker spheres as screen-facing impostors: one quad per instance, exact ray-sphere hit and
// depth per fragment. Lengths in mm, project axes (Y up), wgpu clip space (z in 0..1).

struct Globals {
    view: mat4x4<f32>,
    proj: mat4x4<f32>,
    // x: light direction in view space (xyz), w unused
    light: vec4<f32>,
};

@group(0) @binding(0) var<uniform> g: Globals;

struct Instance {
    @location(0) center: vec3<f32>,
    @location(1) radius: f32,
    @location(2) color: vec4<f32>,
};

struct VsOut {
    @builtin(position) clip: vec4<f32>,
    @location(0) view_pos: vec3<f32>,
    @location(1) center_view: vec3<f32>,
    @location(2) radius: f32,
    @location(3) color: vec4<f32>,
};

@vertex
fn vs_main(@builtin(vertex_index) vi: u32, inst: Instance) -> VsOut {
    var corners = array<vec2<f32>, 6>(
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, -1.0), vec2<f32>(1.0, 1.0),
        vec2<f32>(-1.0, -1.0), vec2<f32>(1.0, 1.0), vec2<f32>(-1.0, 1.0),
    );
    let c = (g.view * vec4<f32>(inst.center, 1.0)).xyz;
    // the quad sits in front of the sphere, a little larger than it, so perspective never clips it
    let quad = c + vec3<f32>(corners[vi] * inst.radius * 1.5, inst.radius);
    var out: VsOut;
    out.clip = g.proj * vec4<f32>(quad, 1.0);
    out.view_pos = quad;
    out.center_view = c;
    out.radius = inst.radius;
    out.color = inst.color;
    return out;
}

struct FsOut {
    @location(0) color: vec4<f32>,
    @builtin(frag_depth) depth: f32,
};

@fragment
fn fs_main(in: VsOut) -> FsOut {
    let dir = normalize(in.view_pos);
    let c = in.center_view;
    let b = dot(dir, c);
    let disc = b * b - (dot(c, c) - in.radius * in.radius);
    if (disc < 0.0) {
        discard;
    }
    let t = b - sqrt(disc);
    let hit = dir * t;
    let n = normalize(hit - c);
    let l = normalize(g.light.xyz);
    let diffuse = max(dot(n, l), 0.0);
    let rim = pow(1.0 - max(dot(n, -dir), 0.0), 3.0);
    let shade = 0.35 + 0.65 * diffuse;
    var out: FsOut;
    out.color = vec4<f32>(in.color.rgb * shade + vec3<f32>(rim * 0.25), in.color.a);
    let clip = g.proj * vec4<f32>(hit, 1.0);
    out.depth = clamp(clip.z / clip.w, 0.0, 1.0);
    return out;
}
