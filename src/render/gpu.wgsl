// kestrel's drone-camera shading on the GPU: the same model as src/render/mod.rs and the CPU
// ray caster (Lambert sun + ambient, checker and value-noise textures in surface metres).

#import bevy_pbr::forward_io::VertexOutput

struct Surface {
    // shade, texture kind (0 flat, 1 checker, 2 noise), texture size or scale (m), contrast
    look: vec4<f32>,
    // shape kind (0 floor, 1 cylinder, 2 box), centre x, centre z, radius (m)
    shape: vec4<f32>,
    // box axis x, box axis z, top height (m), unused
    frame: vec4<f32>,
    // unit vector towards the sun (x, y, z), sun intensity
    sun: vec4<f32>,
    // ambient, unused ×3
    ambient: vec4<f32>,
}

@group(#{MATERIAL_BIND_GROUP}) @binding(0) var<uniform> surface: Surface;

fn lattice_hash(x: i32, y: i32) -> f32 {
    var h = (bitcast<u32>(x) * 0x8DA6B343u) ^ (bitcast<u32>(y) * 0xD8163841u);
    h = h ^ (h >> 13u);
    h = h * 0x2C1B3C6Du;
    h = h ^ (h >> 12u);
    return f32(h & 0xFFFFu) / 65535.0;
}

fn value_noise(u: f32, v: f32) -> f32 {
    let iu = floor(u);
    let iv = floor(v);
    let fu = u - iu;
    let fv = v - iv;
    let su = fu * fu * (3.0 - 2.0 * fu);
    let sv = fv * fv * (3.0 - 2.0 * fv);
    let a = i32(iu);
    let b = i32(iv);
    let top = lattice_hash(a, b) + (lattice_hash(a + 1, b) - lattice_hash(a, b)) * su;
    let bottom = lattice_hash(a, b + 1) + (lattice_hash(a + 1, b + 1) - lattice_hash(a, b + 1)) * su;
    return top + (bottom - top) * sv;
}

fn texture_factor(u: f32, v: f32) -> f32 {
    let kind = surface.look.y;
    let size = surface.look.z;
    let contrast = surface.look.w;
    if kind > 1.5 {
        return 1.0 + contrast * (value_noise(u / size, v / size) - 0.5);
    }
    if kind > 0.5 {
        let sum = i32(floor(u / size)) + i32(floor(v / size));
        let parity = f32(((sum % 2) + 2) % 2);
        return 1.0 + contrast * (parity - 0.5);
    }
    return 1.0;
}

@fragment
fn fragment(in: VertexOutput) -> @location(0) vec4<f32> {
    let p = in.world_position.xyz;
    let mesh_normal = normalize(in.world_normal);
    let kind = surface.shape.x;
    let centre = surface.shape.yz;
    var n = vec3<f32>(0.0, 1.0, 0.0);
    var uv = p.xz;
    let on_top = kind > 0.5 && mesh_normal.y > 0.5;
    if kind > 1.5 && !on_top {
        // Box side: the face's own horizontal coordinate about the centre, then height.
        let ax = surface.frame.xy;
        let az = vec2<f32>(-ax.y, ax.x);
        let rel = p.xz - centre;
        n = mesh_normal;
        if abs(dot(n.xz, ax)) > abs(dot(n.xz, az)) {
            uv = vec2<f32>(dot(rel, az), p.y);
        } else {
            uv = vec2<f32>(dot(rel, ax), p.y);
        }
    } else if kind > 0.5 && !on_top {
        // Cylinder side: the exact radial normal, arc length around the axis, then height.
        let radial = normalize(p.xz - centre);
        n = vec3<f32>(radial.x, 0.0, radial.y);
        uv = vec2<f32>(surface.shape.w * atan2(radial.y, radial.x), p.y);
    }
    let albedo = surface.look.x * texture_factor(uv.x, uv.y);
    let light = surface.ambient.x + surface.sun.w * max(dot(n, surface.sun.xyz), 0.0);
    let gray = clamp(albedo * light, 0.0, 1.0);
    return vec4<f32>(gray, gray, gray, 1.0);
}
