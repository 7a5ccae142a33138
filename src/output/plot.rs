//! `tilt.svg`: the plot a person looks at first.
//!
//! Hand-written SVG, no plotting crate: a grid of small panels with a
//! shared time axis, 1-2-5 ticks and legends fits in a few hundred
//! dependency-free lines, which beats the build weight of plotters (and its
//! font stack) for this.
//!
//! One row of panels per rotation rate (its gyros together) and one per pair;
//! the columns are θz, θx and the rate offset (a pair: θz, θx and ωz) of the
//! complete, valid revolutions over time. Each series is cut into at most
//! one bucket per horizontal pixel of its panel (fewer when many series
//! share the [`POINT_BUDGET`]) and drawn as the band from each bucket's
//! minimum to its maximum with the line of its means: every revolution lies
//! inside the band (a test checks the buckets against a direct computation),
//! and the file stays under 200 kB whatever the row count. A rate with up to
//! [`MAX_LINES`] gyros draws one band and mean per gyro; with more, one band
//! over all its gyros and the mean of all. At most [`MAX_ROWS`] rows are
//! drawn; the others are named under the grid.

use std::fmt::Write as _;
use std::ops::Range;

use rayon::prelude::*;

use crate::process::Results;
use crate::solve::RevolutionRow;

/// Tableau's ten colours, cycled over the gyros.
pub(crate) const PALETTE: [&str; 10] = [
    "#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#7f7f7f",
    "#bcbd22", "#17becf",
];

const WIDTH: f64 = 1200.0;
const LEFT: f64 = 80.0;
const COLUMNS: usize = 3;
const COLUMN_GAP: f64 = 70.0;
const PANEL_W: f64 = (WIDTH - LEFT - 30.0 - (COLUMNS as f64 - 1.0) * COLUMN_GAP) / COLUMNS as f64;
const TOP: f64 = 70.0;
const PANEL_H: f64 = 150.0;
/// Space above each row for its title and legend.
const ROW_HEAD: f64 = 40.0;
const ROW_GAP: f64 = 36.0;
const BOTTOM: f64 = 60.0;
/// Bucket-points (three each: low, high, mean) across all series; with
/// about 11 bytes per point, ~100 kB of SVG at most (plus ~2 kB of frame
/// and ticks per panel).
const POINT_BUDGET: usize = 9_000;
/// A rate with more gyros than this draws one band and mean over all of them.
const MAX_LINES: usize = 4;
/// Rows of panels drawn at most.
const MAX_ROWS: usize = 12;
/// Legend names longer than this are shortened.
const LEGEND_CHARS: usize = 24;

/// The index of the bucket of `x` among `n` equal buckets over `x_range`
/// (the ends included, in the first and last).
fn bucket_of(x_range: (f64, f64), n: usize, x: f64) -> usize {
    let at = ((x - x_range.0) / (x_range.1 - x_range.0) * n as f64).floor();
    (at.max(0.0) as usize).min(n - 1)
}

/// One bucket's points: their minimum, maximum, sum and count.
#[derive(Clone, Copy, Debug)]
struct Cell {
    lo: f64,
    hi: f64,
    sum: f64,
    count: usize,
}

impl Cell {
    const EMPTY: Cell = Cell {
        lo: f64::INFINITY,
        hi: f64::NEG_INFINITY,
        sum: 0.0,
        count: 0,
    };

    fn mean(&self) -> f64 {
        self.sum / self.count as f64
    }
}

/// A series cut into equal buckets of x: each bucket's min, max and mean.
struct Buckets {
    x_range: (f64, f64),
    cells: Vec<Cell>,
}

impl Buckets {
    fn new(x_range: (f64, f64), n: usize) -> Buckets {
        Buckets {
            x_range,
            cells: vec![Cell::EMPTY; n.max(1)],
        }
    }

    /// Adds a point; a non-finite one is not plotted.
    fn push(&mut self, x: f64, y: f64) {
        if !x.is_finite() {
            return;
        }
        self.push_at(bucket_of(self.x_range, self.cells.len(), x), y);
    }

