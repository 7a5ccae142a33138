//! The plan of one gyro: samples per revolution, the lags h and 2h, the phase,
//! and the revolutions with everything a backend needs to index them
//! (DESIGN §1). All index arithmetic lives here, so every backend reads the
//! same windows and the same pick instants.
//!
//! # Conventions
//! - Sample `i` is at time `t = i / fs`.
//! - The phase is `φ(t) = ωr·t + φ0` with the signed `ωr = 2π·rotation_hz`.
//! - `n = fs / |rotation_hz|` samples per revolution (not necessarily whole);
//!   the lags are `h = n/2` and `2h = n` samples.
//! - Revolution `k` holds the window starts `i` with `p_k ≤ i < p_{k+1}`, where
//!   `p_k = p_0 + k·n` and `p_0` is the first phase-0 instant at `t ≥ 0`
//!   (in samples, fractional). Window starts before `p_0` form a leading
//!   partial revolution with index −1. A revolution is complete when every
//!   one of its window starts has its whole stencil (up to `i + 2h`, plus the
//!   interpolation points) inside the data; the first incomplete revolution
//!   after the complete ones is kept as a trailing partial one.
//! - The quarter-phase picks of a revolution are at the instants where its own
//!   phase is 0, π/2, π, 3π/2. For a reverse gyro (ωr < 0) "π/2" is reached
//!   3T/4 after phase 0 (METHOD §4).

use std::f64::consts::TAU;

use crate::manifest::{GyroEntry, Quantity};

/// A lag in samples, split into whole and fractional parts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lag {
    /// Whole samples.
    whole: usize,
    /// Fractional part in [0, 1); exactly 0 for an integer lag.
    frac: f64,
}

impl Lag {
    /// Splits `samples` into whole and fractional parts; a value within
    /// 1e-9 relative of an integer is taken as that integer, so that e.g.
    /// `100 / 0.1` counts as the integer 1000.
    ///
    /// Panics unless `samples` is finite and in [0, 2⁵²): the kernels index
    /// with `whole` and weight with `frac`, so a lag is valid by construction.
    pub fn new(samples: f64) -> Lag {
        assert!(
            samples.is_finite() && (0.0..4_503_599_627_370_496.0).contains(&samples),
            "a lag must be a finite number of samples in [0, 2^52), not {samples}"
        );
        let rounded = samples.round();
        if (samples - rounded).abs() <= 1e-9 * samples.max(1.0) {
            Lag {
                whole: rounded as usize,
                frac: 0.0,
            }
        } else {
            Lag {
                whole: samples.floor() as usize,
                frac: samples - samples.floor(),
            }
        }
    }

    /// Whole samples of the lag.
    #[inline]
    pub fn whole(&self) -> usize {
        self.whole
    }

    /// Fractional part of the lag, in [0, 1); exactly 0 for an integer lag.
    #[inline]
    pub fn frac(&self) -> f64 {
        self.frac
    }

    /// The lag in samples.
    pub fn samples(&self) -> f64 {
        self.whole as f64 + self.frac
    }

    /// Whether the lag falls between samples (needs interpolation).
    pub fn is_fractional(&self) -> bool {
        self.frac != 0.0
    }

    /// How far past `i + whole` the stencil reaches: 0 for an integer lag, 2
    /// for the 4-point interpolation at `i + whole − 1 … i + whole + 2`.
    pub fn reach(&self) -> usize {
        self.whole + if self.is_fractional() { 2 } else { 0 }
    }

    /// 4-point cubic Lagrange weights for the points `whole − 1 … whole + 2`
    /// evaluated at `whole + frac` ([`cubic_weights`] of `frac`; error bound
    /// there).
    pub fn cubic_weights(&self) -> [f64; 4] {
        cubic_weights(self.frac)
    }
}

