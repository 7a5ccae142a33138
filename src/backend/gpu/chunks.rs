//! Cutting one gyro's plan into chunks: revolution-aligned runs of window
//! starts, each with the halo its stencil reads, and the work items, pick
//! positions and owned samples of each.

use super::context::Item;
use crate::plan::Plan;

/// Samples per block (and threads per workgroup) in every shader.
pub(crate) const BLOCK: usize = 256;
/// Window starts per `reduce` work item (4 per thread).
pub(crate) const TILE: usize = 4 * BLOCK;
/// Window starts per `reduce_serial` work item (one thread).
pub(crate) const SERIAL_TILE: usize = BLOCK;

/// Where a pick value goes: revolution, quarter, and which of the pick's
/// four interpolation points `sample − 1 … sample + 2` it is (0 … 3; a pick
/// on a sample reads only point 1, the sample itself).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) struct PickSlot {
    pub rev: u32,
    pub quarter: u8,
    pub point: u8,
}

/// One chunk of one gyro.
#[derive(Clone, Debug, Default)]
pub(crate) struct Chunk {
    /// First loaded sample (= the chunk's first window start).
    pub lo: usize,
    /// Samples loaded: the window starts plus the halo.
    pub len: usize,
    /// Samples `[lo, lo + owned)` whose invalid flags this chunk reports; the
    /// chunks' owned ranges partition the channel.
    pub owned: usize,
    /// Work items (chunk-local starts).
    pub items: Vec<Item>,
    /// The revolution (index in the plan) of each item.
    pub item_rev: Vec<u32>,
    /// Chunk-local window starts where y is wanted.
    pub picks: Vec<u32>,
    /// Where each pick value goes.
    pub pick_slots: Vec<PickSlot>,
}

impl Chunk {
    /// Blocks of [`BLOCK`] samples.
    pub fn blocks(&self) -> usize {
        self.len.div_ceil(BLOCK)
    }
}

