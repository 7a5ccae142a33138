// spinoff GPU backend: the declarations every pass shares, prepended to
// prep.wgsl and stencil.wgsl by the host (src/backend/gpu/mod.rs, PREP_WGSL and
// STENCIL_WGSL). `Params` is the host's `context::Params` (#[repr(C)]);
// tests/gpu.rs checks the layout against it.

const WG: u32 = 256u;
const FMT_F32: u32 = 0u;
const FMT_I32: u32 = 1u;
const FMT_I16: u32 = 2u;
const FMT_DF: u32 = 3u;

struct Params {
    half_w: vec4<f32>,
    full_w: vec4<f32>,
    len: u32,
    owned: u32,
    blocks: u32,
    format: u32,
    wrap: u32,
    half_whole: u32,
    full_whole: u32,
    frac_mask: u32,
    n_items: u32,
    n_picks: u32,
    groups_x: u32,
    pad0: u32,
    period_hi: f32,
    period_lo: f32,
    inv_period: f32,
    one: f32,
}