/// 4-point cubic Lagrange weights for the points `−1, 0, 1, 2` evaluated at
/// `u` in [0, 1): the one interpolation of the crate, for the fractional lags
/// ([`Lag::cubic_weights`]) and the quarter-phase picks ([`Pick::cubic_weights`]).
///
/// Error bound: |f(x) − p(x)| ≤ max|f⁗|·Δ⁴·max|(u+1)u(u−1)(u−2)|/4! ≤
/// (3/128)·max|f⁗|·Δ⁴ (the maximum at u = ½). For a sinusoid of amplitude A
/// at ω sampled at fs, that is A·(ω/fs)⁴·3/128: 5.9·10⁻⁶·A at 2 rotations/s
/// and 100 Hz. Constants, ramps, parabolas and cubics are interpolated
/// exactly. The weights sum to 1 (to rounding).
pub fn cubic_weights(u: f64) -> [f64; 4] {
    [
        -u * (u - 1.0) * (u - 2.0) / 6.0,
        (u + 1.0) * (u - 1.0) * (u - 2.0) / 2.0,
        -(u + 1.0) * u * (u - 2.0) / 2.0,
        (u + 1.0) * u * (u - 1.0) / 6.0,
    ]
}

/// Where a quarter-phase pick falls: the instant `sample + frac`, at which
/// y is interpolated from the window starts `sample − 1 … sample + 2` with
/// the lags' 4-point cubic ([`Pick::cubic_weights`], applied by
/// [`crate::phase::interpolate_pick`]); just `y[sample]` when `frac` is 0.
///
/// Why the cubic: the linear interpolation between `sample` and
/// `sample + 1` errs by up to max|y''|·Δ²/8, for the sinusoid y = A·cos φ a
/// relative (ω·Δt)²/8 of A (2.0·10⁻³ at 2 rotations/s and 100 Hz, 0.4 µrad
/// of a 200 µrad tilt); the cubic's bound is (3/128)·(ω·Δt)⁴ of A
/// (5.9·10⁻⁶ there), far below the sensors' noise.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pick {
    /// The window start at or before the instant (at least 1 when `frac` is
    /// not 0, so that `sample − 1` exists).
    pub sample: usize,
    /// Position of the instant between `sample` and `sample + 1`, in [0, 1).
    pub frac: f64,
}

impl Pick {
    /// The window starts the pick reads: `sample − 1 ..= sample + 2`, or
    /// just `sample` when the instant falls on it.
    pub fn points(&self) -> std::ops::RangeInclusive<usize> {
        if self.frac == 0.0 {
            self.sample..=self.sample
        } else {
            self.sample - 1..=self.sample + 2
        }
    }

    /// The weights of y at `sample − 1 … sample + 2` ([`cubic_weights`] of
    /// `frac`).
    pub fn cubic_weights(&self) -> [f64; 4] {
        cubic_weights(self.frac)
    }
}

/// One revolution of one gyro.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Revolution {
    /// Revolution number, counted from the first phase-0 instant; −1 for the
    /// leading partial revolution.
    pub index: i64,
    /// First window start.
    pub start: usize,
    /// One past the last window start.
    pub end: usize,
    /// Whether every window start of the revolution is present.
    pub complete: bool,
    /// Sample position (fractional) of this revolution's phase-0 instant, `p_k`.
    pub phase_zero: f64,
    /// `start − p_k`: how far (samples) the first window start falls after
    /// the phase-0 instant. With a whole number of samples per revolution it
    /// is computed from the exact split `p_k = (p₀ int + k·n) + p₀ frac`, so
    /// every complete revolution has the same one (the f64 `phase_zero` of
    /// a revolution far into a recording is rounded at 10⁻⁹ of a sample).
    pub lead: f64,
    /// The quarter-phase picks at phase 0, π/2, π, 3π/2 (`None` where a
    /// window start the pick reads, [`Pick::points`], is not in the data).
    pub picks: [Option<Pick>; 4],
    /// First and last sample (inclusive) that any window or pick of the
    /// revolution reads; invalid samples are counted in this range.
    pub footprint: (usize, usize),
}

