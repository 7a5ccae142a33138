//! The host's f64 assembly of each revolution's statistics from the chunks'
//! partial sums, picks and per-block invalid counts, rotated and
//! interpolated by the host [`crate::phase`] module.

use super::*;

/// Non-finite samples in `[a, b]`, counted on the host.
pub(super) fn count_invalid(channel: &Channel<'_>, a: usize, b: usize) -> u64 {
    (a..=b).filter(|&i| !channel.raw(i).is_finite()).count() as u64
}

/// The channel's per-block invalid counts as sorted segments.
pub(super) struct Segments {
    pub(super) start: Vec<usize>,
    pub(super) prefix: Vec<u64>,
    pub(super) len: usize,
}

impl Segments {
    pub(super) fn new(job: &Job<'_, '_>) -> Segments {
        let mut start = Vec::new();
        let mut prefix = vec![0u64];
        for (chunk, blocks) in job.chunks.iter().zip(&job.blocks) {
            let owned_blocks = chunk.owned.div_ceil(BLOCK);
            for b in 0..owned_blocks {
                start.push(chunk.lo + b * BLOCK);
                let n = blocks.get(b).copied().unwrap_or(0) as u64;
                prefix.push(prefix[prefix.len() - 1] + n);
            }
        }
        Segments {
            start,
            prefix,
            len: job.channel.len,
        }
    }

    pub(super) fn count(&self, i: usize) -> u64 {
        self.prefix[i + 1] - self.prefix[i]
    }

    pub(super) fn end(&self, i: usize) -> usize {
        self.start.get(i + 1).copied().unwrap_or(self.len)
    }

    /// Non-finite samples in `[a, b]`: block counts inside, exact host counts
    /// in the edge blocks that hold any.
    pub(super) fn invalid(&self, channel: &Channel<'_>, a: usize, b: usize) -> u64 {
        if self.start.is_empty() {
            return count_invalid(channel, a, b);
        }
        let ia = self.start.partition_point(|&s| s <= a) - 1;
        let ib = self.start.partition_point(|&s| s <= b) - 1;
        let edge = |i: usize, lo: usize, hi: usize| {
            if self.count(i) == 0 {
                0
            } else {
                count_invalid(channel, lo, hi)
            }
        };
        if ia == ib {
            return edge(ia, a, b);
        }
        edge(ia, a, self.end(ia) - 1)
            + (self.prefix[ib] - self.prefix[ia + 1])
            + edge(ib, self.start[ib], b)
    }
}

/// Turns one channel's accumulators into the reference's statistics (f64),
/// rotated and interpolated by the host [`phase`] module.
pub(super) fn assemble(job: &Job<'_, '_>) -> Vec<RevStats> {
    let plan = job.plan;
    let scale = job.format.scale(job.channel);
    let segments = Segments::new(job);
    let mut rotation = Rotation::default();
    plan.revolutions()
        .iter()
        .zip(&job.acc)
        .map(|(rev, acc)| {
            let r = rotation.of(&job.table, &rev);
            // The device weights with the f32 table; the solve's normal
            // matrix is the f64 table's (`PhaseTable::to_f64_weights`).
            let [y_cos, y_sin] = job
                .table
                .to_f64_weights(rev.end - rev.start, [acc.y_cos, acc.y_sin]);
            let [sum_y_cos, sum_y_sin] = PhaseTable::rotate([y_cos * scale, y_sin * scale], r);
            let mut picks = [f64::NAN; 4];
            for (q, pick) in rev.picks.iter().enumerate() {
                if let Some(p) = pick {
                    // Point j of the pick is window start `sample − 1 + j`.
                    let y = &acc.picks[q];
                    picks[q] = scale * phase::interpolate_pick(p, |i| y[i + 1 - p.sample]);
                }
            }
            RevStats {
                sum_y_cos,
                sum_y_sin,
                sum_y2: acc.y2 * scale * scale,
                picks,
                rate_sum: acc.rate * scale,
                invalid: segments.invalid(job.channel, rev.footprint.0, rev.footprint.1),
            }
        })
        .collect()
}

/// The phase table as (cos βk, sin βk) f32 pairs for the device, one per
/// window-start offset of the plan's longest revolution.
pub(super) fn trig(table: &PhaseTable, plan: &Plan) -> Vec<[f32; 2]> {
    let len = plan.revolutions().max_window_starts().max(1);
    table.cos32()[..len]
        .iter()
        .zip(&table.sin32()[..len])
        .map(|(&c, &s)| [c, s])
        .collect()
}
