// spinoff GPU backend, the stencil: y = D/4 at every window start of a chunk,
// D = (theta(i+2h) - theta(i)) - 2 (theta(i+h) - theta(i)), with
// theta(i+L) = theta[j] + w0 (theta[j-1] - theta[j]) + w2 (theta[j+1] - theta[j])
//              + w3 (theta[j+2] - theta[j]),  j = i + floor(L),
// for a fractional lag (the reference's cubic Lagrange, differences taken
// from theta[j] as base), theta[j] - theta[i] alone for a whole one.
//
// `reduce`: one workgroup per work item (a run of at most 1024 window starts
// of one revolution), a tree reduction of y cos(beta k), y sin(beta k), y^2 and
// theta(i+2h) - theta(i) into one `Partial`. The weights come from the host's
// f64 table `trig` (never WGSL sin/cos, specified only to 2^-11); the host
// rotates the sums by each revolution's start phase and adds partials in f64.
// `reduce_serial`: the same sums, one thread per work item (at most 256
// window starts) and no barriers: for short revolutions, where a workgroup
// would idle, and for CPU emulations, where barriers are expensive.
// `picks`: y at the listed window starts.
//
// Precision (src/gpu/mod.rs derives the bound): every first difference
// theta[a] - theta[b] is carried as an unevaluated f32 sum hi + lo, exact for
// f32 and integer samples (TwoSum; integer differences split at bit 8), with
// the wrap correction -k P applied through the split period P = P_hi + P_lo
// (Sterbenz: hi - k P_hi is exact when the true difference is small). `one`
// is 1.0 from the uniform: multiplying by it stops a compiler from folding
// TwoSum's error term to zero under algebraic rewriting.
//
// Samples: `<f4` and `<i4` one per word, `<i2` two per word (low half first),
// `DF` (f64 input, rate, delta-angle: theta rebuilt on the host in f64) as
// (hi, lo) f32 pairs already in radians and unwrapped.

// WG, FMT_*, Params: shaders/common.wgsl, prepended by the host.


struct Item {
    start: u32,
    count: u32,
    table_offset: u32,
    pad: u32,
}

// Every sum as an unevaluated (hi, lo) pair of exact products: the fit
// residual is the difference of sum y^2 and the fitted energy, which cancels
// almost completely, so plain f32 sums (error ~1e-7 of sum y^2) would leave
// sqrt(1e-7 sum y^2 / n) in it (0.01 to 0.03 uRad for a 300 uRad tilt), and
// products rounded to f32 each on its own would leave ~1e-4 of the tilt
// (0.95 uRad at 0.01 rad).
struct Partial {
    y_cos: vec2<f32>,
    y_sin: vec2<f32>,
    y2: vec2<f32>,
    rate: vec2<f32>,
}

@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> samples: array<u32>;
@group(0) @binding(2) var<storage, read> wrap_local: array<i32>;
@group(0) @binding(3) var<storage, read> wrap_prefix: array<i32>;
@group(0) @binding(4) var<storage, read> trig: array<vec2<f32>>;
@group(0) @binding(5) var<storage, read> items: array<Item>;
@group(0) @binding(6) var<storage, read_write> partials: array<Partial>;
@group(0) @binding(7) var<storage, read> pick_pos: array<u32>;
@group(0) @binding(8) var<storage, read_write> pick_out: array<f32>;

// a + b = s + e exactly (Knuth's TwoSum).
fn two_sum(a: f32, b: f32) -> vec2<f32> {
    let s = a + b;
    let bp = s - a * params.one;
    let ap = s - bp;
    return vec2<f32>(s, (a - ap) + (b - bp));
}

// a = hi + lo, each half with at most 12 significant bits (Veltkamp's
// split, 4097 = 2^12 + 1; `one` as in two_sum).
fn split(a: f32) -> vec2<f32> {
    let t = 4097.0 * a;
    let hi = t - (t - a * params.one);
    return vec2<f32>(hi, a - hi);
}

// a * b = p + e exactly (Dekker's product): every partial product of the
// halves is exact, so contracting any of them into an FMA changes nothing.
fn two_prod(a: f32, b: f32) -> vec2<f32> {
    let p = a * b;
    let x = split(a);
    let y = split(b);
    return vec2<f32>(p, ((x.x * y.x - p) + x.x * y.y + x.y * y.x) + x.y * y.y);
}

// (hi, lo) + (hi, lo), renormalised.
fn df_add(a: vec2<f32>, b: vec2<f32>) -> vec2<f32> {
    let s = two_sum(a.x, b.x);
    return two_sum(s.x, s.y + (a.y + b.y));
}

fn finite_bits(bits: u32) -> bool {
    return (bits & 0x7f800000u) != 0x7f800000u;
}

fn sample_f32(k: u32) -> f32 {
    let bits = samples[k];
    return select(0.0, bitcast<f32>(bits), finite_bits(bits));
}

fn sample_int(k: u32) -> i32 {
    if (params.format == FMT_I32) {
        return bitcast<i32>(samples[k]);
    }
    let word = bitcast<i32>(samples[k >> 1u]);
    return extractBits(word, (k & 1u) * 16u, 16u);
}

// Chunk-local wrap count M[i] (prep.wgsl).
fn wraps(i: u32) -> i32 {
    return wrap_local[i] + wrap_prefix[i / WG];
}