/// The processing plan of one gyro.
///
/// Its fields are private and it is made only by [`Plan::new`], because the
/// kernels' index arithmetic (and the `SAFETY` arguments of the f32 kernel)
/// rely on what `new` establishes: `n ≥ 4`, `h = n/2` and `2h = n` split by
/// [`Lag::new`], and revolutions that fit the channel's length. A plan
/// cannot be edited into an inconsistent one:
///
/// ```compile_fail
/// # use spinoff::{plan::Plan, manifest::{GyroEntry, Quantity}};
/// let g = GyroEntry { name: "g".into(), rotation_hz: 2.0, phase0_deg: 0.0 };
/// let mut plan = Plan::new(&g, 100.0, 1000, Quantity::Angle).unwrap();
/// plan.len = 1_000_000; // error: field `len` is private
/// ```
///
/// ```compile_fail
/// # use spinoff::plan::Lag;
/// let lag = Lag { whole: 1, frac: 0.5 }; // error: the fields are private
/// ```
#[derive(Clone, Debug, PartialEq)]
pub struct Plan {
    /// Samples per second.
    sample_rate_hz: f64,
    /// Signed turntable rate, rotations per second.
    rotation_hz: f64,
    /// Turntable angle at sample 0, radians.
    phase0_rad: f64,
    /// Samples per revolution `n = fs/|rotation_hz|`.
    samples_per_revolution: f64,
    /// The lag `h = n/2`.
    half: Lag,
    /// The lag `2h = n`.
    full: Lag,
    /// Samples in the channel.
    len: usize,
    /// The last window start whose stencil lies inside the data (`None` when
    /// the channel is shorter than one stencil).
    last_window_start: Option<usize>,
    /// What the samples are (for the rate-input gain below).
    quantity: Quantity,
    /// Sample position (fractional) of the first phase-0 instant at t ≥ 0, `p_0`.
    first_phase_zero: f64,
    /// The revolutions, in order.
    revolutions: Revolutions,
}

/// Why a plan cannot be made.
#[derive(Clone, Debug, PartialEq)]
pub enum PlanError {
    /// Fewer than 4 samples per revolution: the quarter phases alias.
    TooFast {
        /// Samples per revolution.
        samples_per_revolution: f64,
    },
    /// A zero or non-finite rate or sample rate.
    BadRate,
}

impl std::fmt::Display for PlanError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlanError::TooFast {
                samples_per_revolution,
            } => write!(
                f,
                "only {samples_per_revolution:.3} samples per revolution; at least 4 are needed (rotate slower or sample faster)"
            ),
            PlanError::BadRate => write!(
                f,
                "the rotation rate and sample rate must be finite and non-zero"
            ),
        }
    }
}

impl Plan {
    /// Plans a channel of `len` samples for `gyro` at `sample_rate_hz`.
    pub fn new(
        gyro: &GyroEntry,
        sample_rate_hz: f64,
        len: usize,
        quantity: Quantity,
    ) -> Result<Plan, PlanError> {
        let f = gyro.rotation_hz;
        if !(f.is_finite() && f != 0.0 && sample_rate_hz.is_finite() && sample_rate_hz > 0.0) {
            return Err(PlanError::BadRate);
        }
        let n = sample_rate_hz / f.abs();
        if n < 4.0 {
            return Err(PlanError::TooFast {
                samples_per_revolution: n,
            });
        }
        let half = Lag::new(n / 2.0);
        let full = Lag::new(n);
        let phase0_rad = gyro.phase0_deg.to_radians();
        let reach = full.reach();
        let last_window_start = len.checked_sub(1 + reach);
        // First phase-0 instant at t ≥ 0: φ0 + ωr·t ≡ 0 (mod 2π).
        let t0_fraction = (-phase0_rad * f.signum()).rem_euclid(TAU) / TAU;
        let p0 = t0_fraction * n;
        let p0 = if p0 >= n { 0.0 } else { p0 };
        let revolutions = Revolutions::new(Geometry::new(n, p0, f > 0.0, last_window_start, reach));
        Ok(Plan {
            sample_rate_hz,
            rotation_hz: f,
            phase0_rad,
            samples_per_revolution: n,
            half,
            full,
            len,
            last_window_start,
            quantity,
            first_phase_zero: p0,
            revolutions,
        })
    }

    /// Samples per second.
    #[inline]
    pub fn sample_rate_hz(&self) -> f64 {
        self.sample_rate_hz
    }

    /// Signed turntable rate, rotations per second.
    #[inline]
    pub fn rotation_hz(&self) -> f64 {
        self.rotation_hz
    }

    /// Turntable angle at sample 0, radians.
    #[inline]
    pub fn phase0_rad(&self) -> f64 {
        self.phase0_rad
    }

    /// Samples per revolution `n = fs/|rotation_hz|` (at least 4).
    #[inline]
    pub fn samples_per_revolution(&self) -> f64 {
        self.samples_per_revolution
    }

