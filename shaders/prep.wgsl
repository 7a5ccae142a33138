// spinoff GPU backend, pass 1 and 2 over one chunk of native samples
// (`<f4`, `<i4`, `<i2` angle input).
//
// `prep`, one workgroup per block of 256 samples:
//   - m[i], the whole wrap periods the reference's unwrap removes between
//     samples i-1 and i: floor((x[i] - x[i-1]) / P + 1/2) (src/backend/reference.rs,
//     `wrap`), 0 at the chunk's first sample and when the input does not wrap;
//     scanned inside the block (inclusive) into `wrap_local`, the block's total
//     into `block_wraps`;
//   - the number of non-finite `<f4` samples among the chunk's owned samples
//     into `block_invalid` (a bit test: WGSL may assume that floats are finite,
//     so `isNan` is not trusted).
// `prep_serial`: the same, one thread per block and no barriers (CPU
// emulations, where barriers are expensive, and short revolutions).
// `block_scan`, one workgroup: the exclusive prefix of `block_wraps` into
// `wrap_prefix`, so that M[i] = wrap_local[i] + wrap_prefix[i / 256] is the
// chunk-local wrap count and theta[a] - theta[b] = x[a] - x[b] - P (M[a] - M[b])
// holds exactly as in the reference's f64 unwrap.
//
// Integer wrap counts are exact; nothing here rounds.

// WG, FMT_*, Params: shaders/common.wgsl, prepended by the host.


@group(0) @binding(0) var<uniform> params: Params;
@group(0) @binding(1) var<storage, read> samples: array<u32>;
@group(0) @binding(2) var<storage, read_write> wrap_local: array<i32>;
@group(0) @binding(3) var<storage, read_write> block_wraps: array<i32>;
@group(0) @binding(4) var<storage, read_write> block_invalid: array<u32>;
@group(0) @binding(5) var<storage, read_write> wrap_prefix: array<i32>;

var<workgroup> sh_m: array<i32, WG>;
var<workgroup> sh_bad: array<u32, WG>;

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

// m[i] for i >= 1.
fn wrap_step(i: u32) -> i32 {
    var x: f32;
    if (params.format == FMT_F32) {
        x = sample_f32(i) - sample_f32(i - 1u);
    } else {
        x = f32(sample_int(i) - sample_int(i - 1u));
    }
    return i32(floor(x * params.inv_period + 0.5));
}

@compute @workgroup_size(256)
fn prep(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let block = wid.x + wid.y * params.groups_x;
    if (block >= params.blocks) {
        return;
    }
    let i = block * WG + lid;
    var m = 0i;
    var bad = 0u;
    if (i < params.len) {
        if (params.wrap != 0u && i > 0u) {
            m = wrap_step(i);
        }
        if (params.format == FMT_F32 && i < params.owned && !finite_bits(samples[i])) {
            bad = 1u;
        }
    }
    sh_m[lid] = m;
    sh_bad[lid] = bad;
    workgroupBarrier();
    // Hillis-Steele inclusive scan of both.
    for (var off = 1u; off < WG; off = off << 1u) {
        var tm = 0i;
        var tb = 0u;
        if (lid >= off) {
            tm = sh_m[lid - off];
            tb = sh_bad[lid - off];
        }
        workgroupBarrier();
        sh_m[lid] = sh_m[lid] + tm;
        sh_bad[lid] = sh_bad[lid] + tb;
        workgroupBarrier();
    }
    if (i < params.len) {
        wrap_local[i] = sh_m[lid];
    }
    if (lid == WG - 1u) {
        block_wraps[block] = sh_m[lid];
        block_invalid[block] = sh_bad[lid];
    }
}

@compute @workgroup_size(256)
fn prep_serial(@builtin(workgroup_id) wid: vec3<u32>, @builtin(local_invocation_index) lid: u32) {
    let block = (wid.x + wid.y * params.groups_x) * WG + lid;
    if (block >= params.blocks) {
        return;
    }
    let first = block * WG;
    let last = min(first + WG, params.len);
    var m = 0i;
    var bad = 0u;
    for (var i = first; i < last; i = i + 1u) {
        if (params.wrap != 0u && i > 0u) {
            m = m + wrap_step(i);
        }
        wrap_local[i] = m;
        if (params.format == FMT_F32 && i < params.owned && !finite_bits(samples[i])) {
            bad = bad + 1u;
        }
    }
    block_wraps[block] = m;
    block_invalid[block] = bad;
}

var<workgroup> sh_total: array<i32, WG>;

@compute @workgroup_size(256)
fn block_scan(@builtin(local_invocation_index) lid: u32) {
    let per = (params.blocks + WG - 1u) / WG;
    let lo = min(lid * per, params.blocks);
    let hi = min(lo + per, params.blocks);
    var total = 0i;
    for (var b = lo; b < hi; b = b + 1u) {
        total = total + block_wraps[b];
    }
    sh_total[lid] = total;
    workgroupBarrier();
    for (var off = 1u; off < WG; off = off << 1u) {
        var t = 0i;
        if (lid >= off) {
            t = sh_total[lid - off];
        }
        workgroupBarrier();
        sh_total[lid] = sh_total[lid] + t;
        workgroupBarrier();
    }
    var run = sh_total[lid] - total;
    for (var b = lo; b < hi; b = b + 1u) {
        wrap_prefix[b] = run;
        run = run + block_wraps[b];
    }
}
