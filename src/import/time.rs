//! The time column's regularity check and the sample rate measured from it
//! (the rules are in the import module docs).

use super::MEDIAN_STEPS;

/// The regularity check of the time column (see the [module docs](super)).
pub(super) struct TimeCheck {
    /// The nominal step, s, once known.
    nominal: Option<f64>,
    tolerance: f64,
    keep_irregular: bool,
    /// Times seen before the nominal step is known (no rate given).
    pending: Vec<(u64, f64)>,
    /// The previous (line, time).
    prev: Option<(u64, f64)>,
    /// The first time.
    first: Option<f64>,
    /// The sum of the irregular steps, s (the regular ones sum to the span less this).
    irregular_sum: f64,
    regular: u64,
    irregular: u64,
    first_irregular_line: Option<u64>,
}

/// What the time column gave.
pub(super) struct Timed {
    pub(super) measured_rate_hz: f64,
    pub(super) irregular: u64,
    pub(super) first_irregular_line: Option<u64>,
}

impl TimeCheck {
    pub(super) fn new(nominal: Option<f64>, tolerance: f64, keep_irregular: bool) -> Self {
        TimeCheck {
            nominal,
            tolerance,
            keep_irregular,
            pending: Vec::new(),
            prev: None,
            first: None,
            irregular_sum: 0.0,
            regular: 0,
            irregular: 0,
            first_irregular_line: None,
        }
    }

    /// Takes the time on `line`. An error names its line: this one, or, when
    /// the median has just been fixed, the first pending one that breaks the
    /// tolerance.
    pub(super) fn push(&mut self, line: u64, t: f64) -> std::result::Result<(), (u64, String)> {
        if self.nominal.is_some() {
            return self.step(line, t).map_err(|e| (line, e));
        }
        if let Some(&(pl, pt)) = self.pending.last()
            && t <= pt
            && !self.keep_irregular
        {
            return Err((line, not_increasing(t, pl, pt)));
        }
        self.pending.push((line, t));
        if self.pending.len() > MEDIAN_STEPS {
            self.settle()?;
        }
        Ok(())
    }

    /// Fixes the nominal step from the pending times and checks them.
    fn settle(&mut self) -> std::result::Result<(), (u64, String)> {
        let mut steps: Vec<f64> = self.pending.windows(2).map(|w| w[1].1 - w[0].1).collect();
        if steps.is_empty() {
            return Ok(());
        }
        let mid = steps.len() / 2;
        steps.select_nth_unstable_by(mid, f64::total_cmp);
        let median = steps[mid];
        if median.is_nan() || median <= 0.0 {
            let line = self.pending.get(mid + 1).map_or(0, |p| p.0);
            return Err((
                line,
                "the time column does not increase: its median step is not positive".into(),
            ));
        }
        self.nominal = Some(median);
        for (line, t) in std::mem::take(&mut self.pending) {
            self.step(line, t).map_err(|e| (line, e))?;
        }
        Ok(())
    }

    fn step(&mut self, line: u64, t: f64) -> std::result::Result<(), String> {
        let nominal = self.nominal.unwrap_or(f64::NAN);
        let prev = self.prev.replace((line, t));
        let Some((pl, pt)) = prev else {
            self.first = Some(t);
            return Ok(());
        };
        let s = t - pt;
        let regular = s > 0.0 && (s - nominal).abs() <= self.tolerance * nominal;
        if regular {
            self.regular += 1;
            return Ok(());
        }
        self.irregular += 1;
        self.irregular_sum += s;
        self.first_irregular_line.get_or_insert(line);
        if self.keep_irregular {
            return Ok(());
        }
        if s <= 0.0 {
            return Err(not_increasing(t, pl, pt));
        }
        let kind = if s > 1.5 * nominal {
            format!("a gap of {:.2} steps (missing samples?)", s / nominal)
        } else {
            format!("off by {:.1} % of the step", 100.0 * (s / nominal - 1.0))
        };
        Err(format!(
            "time step {s:e} s from line {pl} is {kind}: the nominal step is {nominal:e} s ({} Hz) and the tolerance {} % of it; check the log for dropped samples, raise --time-tolerance for a jittery clock, or pass --keep-irregular to import anyway (process then flags the revolutions that span it)",
            round_significant(1.0 / nominal, 9),
            100.0 * self.tolerance
        ))
    }

    pub(super) fn finish(mut self) -> std::result::Result<Timed, (u64, String)> {
        if self.nominal.is_none() {
            self.settle()?;
        }
        // The span less the irregular steps: no rounding that grows with the
        // number of steps, as a running sum of 10⁹ steps would have.
        let span = match (self.first, self.prev) {
            (Some(first), Some((_, last))) => last - first,
            _ => f64::NAN,
        };
        Ok(Timed {
            measured_rate_hz: self.regular as f64 / (span - self.irregular_sum),
            irregular: self.irregular,
            first_irregular_line: self.first_irregular_line,
        })
    }
}

fn not_increasing(t: f64, prev_line: u64, prev_t: f64) -> String {
    format!(
        "time {t} does not increase from {prev_t} on line {prev_line} (repeated or backwards time); pass --keep-irregular to import anyway"
    )
}

/// `x` to `digits` significant decimal digits.
pub(super) fn round_significant(x: f64, digits: usize) -> f64 {
    format!("{x:.*e}", digits.saturating_sub(1))
        .parse()
        .unwrap_or(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounds_to_significant_digits() {
        assert_eq!(round_significant(99.999_999_999_999_91, 9), 100.0);
        assert_eq!(round_significant(100.003, 9), 100.003);
        assert_eq!(round_significant(127.999_999_999_7, 9), 128.0);
    }

    #[test]
    fn time_check_uses_the_median_and_names_the_first_bad_line() {
        let mut c = TimeCheck::new(None, 0.01, false);
        for i in 0..10 {
            c.push(i + 2, i as f64 * 0.01).unwrap();
        }
        // A gap between line 11 and 12 (pending: reported at finish).
        c.push(12, 0.2).unwrap();
        let (line, msg) = c.finish().err().unwrap();
        assert_eq!(line, 12);
        assert!(msg.contains("gap"), "{msg}");

        let mut c = TimeCheck::new(Some(0.01), 0.01, false);
        c.push(2, 0.0).unwrap();
        let (line, msg) = c.push(3, 0.0).unwrap_err();
        assert_eq!(line, 3);
        assert!(msg.contains("does not increase"), "{msg}");

        let mut c = TimeCheck::new(None, 0.01, true);
        for (i, t) in [0.0, 0.01, 0.02, 0.05, 0.06].iter().enumerate() {
            c.push(i as u64 + 1, *t).unwrap();
        }
        let t = c.finish().unwrap();
        assert_eq!((t.irregular, t.first_irregular_line), (1, Some(4)));
        assert!((t.measured_rate_hz - 100.0).abs() < 1e-9);
    }
}