    /// The lag `h = n/2`.
    #[inline]
    pub fn half(&self) -> Lag {
        self.half
    }

    /// The lag `2h = n`.
    #[inline]
    pub fn full(&self) -> Lag {
        self.full
    }

    /// Samples in the channel the plan was made for.
    #[inline]
    pub fn channel_len(&self) -> usize {
        self.len
    }

    /// The last window start whose stencil lies inside the data (`None` when
    /// the channel is shorter than one stencil).
    #[inline]
    pub fn last_window_start(&self) -> Option<usize> {
        self.last_window_start
    }

    /// What the samples are.
    #[inline]
    pub fn quantity(&self) -> Quantity {
        self.quantity
    }

    /// Sample position (fractional) of the first phase-0 instant at t ≥ 0, `p_0`.
    #[inline]
    pub fn first_phase_zero(&self) -> f64 {
        self.first_phase_zero
    }

    /// The revolutions, in order.
    #[inline]
    pub fn revolutions(&self) -> &Revolutions {
        &self.revolutions
    }

    /// The same plan over only the revolutions at `positions` of this one:
    /// each is exactly the revolution it was (same window starts, picks and
    /// footprint in the same channel), so a backend streaming a window
    /// computes the same statistics for it; only which revolutions there
    /// are changes (`revolutions().offset()` says where the window starts).
    /// `process` runs long recordings window by window this way
    /// ([`crate::output::stream`]). Panics when `positions` is not within
    /// `0..revolutions().len()`.
    pub fn window(&self, positions: std::ops::Range<usize>) -> Plan {
        Plan {
            revolutions: self.revolutions.window(positions),
            ..self.clone()
        }
    }

    /// The signed turntable rate ωr, rad/s.
    pub fn omega_r(&self) -> f64 {
        TAU * self.rotation_hz
    }

    /// The rotation period T, seconds.
    pub fn period_s(&self) -> f64 {
        1.0 / self.rotation_hz.abs()
    }

    /// Phase (rad) of window start `i` relative to revolution `rev`'s phase 0:
    /// `ωr·(i − p_k)/fs`, in [0, 2π) forward and (−2π, 0] reverse.
    #[inline]
    pub fn phase_rad(&self, rev: &Revolution, i: usize) -> f64 {
        self.omega_r() * ((i as f64 - rev.start as f64) + rev.lead) / self.sample_rate_hz
    }

    /// The gain of the angle reconstruction at the rotation frequency: 1 for
    /// angle and delta-angle input; for rate input the trapezoid rule scales
    /// a sinusoid at ω by `x/tan x`, `x = ω/(2·fs)` (the solve divides it out).
    pub fn fundamental_gain(&self) -> f64 {
        match self.quantity {
            Quantity::Rate => {
                let x = self.omega_r().abs() / (2.0 * self.sample_rate_hz);
                x / x.tan()
            }
            Quantity::Angle | Quantity::DeltaAngle => 1.0,
        }
    }

    /// Number of complete revolutions.
    pub fn complete_revolutions(&self) -> usize {
        self.revolutions.complete()
    }
}

/// What locating a revolution needs: everything about the plan's index
/// arithmetic, in one copyable value.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Geometry {
    /// Samples per revolution.
    n: f64,
    /// First phase-0 instant `p_0` (samples).
    p0: f64,
    /// The last window start with its whole stencil in the data.
    last: Option<usize>,
    /// The stencil's reach past a window start.
    reach: usize,
    /// Samples from phase 0 to the instant of phase q·π/2: q/4 of a period
    /// forward, (4 − q)/4 backward (METHOD §4).
    quarter: [f64; 4],
    /// `n` when it is a whole number (below 2⁵²): positions are then split
    /// exactly into a whole part `⌊p₀⌋ + k·n` and the fraction of `p₀`.
    whole_n: Option<usize>,
    /// `⌊p₀⌋` and `p₀ − ⌊p₀⌋` (exact).
    p0_split: (usize, f64),
}