/// Cuts `plan` into chunks of at most `max_samples` loaded samples and
/// `max_items` work items of at most `tile` window starts. Chunks start at
/// revolution starts, except inside a revolution too long for one chunk.
pub(crate) fn plan_chunks(
    plan: &Plan,
    max_samples: usize,
    max_items: usize,
    tile: usize,
) -> Result<Vec<Chunk>, String> {
    let Some(last) = plan.last_window_start() else {
        return Ok(Vec::new());
    };
    let revs = plan.revolutions();
    if revs.is_empty() {
        return Ok(Vec::new());
    }
    let reach = plan.full().reach();
    let windows_end = last + 1;
    debug_assert_eq!(revs.get(0).start, 0);
    debug_assert_eq!(revs.get(revs.len() - 1).end, windows_end);
    let window_cap = max_samples.saturating_sub(reach);
    if window_cap == 0 {
        return Err(format!(
            "the stencil reaches {reach} samples past a window start, more than a GPU chunk of {max_samples} samples holds"
        ));
    }
    let max_items = max_items.max(1);

    // Boundaries in window starts.
    let mut bounds = vec![revs.get(0).start];
    let mut w = revs.get(0).start;
    let mut r = 0;
    while w < windows_end {
        let mut end = w;
        let mut items = 0;
        while r < revs.len() {
            let seg_end = revs.get(r).end;
            let seg_items = (seg_end - end).div_ceil(tile);
            if seg_end - w <= window_cap && items + seg_items <= max_items {
                end = seg_end;
                items += seg_items;
                r += 1;
                continue;
            }
            if end == w {
                // A revolution longer than a chunk: split it.
                end = (w + window_cap.min(max_items * tile)).min(seg_end);
                if end == seg_end {
                    r += 1;
                }
            }
            break;
        }
        if end == w {
            return Err(format!(
                "internal: the revolutions do not cover window start {w}"
            ));
        }
        bounds.push(end);
        w = end;
    }

    let mut chunks: Vec<Chunk> = bounds
        .windows(2)
        .map(|b| Chunk {
            lo: b[0],
            len: b[1] - b[0] + reach,
            owned: b[1] - b[0],
            ..Chunk::default()
        })
        .collect();
    if let Some(c) = chunks.last_mut() {
        c.owned = plan.channel_len() - c.lo;
        debug_assert_eq!(c.lo + c.len, plan.channel_len());
    }

    // Work items: each revolution's windows intersected with each chunk, in tiles.
    let mut c = 0;
    for (ri, rev) in revs.iter().enumerate() {
        let mut s = rev.start;
        while s < rev.end {
            while bounds[c + 1] <= s {
                c += 1;
            }
            let e = rev.end.min(bounds[c + 1]);
            let chunk = &mut chunks[c];
            let mut t = s;
            while t < e {
                let n = (e - t).min(tile);
                chunk.items.push(Item {
                    start: (t - chunk.lo) as u32,
                    count: n as u32,
                    table_offset: (t - rev.start) as u32,
                    pad: 0,
                });
                chunk.item_rev.push(ri as u32);
                t += n;
            }
            s = e;
        }
    }

    // Picks: each position (the pick's interpolation points, all window
    // starts of the data) goes to the chunk that holds its window start, so
    // the chunk's halo holds its stencil.
    for (ri, rev) in revs.iter().enumerate() {
        for (q, pick) in rev.picks.iter().enumerate() {
            let Some(p) = pick else { continue };
            for pos in p.points() {
                let c = bounds.partition_point(|&b| b <= pos) - 1;
                let chunk = &mut chunks[c];
                chunk.picks.push((pos - chunk.lo) as u32);
                chunk.pick_slots.push(PickSlot {
                    rev: ri as u32,
                    quarter: q as u8,
                    point: (pos + 1 - p.sample) as u8,
                });
            }
        }
    }
    Ok(chunks)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manifest::{GyroEntry, Quantity};

    fn plan(len: usize, rotation_hz: f64, phase0_deg: f64) -> Plan {
        let g = GyroEntry {
            name: "g".into(),
            rotation_hz,
            phase0_deg,
        };
        Plan::new(&g, 100.0, len, Quantity::Angle).expect("plan")
    }

    /// Every window start is in exactly one item, every item in its chunk's
    /// window range, every stencil inside the chunk, owned ranges partition.
    fn check(p: &Plan, chunks: &[Chunk], max_samples: usize) {
        let reach = p.full().reach();
        let mut covered = vec![0u32; p.channel_len()];
        let mut picked = vec![[0u8; 4]; p.revolutions().len()];
        let mut owned_end = 0;
        for c in chunks {
            assert!(c.len <= max_samples, "chunk of {} > {max_samples}", c.len);
            assert_eq!(c.lo, owned_end, "owned ranges partition the channel");
            owned_end = c.lo + c.owned;
            for (it, &r) in c.items.iter().zip(&c.item_rev) {
                let rev = p.revolutions().get(r as usize);
                let first = c.lo + it.start as usize;
                assert_eq!(first - rev.start, it.table_offset as usize);
                let last = first + it.count as usize - 1;
                assert!(first >= rev.start && last < rev.end);
                assert!(last - c.lo + reach < c.len, "stencil leaves the chunk");
                covered[first..=last].iter_mut().for_each(|n| *n += 1);
            }
            for (&pos, slot) in c.picks.iter().zip(&c.pick_slots) {
                assert!(
                    pos as usize + reach < c.len,
                    "pick stencil leaves the chunk"
                );
                // The position is the slot's point of its pick, a window start.
                let pick = p.revolutions().get(slot.rev as usize).picks[slot.quarter as usize]
                    .expect("a listed pick exists");
                let at = c.lo + pos as usize;
                assert_eq!(at + 1, pick.sample + slot.point as usize);
                assert!(pick.points().contains(&at));
                assert!(at <= p.last_window_start().unwrap());
                picked[slot.rev as usize][slot.quarter as usize] |= 1 << slot.point;
            }
        }
        assert_eq!(owned_end, p.channel_len());
        let last = p.last_window_start().unwrap();
        assert!(covered[..=last].iter().all(|&n| n == 1));
        let picks: usize = p
            .revolutions()
            .iter()
            .flat_map(|r| r.picks.into_iter().flatten())
            .map(|pk| pk.points().count())
            .sum();
        assert_eq!(chunks.iter().map(|c| c.picks.len()).sum::<usize>(), picks);
        // Every point of every pick listed once: 4 points, or 1 on a sample.
        for (r, rev) in p.revolutions().iter().enumerate() {
            for (q, pick) in rev.picks.iter().enumerate() {
                let want = match pick {
                    None => 0,
                    Some(pk) if pk.frac == 0.0 => 0b0010,
                    Some(_) => 0b1111,
                };
                assert_eq!(picked[r][q], want, "revolution {r} pick {q}");
            }
        }
    }

    #[test]
    fn chunks_cover_every_window_once() {
        for (len, hz, phase) in [
            (1000, 2.0, 0.0),
            (1003, 1.7, 33.0),
            (5000, -0.3, 190.0),
            (200, 2.0, 10.0),
            // Picks between samples (n = 50, p0 = 0.25 mod 1), and n = 4.
            (1000, 2.0, -1.8),
            (1000, -2.0, 1.8),
            (300, 25.0, 7.0),
        ] {
            let p = plan(len, hz, phase);
            let reach = p.full().reach();
            for max in [reach + 1, reach + 7, 2 * reach + 3, 3 * reach, 10_000] {
                for items in [1, 2, 1000] {
                    for tile in [SERIAL_TILE, TILE] {
                        let chunks = plan_chunks(&p, max, items, tile).expect("chunks");
                        check(&p, &chunks, max);
                    }
                }
            }
        }
    }

    #[test]
    fn too_small_a_chunk_is_an_error() {
        let p = plan(1000, 2.0, 0.0);
        assert!(plan_chunks(&p, p.full().reach(), 10, TILE).is_err());
    }
}