    /// Adds a point of finite x in bucket `k` (what [`bucket_of`] gives for
    /// these buckets: series with the same range and count share it); a
    /// non-finite y is not plotted.
    fn push_at(&mut self, k: usize, y: f64) {
        if !y.is_finite() {
            return;
        }
        let c = &mut self.cells[k];
        c.lo = c.lo.min(y);
        c.hi = c.hi.max(y);
        c.sum += y;
        c.count += 1;
    }

    /// The runs of consecutive non-empty buckets (an empty one breaks the band).
    fn runs(&self) -> Vec<Range<usize>> {
        let mut runs = Vec::new();
        let mut start = None;
        for (k, c) in self.cells.iter().enumerate() {
            match (c.count > 0, start) {
                (true, None) => start = Some(k),
                (false, Some(s)) => {
                    runs.push(s..k);
                    start = None;
                }
                _ => {}
            }
        }
        if let Some(s) = start {
            runs.push(s..self.cells.len());
        }
        runs
    }

    /// The x of bucket `k`'s centre.
    fn centre(&self, k: usize) -> f64 {
        let w = (self.x_range.1 - self.x_range.0) / self.cells.len() as f64;
        self.x_range.0 + (k as f64 + 0.5) * w
    }

    /// The lowest and highest y, if any point was added.
    fn y_range(&self) -> Option<(f64, f64)> {
        self.cells
            .iter()
            .filter(|c| c.count > 0)
            .fold(None, |acc, c| Some(extend(Some(extend(acc, c.lo)), c.hi)))
    }
}

/// One series of a panel: a band and a mean line in one colour.
struct Series {
    colour: &'static str,
    buckets: Buckets,
}