impl Geometry {
    fn new(n: f64, p0: f64, forward: bool, last: Option<usize>, reach: usize) -> Geometry {
        let quarter = std::array::from_fn(|q| {
            let quarters = if forward { q } else { (4 - q) % 4 };
            quarters as i64 as f64 * n / 4.0
        });
        let whole_n = (n.fract() == 0.0 && n < 4_503_599_627_370_496.0).then_some(n as usize);
        let p0_whole = Geometry::floor(p0);
        Geometry {
            n,
            p0,
            last,
            reach,
            quarter,
            whole_n,
            // p₀ ≥ 0: removing its whole part is exact.
            p0_split: (p0_whole, p0 - p0_whole as f64),
        }
    }

    /// The position `p_k + offset` (offset ≥ 0, samples) as its whole part and
    /// fraction in [0, 1): exact in `k` for a whole `n` (the fraction is the
    /// same rounding of `frac(p₀) + offset` for every k), else the f64 sum.
    #[inline]
    fn split(&self, k: i64, offset: f64) -> (usize, f64) {
        match self.whole_n {
            Some(n) if k >= 0 => {
                let (w, f) = self.p0_split;
                let y = f + offset;
                let yw = Geometry::floor(y);
                (w + k as usize * n + yw, y - yw as f64)
            }
            _ => {
                let x = self.phase_zero(k) + offset;
                let xw = Geometry::floor(x);
                (xw, x - xw as f64)
            }
        }
    }

    /// `ceil(x)` as an index (negative positions count as 0). Written with
    /// an integer conversion, exact for positions below 2⁵³: `f64::ceil`
    /// is a libm call on the x86-64 baseline (no SSE4.1 `roundsd`), and
    /// this runs several times per revolution.
    #[inline]
    fn ceil(x: f64) -> usize {
        if x <= 0.0 {
            return 0;
        }
        // i64 conversions are single instructions; u64 ones are not.
        let t = x as i64;
        (t + i64::from((t as f64) < x)) as usize
    }

    /// `floor(x)` of a position `x ≥ 0`, as [`Geometry::ceil`].
    #[inline]
    fn floor(x: f64) -> usize {
        x as i64 as usize
    }

    /// `p_k = p_0 + k·n`.
    fn phase_zero(&self, k: i64) -> f64 {
        self.p0 + k as f64 * self.n
    }

    /// Whether revolution `k ≥ 0` has every window start inside the data.
    fn is_complete(&self, k: i64, last: usize) -> bool {
        let (start, _, _, _, _) = self.bounds(k);
        match self.whole_n {
            Some(n) => start + n - 1 <= last,
            None => Geometry::ceil(self.phase_zero(k) + self.n) - 1 <= last,
        }
    }

    /// Revolution `k`'s first window start, one past its last, whether it
    /// is complete, its phase-0 instant and its lead (`start − p_k`).
    #[inline]
    fn bounds(&self, k: i64) -> (usize, usize, bool, f64, f64) {
        let last = self.last.unwrap_or(0);
        if k < 0 {
            let first = Geometry::ceil(self.p0);
            let pk = self.p0 - self.n;
            (0, first.min(last + 1), false, pk, -pk)
        } else if let Some(n) = self.whole_n {
            let (w, f) = self.p0_split;
            let whole = w + k as usize * n;
            let start = whole + usize::from(f > 0.0);
            let end_full = start + n;
            let lead = if f > 0.0 { 1.0 - f } else { 0.0 };
            (
                start,
                end_full.min(last + 1),
                end_full - 1 <= last,
                whole as f64 + f,
                lead,
            )
        } else {
            let pk = self.phase_zero(k);
            let start = Geometry::ceil(pk);
            let end_full = Geometry::ceil(pk + self.n);
            (
                start,
                end_full.min(last + 1),
                end_full - 1 <= last,
                pk,
                start as f64 - pk,
            )
        }
    }

    fn revolution(&self, k: i64) -> Revolution {
        let last = self.last.unwrap_or(0);
        let (start, end, complete, phase_zero, lead) = self.bounds(k);
        let mut picks = [None; 4];
        let mut lo = start;
        let mut hi = end.saturating_sub(1) + self.reach;
        for (pick, &offset) in picks.iter_mut().zip(&self.quarter) {
            if phase_zero + offset < 0.0 {
                continue; // before the data (the leading partial revolution)
            }
            let (sample, frac) = self.split(k, offset);
            // The interpolation's window starts (`sample − 1 … sample + 2`,
            // or `sample` alone on a sample) must all exist.
            let (before, after) = if frac == 0.0 { (0, 0) } else { (1, 2) };
            if sample >= before && sample + after <= last {
                *pick = Some(Pick { sample, frac });
                lo = lo.min(sample - before);
                hi = hi.max(sample + after + self.reach);
            }
        }
        Revolution {
            index: k,
            start,
            end,
            complete,
            phase_zero,
            lead,
            picks,
            footprint: (lo, hi),
        }
    }
}