// theta[a] - theta[b] as hi + lo: stored units for native input, radians for DF.
fn diff(a: u32, b: u32) -> vec2<f32> {
    if (params.format == FMT_DF) {
        let s = two_sum(bitcast<f32>(samples[2u * a]), -bitcast<f32>(samples[2u * b]));
        let lo = bitcast<f32>(samples[2u * a + 1u]) - bitcast<f32>(samples[2u * b + 1u]);
        return vec2<f32>(s.x, s.y + lo);
    }
    var d: vec2<f32>;
    if (params.format == FMT_F32) {
        d = two_sum(sample_f32(a), -sample_f32(b));
    } else {
        // Wrapping i32 difference, split so that both halves are exact in f32.
        let n = sample_int(a) - sample_int(b);
        let hi = n & ~255i;
        d = vec2<f32>(f32(hi), f32(n - hi));
    }
    if (params.wrap != 0u) {
        let k = f32(wraps(a) - wraps(b));
        let s = two_sum(d.x, -k * params.period_hi);
        d = vec2<f32>(s.x, s.y + (d.y - k * params.period_lo));
    }
    return d;
}

fn collapse(d: vec2<f32>) -> f32 {
    return d.x + d.y;
}

// theta(i + lag) - theta(i).
fn lag_diff(i: u32, whole: u32, fractional: bool, w: vec4<f32>) -> vec2<f32> {
    let j = i + whole;
    let d = diff(j, i);
    if (!fractional) {
        return d;
    }
    let t = w.x * collapse(diff(j - 1u, j)) + w.z * collapse(diff(j + 1u, j)) + w.w * collapse(diff(j + 2u, j));
    return vec2<f32>(d.x, d.y + t);
}

struct Stencil {
    y: f32,
    rate: vec2<f32>,
}

fn stencil(i: u32) -> Stencil {
    let a = lag_diff(i, params.half_whole, (params.frac_mask & 1u) != 0u, params.half_w);
    let b = lag_diff(i, params.full_whole, (params.frac_mask & 2u) != 0u, params.full_w);
    let s = two_sum(b.x, -2.0 * a.x);
    let y = (s.x + (s.y + (b.y - 2.0 * a.y))) * 0.25;
    return Stencil(y, b);
}

var<workgroup> sh_yc: array<vec2<f32>, WG>;
var<workgroup> sh_ys: array<vec2<f32>, WG>;
var<workgroup> sh_y2: array<vec2<f32>, WG>;
var<workgroup> sh_rate: array<vec2<f32>, WG>;

// The (hi, lo) sums of one window start's terms, added to `acc`.
struct Sums {
    yc: vec2<f32>,
    ys: vec2<f32>,
    y2: vec2<f32>,
    rate: vec2<f32>,
}

fn add_terms(acc: Sums, s: Stencil, t: vec2<f32>) -> Sums {
    return Sums(
        df_add(acc.yc, two_prod(s.y, t.x)),
        df_add(acc.ys, two_prod(s.y, t.y)),
        df_add(acc.y2, two_prod(s.y, s.y)),
        df_add(acc.rate, s.rate),
    );
}

@compute @workgroup_size(256)
fn reduce(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let index = wid.x + wid.y * params.groups_x;
    if (index >= params.n_items) {
        return;
    }
    let item = items[index];
    let zero = vec2<f32>(0.0, 0.0);
    var acc = Sums(zero, zero, zero, zero);
    for (var k = lid; k < item.count; k = k + WG) {
        acc = add_terms(acc, stencil(item.start + k), trig[item.table_offset + k]);
    }
    sh_yc[lid] = acc.yc;
    sh_ys[lid] = acc.ys;
    sh_y2[lid] = acc.y2;
    sh_rate[lid] = acc.rate;
    workgroupBarrier();
    for (var stride = WG / 2u; stride > 0u; stride = stride >> 1u) {
        if (lid < stride) {
            sh_yc[lid] = df_add(sh_yc[lid], sh_yc[lid + stride]);
            sh_ys[lid] = df_add(sh_ys[lid], sh_ys[lid + stride]);
            sh_y2[lid] = df_add(sh_y2[lid], sh_y2[lid + stride]);
            sh_rate[lid] = df_add(sh_rate[lid], sh_rate[lid + stride]);
        }
        workgroupBarrier();
    }
    if (lid == 0u) {
        partials[index] = Partial(sh_yc[0], sh_ys[0], sh_y2[0], sh_rate[0]);
    }
}

@compute @workgroup_size(256)
fn reduce_serial(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let index = (wid.x + wid.y * params.groups_x) * WG + lid;
    if (index >= params.n_items) {
        return;
    }
    let item = items[index];
    let zero = vec2<f32>(0.0, 0.0);
    var acc = Sums(zero, zero, zero, zero);
    for (var k = 0u; k < item.count; k = k + 1u) {
        acc = add_terms(acc, stencil(item.start + k), trig[item.table_offset + k]);
    }
    partials[index] = Partial(acc.yc, acc.ys, acc.y2, acc.rate);
}

@compute @workgroup_size(256)
fn picks(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let p = (wid.x + wid.y * params.groups_x) * WG + lid;
    if (p >= params.n_picks) {
        return;
    }
    pick_out[p] = stencil(pick_pos[p]).y;
}