/// A row of panels: the gyros of one rotation rate, or one pair.
struct Row {
    title: String,
    /// Legend entries: colour and label.
    legend: Vec<(&'static str, String)>,
    /// Axis titles of the three panels.
    axes: [&'static str; COLUMNS],
    /// The series of each panel.
    panels: [Vec<Series>; COLUMNS],
}

const GYRO_AXES: [&str; COLUMNS] = ["θz (µrad)", "θx (µrad)", "rate offset (°/h)"];
const PAIR_AXES: [&str; COLUMNS] = ["θz (µrad)", "θx (µrad)", "ωz (°/h)"];

/// The SVG text of `tilt.svg` for `results`.
pub fn tilt_svg(results: &Results) -> String {
    tilt_svg_with(results, None)
}

/// [`tilt_svg`] with each gyro's range of the rows when known (gyro-major
/// rows, at least one range per gyro: [`crate::process::gyro_ranges`]).
pub(crate) fn tilt_svg_with(results: &Results, ranges: Option<&[Range<usize>]>) -> String {
    let plotted = |r: &&RevolutionRow| r.complete && r.valid && r.mid_s.is_finite();
    // Every pass over the rows (5 M of them at 2 rotations/s) runs on every
    // core; what it computes does not depend on the order (a maximum, a
    // count, a range of finite times), or keeps each series' own order.
    // One pass for the gyro count, the plotted rows' count and their time
    // range (min and max of finite times: the same in any order).
    let (rows_gyros, plotted_rows, row_times) = results
        .rows
        .par_iter()
        .fold(
            || (0usize, 0usize, None),
            |(gyros, count, range), r| {
                let gyros = gyros.max(r.gyro as usize + 1);
                if plotted(&r) {
                    (gyros, count + 1, Some(extend(range, r.mid_s)))
                } else {
                    (gyros, count, range)
                }
            },
        )
        .reduce(
            || (0, 0, None),
            |a, b| (a.0.max(b.0), a.1 + b.1, merge_ranges(a.2, b.2)),
        );
    let times = results
        .pairs
        .iter()
        .filter(|p| p.valid && p.time_s.is_finite())
        .map(|p| p.time_s);
    let times = times.fold(row_times, |acc, x| Some(extend(acc, x)));
    let pair_count = results
        .pairs
        .par_iter()
        .map(|p| p.pair as usize + 1)
        .max()
        .unwrap_or(0);
    let gyro_count = results.gyro_names.len().max(rows_gyros);
    let ranges = match ranges.filter(|r| r.len() >= gyro_count) {
        Some(r) => Some(r[..gyro_count].to_vec()),
        None => crate::process::gyro_ranges(&results.rows, gyro_count),
    };
    let scan = PlotScan {
        gyro_count,
        plotted_rows,
        times,
        pair_count,
    };
    let gyro_points = |g: usize, point: &mut dyn FnMut(&RevolutionRow)| match &ranges {
        Some(ranges) => results.rows[ranges[g].clone()].iter().for_each(point),
        None => results
            .rows
            .iter()
            .filter(|r| r.gyro as usize == g)
            .for_each(point),
    };
    let pair_points =
        |point: &mut dyn FnMut(&crate::solve::PairRow)| results.pairs.iter().for_each(point);
    tilt_svg_of(
        &results.summary,
        &results.gyro_names,
        &scan,
        &gyro_points,
        &pair_points,
    )
}

/// Visits gyro g's rows, in order ([`tilt_svg_of`]).
pub(crate) type GyroPoints<'a> = dyn Fn(usize, &mut dyn FnMut(&RevolutionRow)) + Sync + 'a;
/// Visits every pair row, in order ([`tilt_svg_of`]).
pub(crate) type PairPoints<'a> = dyn Fn(&mut dyn FnMut(&crate::solve::PairRow)) + 'a;

/// What [`tilt_svg_of`] needs to know of all the rows before it draws.
#[derive(Clone, Copy, Debug)]
pub(crate) struct PlotScan {
    /// Gyros (the names', or one more than the largest row's gyro).
    pub gyro_count: usize,
    /// Complete, valid rows with a finite `mid_s`.
    pub plotted_rows: usize,
    /// The range of those rows' `mid_s` and the valid pair rows' finite `time_s`.
    pub times: Option<(f64, f64)>,
    /// One more than the largest pair row's `pair` (0 without pair rows).
    pub pair_count: usize,
}

/// `tilt.svg` from a [`PlotScan`] of the rows and two ways to visit them
/// again: `gyro_points(g, f)` calls `f` with gyro g's rows in order,
/// `pair_points(f)` with every pair row in order (the buckets' sums are then
/// those of one serial pass).
pub(crate) fn tilt_svg_of(
    summary: &crate::process::Summary,
    gyro_names: &[String],
    scan: &PlotScan,
    gyro_points: &GyroPoints<'_>,
    pair_points: &PairPoints<'_>,
) -> String {
    let plotted = |r: &&RevolutionRow| r.complete && r.valid && r.mid_s.is_finite();
    let manifest = &summary.manifest;
    let PlotScan {
        gyro_count,
        plotted_rows,
        times,
        pair_count,
    } = *scan;
    let rate_of = |g: usize| manifest.gyro.get(g).map(|m| m.rotation_hz);
    // The rotation rates, in first-seen order, with their gyros.
    let mut rates: Vec<(Option<f64>, Vec<usize>)> = Vec::new();
    for g in 0..gyro_count {
        let rate = rate_of(g);
        match rates.iter_mut().find(|(r, _)| *r == rate) {
            Some((_, gyros)) => gyros.push(g),
            None => rates.push((rate, vec![g])),
        }
    }
    let pair_count = manifest.pair.len().max(pair_count);
    let total_rows = rates.len() + pair_count;
    let drawn_rates = rates.len().min(MAX_ROWS);
    let drawn_pairs = pair_count.min(MAX_ROWS - drawn_rates);

    // The shared time axis, over everything that will be drawn.
    let x_range = padded_range(times);
    let (time_div, time_unit) = time_unit(x_range.1 - x_range.0);

    // Buckets per series: one per pixel, fewer when many series share the budget.
    let series_per_rate = |gyros: &[usize]| {
        if gyros.len() <= MAX_LINES {
            gyros.len()
        } else {
            1
        }
    };
    let series_count: usize = COLUMNS
        * (rates[..drawn_rates]
            .iter()
            .map(|(_, g)| series_per_rate(g))
            .sum::<usize>()
            + drawn_pairs);
    let buckets = (POINT_BUDGET / (3 * series_count.max(1))).clamp(20, PANEL_W as usize);

    let mut rows: Vec<Row> = Vec::new();
    // Which series of its rate row each gyro feeds (None: not drawn).
    let mut gyro_slot: Vec<Option<(usize, usize)>> = vec![None; gyro_count];
    for (rate, gyros) in &rates[..drawn_rates] {
        let one_each = gyros.len() <= MAX_LINES;
        let colours: Vec<&'static str> = if one_each {
            gyros.iter().map(|&g| PALETTE[g % PALETTE.len()]).collect()
        } else {
            vec!["#333333"]
        };
        let legend = if one_each {
            gyros
                .iter()
                .map(|&g| {
                    let name = gyro_names
                        .get(g)
                        .cloned()
                        .unwrap_or_else(|| format!("gyro {g}"));
                    (PALETTE[g % PALETTE.len()], shorten(&name, LEGEND_CHARS))
                })
                .collect()
        } else {
            vec![("#333333", format!("all {} gyros", gyros.len()))]
        };
        for (k, &g) in gyros.iter().enumerate() {
            gyro_slot[g] = Some((rows.len(), if one_each { k } else { 0 }));
        }
        let panels = std::array::from_fn(|_| {
            colours
                .iter()
                .map(|&colour| Series {
                    colour,
                    buckets: Buckets::new(x_range, buckets),
                })
                .collect()
        });
        let title = match rate {
            Some(r) => format!("{} gyro(s) at {r:+} rotations/s", gyros.len()),
            None => format!("{} gyro(s) not in the manifest", gyros.len()),
        };
        rows.push(Row {
            title,
            legend,
            axes: GYRO_AXES,
            panels,
        });
    }
    let fill = |row: &mut Row, slot: usize, r: &RevolutionRow| {
        if !plotted(&r) || !r.mid_s.is_finite() {
            return;
        }
        // Every gyro series has the same range and bucket count.
        let k = bucket_of(x_range, buckets, r.mid_s);
        for (panel, y) in
            row.panels
                .iter_mut()
                .zip([r.tilt_z_urad, r.tilt_x_urad, r.rate_offset_deg_h])
        {
            panel[slot].buckets.push_at(k, y);
        }
    };
    // Each row of panels is filled from its own gyros' rows, in order (so
    // each bucket's sum is the serial one), the rows of panels in parallel.
    rows.par_iter_mut().enumerate().for_each(|(i, row)| {
        for (g, slot) in gyro_slot.iter().enumerate() {
            if let Some((at, slot)) = *slot
                && at == i
            {
                gyro_points(g, &mut |r| fill(row, slot, r));
            }
        }
    });
    let first_pair_row = rows.len();
    for p in 0..drawn_pairs {
        let name = manifest.pair.get(p).map_or_else(
            || format!("pair {p}"),
            |e| format!("pair {}/{}", e.forward, e.reverse),
        );
        rows.push(Row {
            title: shorten(&name, 60),
            legend: vec![("#111111", "valid revolutions".into())],
            axes: PAIR_AXES,
            panels: std::array::from_fn(|_| {
                vec![Series {
                    colour: "#111111",
                    buckets: Buckets::new(x_range, buckets),
                }]
            }),
        });
    }
    pair_points(&mut |p| {
        let Some(row) = rows.get_mut(first_pair_row + p.pair as usize) else {
            return;
        };
        if (p.pair as usize) >= drawn_pairs || !p.valid {
            return;
        }
        for (panel, y) in row
            .panels
            .iter_mut()
            .zip([p.tilt_z_urad, p.tilt_x_urad, p.omega_z_deg_h])
        {
            panel[0].buckets.push(p.time_s, y);
        }
    });

    let row_h = ROW_HEAD + PANEL_H + ROW_GAP;
    let grid_bottom = TOP + rows.len().max(1) as f64 * row_h;
    let height = (grid_bottom + BOTTOM).ceil();
    let mut svg = String::with_capacity(64 * 1024);
    let _ = writeln!(
        svg,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{WIDTH}" height="{height}" viewBox="0 0 {WIDTH} {height}" font-family="sans-serif" font-size="11">"#
    );
    let _ = writeln!(svg, r#"<rect width="100%" height="100%" fill="white"/>"#);
    let source = summary
        .manifest_path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let _ = writeln!(
        svg,
        r#"<text x="{LEFT}" y="26" font-size="17" font-weight="bold">spinoff: tilt per revolution{}</text>"#,
        if source.is_empty() {
            String::new()
        } else {
            format!(" — {}", xml_escape(&source))
        }
    );
    let _ = writeln!(
        svg,
        r##"<text x="{LEFT}" y="46" fill="#555">{} complete, valid revolutions of {} gyro(s) · backend {} · {} · band: min–max per {} px bucket, line: mean</text>"##,
        plotted_rows,
        gyro_count,
        xml_escape(&summary.backend),
        if summary.earth_corrected {
            "Earth-corrected"
        } else {
            "not Earth-corrected"
        },
        (PANEL_W / buckets as f64).max(1.0).round()
    );
    if rows.is_empty() {
        let _ = writeln!(
            svg,
            r##"<text x="{LEFT}" y="{:.1}" fill="#888">no complete, valid revolutions</text>"##,
            TOP + 40.0
        );
    }
    for (i, row) in rows.iter().enumerate() {
        let top = TOP + i as f64 * row_h;
        draw_row(
            &mut svg,
            row,
            top,
            x_range,
            (time_div, time_unit),
            i + 1 == rows.len(),
        );
    }
    if total_rows > rows.len() {
        let _ = writeln!(
            svg,
            r##"<text x="{LEFT}" y="{:.1}" fill="#555">{} more rotation rate(s) or pair(s) not drawn: the .npy files and summary.json hold them</text>"##,
            grid_bottom + 40.0,
            total_rows - rows.len()
        );
    }
    svg.push_str("</svg>\n");
    svg
}

/// Draws one row: its title and legend, then its three panels.
fn draw_row(
    svg: &mut String,
    row: &Row,
    top: f64,
    x_range: (f64, f64),
    time: (f64, &str),
    x_labels: bool,
) {
    let _ = writeln!(svg, "<g>");
    let _ = writeln!(
        svg,
        r#"<text x="{LEFT}" y="{:.1}" font-size="13" font-weight="bold">{}</text>"#,
        top + 14.0,
        xml_escape(&row.title)
    );
    let mut lx = LEFT + 320.0;
    for (colour, label) in &row.legend {
        let _ = writeln!(
            svg,
            r#"<rect x="{lx:.1}" y="{:.1}" width="14" height="8" fill="{colour}" fill-opacity="0.3" stroke="{colour}"/><text x="{:.1}" y="{:.1}">{}</text>"#,
            top + 6.0,
            lx + 18.0,
            top + 14.0,
            xml_escape(label)
        );
        lx += 30.0 + 7.0 * label.chars().count() as f64;
    }
    let panel_top = top + ROW_HEAD;
    for (c, (axis, series)) in row.axes.iter().zip(&row.panels).enumerate() {
        let left = LEFT + c as f64 * (PANEL_W + COLUMN_GAP);
        draw_panel(svg, axis, series, left, panel_top, x_range, time, x_labels);
    }
    let _ = writeln!(svg, "</g>");
}

/// Draws one panel: frame, grid, ticks, axis title, bands and mean lines.
#[allow(clippy::too_many_arguments)]
fn draw_panel(
    svg: &mut String,
    axis: &str,
    series: &[Series],
    left: f64,
    top: f64,
    x_range: (f64, f64),
    (time_div, time_unit): (f64, &str),
    x_labels: bool,
) {
    let y_data = series
        .iter()
        .filter_map(|s| s.buckets.y_range())
        .fold(None, |acc, (lo, hi)| {
            Some(extend(Some(extend(acc, lo)), hi))
        });
    let has_data = y_data.is_some();
    let (y_lo, y_hi, y_step) = nice_axis(padded_range(y_data));
    let bottom = top + PANEL_H;
    let sx = |x: f64| left + (x - x_range.0) / (x_range.1 - x_range.0) * PANEL_W;
    let sy = |y: f64| bottom - (y - y_lo) / (y_hi - y_lo) * PANEL_H;
    let _ = writeln!(
        svg,
        r##"<rect x="{left:.1}" y="{top:.1}" width="{PANEL_W:.1}" height="{PANEL_H}" fill="none" stroke="#333"/>"##
    );
    for y in ticks(y_lo, y_hi, y_step) {
        let py = sy(y);
        let _ = writeln!(
            svg,
            r##"<line x1="{left:.1}" y1="{py:.1}" x2="{:.1}" y2="{py:.1}" stroke="#ddd"/><text x="{:.1}" y="{:.1}" text-anchor="end">{}</text>"##,
            left + PANEL_W,
            left - 5.0,
            py + 4.0,
            tick_label(y, y_step)
        );
    }
    let (t_lo, t_hi) = (x_range.0 / time_div, x_range.1 / time_div);
    let t_step = nice_step((t_hi - t_lo) * 5.0 / 3.0);
    for t in ticks(t_lo, t_hi, t_step) {
        let px = sx(t * time_div);
        let _ = write!(
            svg,
            r##"<line x1="{px:.1}" y1="{top:.1}" x2="{px:.1}" y2="{bottom:.1}" stroke="#eee"/>"##
        );
        if x_labels {
            let _ = write!(
                svg,
                r#"<text x="{px:.1}" y="{:.1}" text-anchor="middle">{}</text>"#,
                bottom + 15.0,
                tick_label(t, t_step)
            );
        }
        svg.push('\n');
    }
    if x_labels {
        let _ = writeln!(
            svg,
            r#"<text x="{:.1}" y="{:.1}" text-anchor="middle">time ({time_unit})</text>"#,
            left + PANEL_W / 2.0,
            bottom + 34.0
        );
    }
    let (ax, ay) = (left - 52.0, top + PANEL_H / 2.0);
    let _ = writeln!(
        svg,
        r#"<text x="{ax:.1}" y="{ay:.1}" text-anchor="middle" transform="rotate(-90 {ax:.1} {ay:.1})">{axis}</text>"#
    );
    if !has_data {
        let _ = writeln!(
            svg,
            r##"<text x="{:.1}" y="{:.1}" text-anchor="middle" fill="#888">no valid revolutions</text>"##,
            left + PANEL_W / 2.0,
            top + PANEL_H / 2.0
        );
    }
    for s in series {
        let b = &s.buckets;
        let half = 0.5 * (x_range.1 - x_range.0) / b.cells.len() as f64;
        for run in b.runs() {
            // Bucket centres, or a lone bucket's two edges.
            let xs: Vec<(usize, f64)> = if run.len() == 1 {
                let k = run.start;
                vec![(k, b.centre(k) - half), (k, b.centre(k) + half)]
            } else {
                run.map(|k| (k, b.centre(k))).collect()
            };
            // The band: the highs left to right, the lows back.
            let _ = write!(
                svg,
                r#"<polygon fill="{}" fill-opacity="0.25" stroke="none" points=""#,
                s.colour
            );
            for &(k, x) in &xs {
                let _ = write!(svg, "{:.1},{:.1} ", sx(x), sy(b.cells[k].hi));
            }
            for &(k, x) in xs.iter().rev() {
                let _ = write!(svg, "{:.1},{:.1} ", sx(x), sy(b.cells[k].lo));
            }
            svg.pop();
            svg.push_str("\"/>\n");
            let _ = write!(
                svg,
                r#"<polyline fill="none" stroke="{}" stroke-width="1.2" points=""#,
                s.colour
            );
            for &(k, x) in &xs {
                let _ = write!(svg, "{:.1},{:.1} ", sx(x), sy(b.cells[k].mean()));
            }
            svg.pop();
            svg.push_str("\"/>\n");
        }
    }
}

/// Grows `(lo, hi)` to include `x`.
pub(crate) fn extend(acc: Option<(f64, f64)>, x: f64) -> (f64, f64) {
    match acc {
        None => (x, x),
        Some((lo, hi)) => (lo.min(x), hi.max(x)),
    }
}

/// The range covering both (for a parallel fold of [`extend`]).
fn merge_ranges(a: Option<(f64, f64)>, b: Option<(f64, f64)>) -> Option<(f64, f64)> {
    match (a, b) {
        (None, x) | (x, None) => x,
        (Some(a), Some((lo, hi))) => Some(extend(Some(extend(Some(a), lo)), hi)),
    }
}

/// A non-empty, finite range: `(0, 1)` without data, widened around a single value.
fn padded_range(range: Option<(f64, f64)>) -> (f64, f64) {
    match range {
        Some((lo, hi)) if lo.is_finite() && hi.is_finite() && hi > lo => (lo, hi),
        Some((v, _)) if v.is_finite() => {
            let pad = if v == 0.0 { 1.0 } else { v.abs() * 0.1 };
            (v - pad, v + pad)
        }
        _ => (0.0, 1.0),
    }
}

/// A 1-2-5 step giving about five intervals over `span`.
fn nice_step(span: f64) -> f64 {
    let raw = span / 5.0;
    let mag = 10f64.powf(raw.log10().floor());
    let norm = raw / mag;
    let unit = if norm < 1.5 {
        1.0
    } else if norm < 3.0 {
        2.0
    } else if norm < 7.0 {
        5.0
    } else {
        10.0
    };
    unit * mag
}

/// The range widened to whole steps of a nice step, and that step.
fn nice_axis((lo, hi): (f64, f64)) -> (f64, f64, f64) {
    let step = nice_step(hi - lo);
    let (a, b) = ((lo / step).floor() * step, (hi / step).ceil() * step);
    if b > a { (a, b, step) } else { (lo, hi, step) }
}

/// The multiples of `step` within `[lo, hi]` (with a little slack for rounding).
fn ticks(lo: f64, hi: f64, step: f64) -> Vec<f64> {
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (first..=last).take(100).map(|k| k as f64 * step).collect()
}

/// A tick value with as many decimals as its step needs.
fn tick_label(value: f64, step: f64) -> String {
    let decimals = (-(step.log10() + 1e-9).floor()).clamp(0.0, 15.0) as usize;
    let text = format!("{value:.decimals$}");
    match text.strip_prefix('-') {
        Some(rest) if rest.bytes().all(|b| b == b'0' || b == b'.') => rest.to_string(),
        _ => text,
    }
}

/// Seconds per display unit and its name, for a time span in seconds.
fn time_unit(span_s: f64) -> (f64, &'static str) {
    if span_s < 600.0 {
        (1.0, "s")
    } else if span_s < 36_000.0 {
        (60.0, "min")
    } else if span_s < 10.0 * 86_400.0 {
        (3600.0, "h")
    } else {
        (86_400.0, "d")
    }
}

/// At most `max` characters, with an ellipsis when shortened.
fn shorten(text: &str, max: usize) -> String {
    if text.chars().count() <= max {
        text.to_string()
    } else {
        let mut s: String = text.chars().take(max - 1).collect();
        s.push('…');
        s
    }
}

/// Escapes text for XML content and attributes; control characters that XML
/// 1.0 forbids become U+FFFD.
pub(crate) fn xml_escape(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            '\t' | '\n' | '\r' => out.push(c),
            c if (c as u32) < 0x20 => out.push('\u{FFFD}'),
            c => out.push(c),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nice_steps_are_1_2_5() {
        assert_eq!(nice_step(10.0), 2.0);
        assert_eq!(nice_step(1.0), 0.2);
        assert_eq!(nice_step(37.0), 10.0);
        assert_eq!(nice_step(22.0), 5.0);
        assert_eq!(nice_step(0.0031), 0.0005);
        assert_eq!(nice_axis((0.3, 9.7)), (0.0, 10.0, 2.0));
        assert_eq!(ticks(0.0, 1.0, 0.2).len(), 6);
        assert_eq!(tick_label(0.6000000000000001, 0.2), "0.6");
        assert_eq!(tick_label(-1e-17, 0.5), "0.0");
        assert_eq!(tick_label(1500.0, 500.0), "1500");
    }

    #[test]
    fn ranges_never_degenerate() {
        assert_eq!(padded_range(None), (0.0, 1.0));
        assert_eq!(padded_range(Some((0.0, 0.0))), (-1.0, 1.0));
        let (lo, hi) = padded_range(Some((5.0, 5.0)));
        assert!(lo < 5.0 && hi > 5.0);
    }

    /// The buckets' min, max, mean and count, against a direct computation
    /// over the points of each bucket; every point lies inside its bucket's
    /// envelope.
    #[test]
    fn buckets_are_the_min_max_and_mean_of_their_points() {
        let x_range = (0.0, 10.0);
        let n = 37;
        let points: Vec<(f64, f64)> = (0..5000)
            .map(|i| {
                let x = (i as f64 * 0.618_033_988_75).fract() * 10.0;
                (x, (x * 3.0).sin() * 50.0 + (i % 13) as f64)
            })
            .filter(|(x, _)| !(4.0..5.0).contains(x)) // an empty stretch
            .chain([(10.0, 7.0), (0.0, -3.0)]) // both ends
            .collect();
        let mut b = Buckets::new(x_range, n);
        for &(x, y) in &points {
            b.push(x, y);
        }
        b.push(3.0, f64::NAN); // not plotted
        for (k, bucket) in b.cells.iter().enumerate() {
            let inside: Vec<f64> = points
                .iter()
                .filter(|(x, _)| bucket_of(x_range, n, *x) == k)
                .map(|p| p.1)
                .collect();
            assert_eq!(bucket.count, inside.len(), "bucket {k}");
            if inside.is_empty() {
                continue;
            }
            let lo = inside.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = inside.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let mean = inside.iter().sum::<f64>() / inside.len() as f64;
            assert_eq!((bucket.lo, bucket.hi), (lo, hi), "bucket {k}");
            // (The same sum in another order: a few ulps.)
            assert!((bucket.mean() - mean).abs() <= 1e-12 * mean.abs().max(1.0));
            assert!(inside.iter().all(|&y| bucket.lo <= y && y <= bucket.hi));
        }
        // Every point is in its bucket's envelope (the ends included).
        for &(x, y) in &points {
            let c = &b.cells[bucket_of(x_range, n, x)];
            assert!(c.lo <= y && y <= c.hi, "({x}, {y})");
        }
        // The empty stretch breaks the runs.
        let runs = b.runs();
        assert!(runs.len() >= 2, "{runs:?}");
        assert!(
            runs.iter()
                .all(|r| b.cells[r.clone()].iter().all(|c| c.count > 0))
        );
    }

    #[test]
    fn escapes_markup_and_controls() {
        assert_eq!(
            xml_escape("a<b>&\"c'\u{1}"),
            "a&lt;b&gt;&amp;&quot;c&apos;\u{FFFD}"
        );
    }
}