/// A plan's revolutions, in order: computed when asked for, not stored
/// (at 2 rotations/s a 4 Mi-sample gyro has 84 k of them, and storing 152
/// bytes each would cost more than reading the data). `get(i)` is O(1) and
/// gives exactly the revolution a sequential walk would: the leading
/// partial one (index −1) when the first phase-0 instant is after sample 0,
/// then `k = 0, 1, …` while their first window start is inside the data,
/// ending after the first incomplete one.
#[derive(Clone, Debug, PartialEq)]
pub struct Revolutions {
    geometry: Geometry,
    /// Whether position 0 is the leading partial revolution.
    leading: bool,
    /// Revolutions `k = 0 .. regular` (the last may be a trailing partial one).
    regular: usize,
    /// How many of them are complete (all but possibly the last).
    complete: usize,
    /// The first position of the whole plan's that this one's position 0
    /// is ([`Plan::window`]; 0 for a whole plan).
    base: usize,
    /// Positions in this view (`leading + regular` for a whole plan).
    len: usize,
}

impl Revolutions {
    fn new(geometry: Geometry) -> Revolutions {
        let Some(last) = geometry.last else {
            return Revolutions {
                geometry,
                leading: false,
                regular: 0,
                complete: 0,
                base: 0,
                len: 0,
            };
        };
        let leading = Geometry::ceil(geometry.p0) > 0;
        // Completeness is monotone in k: the complete ones are k < K. Start
        // from the estimate and step to the exact boundary with the same
        // predicate the revolutions use.
        let estimate = ((last as f64 + 1.0 - geometry.p0) / geometry.n - 1.0).max(0.0) as i64;
        let mut k = estimate;
        while k > 0 && !geometry.is_complete(k - 1, last) {
            k -= 1;
        }
        while geometry.is_complete(k, last) {
            k += 1;
        }
        let complete = k as usize;
        // The first incomplete one is kept when it has a window start.
        let trailing = geometry.bounds(k).0 <= last;
        let regular = complete + usize::from(trailing);
        Revolutions {
            geometry,
            leading,
            regular,
            complete,
            base: 0,
            len: usize::from(leading) + regular,
        }
    }

    /// The revolutions at `positions` of these (see [`Plan::window`]).
    fn window(&self, positions: std::ops::Range<usize>) -> Revolutions {
        assert!(
            positions.start <= positions.end && positions.end <= self.len,
            "window {positions:?} of {} revolutions",
            self.len
        );
        Revolutions {
            base: self.base + positions.start,
            len: positions.end - positions.start,
            ..self.clone()
        }
    }

    /// The whole plan's position of this view's position 0 (0 for a whole
    /// plan; [`Plan::window`]).
    pub fn offset(&self) -> usize {
        self.base
    }

    /// Number of revolutions (partial ones included).
    pub fn len(&self) -> usize {
        self.len
    }

    /// Whether there are none (a channel shorter than one stencil).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// An upper bound on any revolution's window starts: `⌈n⌉` (a complete
    /// revolution holds `⌈p_k + n⌉ − ⌈p_k⌉` of them, a partial one fewer).
    pub fn max_window_starts(&self) -> usize {
        if self.is_empty() {
            0
        } else {
            self.geometry.n.ceil() as usize
        }
    }

    /// Number of complete revolutions.
    pub fn complete(&self) -> usize {
        // The complete ones are the whole plan's positions
        // `leading .. leading + complete`; a view holds some of them.
        let first = usize::from(self.leading);
        let (lo, hi) = (self.base, self.base + self.len);
        (first + self.complete)
            .min(hi)
            .saturating_sub(first.max(lo))
    }

    /// The revolution after `rev` (a revolution of this plan), when it can
    /// be had by shifting `rev` by a whole `n` samples: `rev` and its
    /// successor are complete and every pick of the successor is in the
    /// data. Then it equals `get` of the next position (the positions of a
    /// whole `n` are split exactly, so every field shifts by `n` or stays);
    /// `None` otherwise (use [`Revolutions::get`]).
    #[inline]
    pub fn shifted_successor(&self, rev: &Revolution) -> Option<Revolution> {
        (self.shift_run(rev) >= 1).then(|| self.shifted(rev, 1))
    }

    /// How many revolutions after `rev` (a revolution of this plan) are
    /// `rev` shifted by `k·n` samples, `k = 1 ..= shift_run(rev)`
    /// ([`Revolutions::shifted`]): with a whole `n`, those that stay
    /// complete with every pick in the data; 0 otherwise (a fractional `n`,
    /// a partial `rev`, a missing pick). Cheap: a walk over a span of
    /// revolutions calls it once per run, not per revolution.
    #[inline]
    pub fn shift_run(&self, rev: &Revolution) -> usize {
        let (Some(n), Some(last)) = (self.geometry.whole_n, self.geometry.last) else {
            return 0;
        };
        if rev.index < 0 || !rev.complete {
            return 0;
        }
        // The k-th successor ends at rev.end + k·n ≤ last + 1 and reads its
        // picks up to p.sample + k·n (+ 2 for a cubic) ≤ last.
        let mut run = (last + 1).saturating_sub(rev.end) / n;
        for p in &rev.picks {
            let Some(p) = p else { return 0 };
            let after = if p.frac == 0.0 { 0 } else { 2 };
            let Some(room) = last.checked_sub(p.sample + after) else {
                return 0;
            };
            run = run.min(room / n);
        }
        run
    }

    /// `rev` shifted by `k` whole revolutions (`k ≤ shift_run(rev)`, which
    /// the caller has checked; then it equals `get` of the position `k`
    /// further: the positions of a whole `n` are split exactly, so every
    /// field shifts by `k·n` or stays).
    #[inline]
    pub fn shifted(&self, rev: &Revolution, k: usize) -> Revolution {
        let n = self.geometry.whole_n.unwrap_or(0);
        let (_, f) = self.geometry.p0_split;
        let shift = k * n;
        let mut picks = rev.picks;
        for p in picks.iter_mut().flatten() {
            p.sample += shift;
        }
        let whole = rev.start + shift - usize::from(f > 0.0);
        Revolution {
            index: rev.index + k as i64,
            start: rev.start + shift,
            end: rev.end + shift,
            complete: true,
            phase_zero: whole as f64 + f,
            lead: rev.lead,
            picks,
            footprint: (rev.footprint.0 + shift, rev.footprint.1 + shift),
        }
    }

    /// The revolution at position `i` (panics past the end, like indexing).
    #[inline]
    pub fn get(&self, i: usize) -> Revolution {
        self.geometry.revolution(self.number(i))
    }

    /// The number, phase-0 instant and completeness of the revolution at
    /// position `i`: `get(i)`'s `index`, `phase_zero` and `complete`, without
    /// the picks and footprint (what the solve needs per row).
    #[inline]
    pub fn label(&self, i: usize) -> (i64, f64, bool) {
        let k = self.number(i);
        let (_, _, complete, phase_zero, _) = self.geometry.bounds(k);
        (k, phase_zero, complete)
    }

    /// One past the last window start of the revolution at position `i`
    /// (`get(i).end`, without the picks and footprint).
    #[inline]
    pub fn end_of(&self, i: usize) -> usize {
        self.geometry.bounds(self.number(i)).1
    }

    /// The revolution number `k` at position `i` (panics past the end).
    #[inline]
    fn number(&self, i: usize) -> i64 {
        assert!(
            i < self.len(),
            "revolution {i} of a plan with {} revolutions",
            self.len()
        );
        (i + self.base) as i64 - i64::from(self.leading)
    }

    /// The revolutions at positions `range`, in order.
    pub fn range(&self, range: std::ops::Range<usize>) -> Iter<'_> {
        assert!(range.end <= self.len() || range.is_empty());
        Iter { revs: self, range }
    }

    /// All revolutions, in order.
    pub fn iter(&self) -> Iter<'_> {
        self.range(0..self.len())
    }

    /// The first position whose revolution's first window start is at or
    /// after `t`: `partition_point(|v| v.start < t)`, by a binary search
    /// over the revolutions' bounds alone (no picks or footprint made).
    /// Cutting sample-major input into segments asks for it twice per
    /// gyro and segment (at 2 rotations/s a 1 GiB recording makes ~10⁶
    /// probes): through `partition_point`, each probe a whole revolution
    /// with its picks, `Geometry::revolution` was 3 % of that bench's
    /// samples.
    pub fn first_starting_at(&self, t: usize) -> usize {
        let (mut lo, mut hi) = (0, self.len());
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if self.geometry.bounds(self.number(mid)).0 < t {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        lo
    }

    /// The first position whose revolution fails `pred`, for a `pred` that
    /// holds on a prefix (binary search, like `slice::partition_point`).
    pub fn partition_point(&self, pred: impl Fn(&Revolution) -> bool) -> usize {
        let (mut lo, mut hi) = (0, self.len());
        while lo < hi {
            let mid = lo + (hi - lo) / 2;
            if pred(&self.get(mid)) {
                lo = mid + 1;
            } else {
                hi = mid;
            }
        }
        lo
    }
}

/// An iterator over some of a plan's [`Revolutions`].
#[derive(Clone, Debug)]
pub struct Iter<'a> {
    revs: &'a Revolutions,
    range: std::ops::Range<usize>,
}

impl Iterator for Iter<'_> {
    type Item = Revolution;
    fn next(&mut self) -> Option<Revolution> {
        self.range.next().map(|i| self.revs.get(i))
    }
    fn size_hint(&self) -> (usize, Option<usize>) {
        self.range.size_hint()
    }
}

impl DoubleEndedIterator for Iter<'_> {
    fn next_back(&mut self) -> Option<Revolution> {
        self.range.next_back().map(|i| self.revs.get(i))
    }
}

impl ExactSizeIterator for Iter<'_> {}

impl<'a> IntoIterator for &'a Revolutions {
    type Item = Revolution;
    type IntoIter = Iter<'a>;
    fn into_iter(self) -> Iter<'a> {
        self.iter()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lags_and_picks_share_the_cubic_weights() {
        for u in [0.0, 0.125, 0.25, 0.5, 0.75, 0.96875] {
            let w = cubic_weights(u);
            assert_eq!(Lag::new(7.0 + u).cubic_weights(), w);
            assert_eq!(Pick { sample: 7, frac: u }.cubic_weights(), w);
            assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-15);
            // Exact for cubics: Σ w_k·(k − 1)^m = u^m, m ≤ 3.
            for m in 0..4 {
                let p: f64 = (0..4).map(|k| w[k] * (k as f64 - 1.0).powi(m)).sum();
                assert!((p - u.powi(m)).abs() < 1e-15, "u {u}, power {m}");
            }
        }
        assert_eq!(cubic_weights(0.0), [0.0, 1.0, 0.0, 0.0]);
    }

    #[test]
    fn picks_between_samples_read_four_window_starts() {
        // n = 50, p0 = 0.25: every pick between samples, its cubic reading
        // sample − 1 … sample + 2, all window starts, inside the footprint.
        let g = GyroEntry {
            name: "g".into(),
            rotation_hz: 2.0,
            phase0_deg: -1.8,
        };
        let plan = Plan::new(&g, 100.0, 400, Quantity::Angle).unwrap();
        let last = plan.last_window_start().unwrap();
        let reach = plan.full().reach();
        let mut seen = 0;
        for rev in plan.revolutions().iter().filter(|r| r.index >= 0) {
            for pick in rev.picks.iter().flatten() {
                assert!(pick.frac != 0.0);
                assert_eq!(pick.points(), pick.sample - 1..=pick.sample + 2);
                assert!(*pick.points().end() <= last);
                assert!(rev.footprint.0 < pick.sample);
                assert!(pick.sample + 2 + reach <= rev.footprint.1);
                seen += 1;
            }
        }
        assert!(seen >= 16, "{seen} picks");
        // The phase-0 pick of revolution 0 is at 0.25: sample 0 has no
        // window start before it, so it is not available. (Position 0 is
        // the leading partial revolution, window start 0.)
        let first = plan.revolutions().get(1);
        assert_eq!(first.index, 0);
        assert_eq!(first.picks[0], None);
        assert!(first.picks[1].is_some());
    }
}
