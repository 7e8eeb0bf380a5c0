//! Motor limits as events: the entries of a run's motors into their voltage or current limit,
//! joined into spans so that a controller chattering at the supply logs one event, not one a
//! step.

/// Entries into a motor limit closer together than this are one span in the events, s.
pub const LIMIT_GAP_S: f64 = 0.05;

/// A span of time with a motor at a limit.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct LimitSpan {
    pub(super) step: u64,
    pub(super) t: f64,
    /// The last time a motor was at a limit, s.
    last_on: f64,
    entries: u32,
    /// Whether the current limit was reached (else only the voltage limit).
    current: bool,
}

impl LimitSpan {
    pub(super) fn text(&self) -> String {
        let what = if self.current {
            "driver current limit"
        } else {
            "supply voltage limit"
        };
        if self.entries <= 1 {
            format!(
                "t = {:.3} s to {:.3} s: a motor at the {what}",
                self.t, self.last_on
            )
        } else {
            format!(
                "t = {:.3} s to {:.3} s: motors at the {what}, reached {} times (gaps under \
                 {:.0} ms joined)",
                self.t,
                self.last_on,
                self.entries,
                LIMIT_GAP_S * 1e3
            )
        }
    }
}

/// Joins a motor's entries into its limits into spans: a controller that chatters at the
/// supply would otherwise log an event per step.
#[derive(Debug, Default)]
pub(super) struct LimitWatch {
    span: Option<LimitSpan>,
    at_limit: bool,
}

impl LimitWatch {
    /// Takes one record; returns the span that ended with it, if one did.
    pub(super) fn step(
        &mut self,
        step: u64,
        t: f64,
        at_limit: bool,
        current: bool,
    ) -> Option<LimitSpan> {
        let mut ended = None;
        if at_limit {
            let span = self.span.get_or_insert(LimitSpan {
                step,
                t,
                last_on: t,
                entries: 0,
                current: false,
            });
            span.entries += u32::from(!self.at_limit);
            span.last_on = t;
            span.current |= current;
        } else if self.span.is_some_and(|s| t - s.last_on >= LIMIT_GAP_S) {
            ended = self.span.take();
        }
        self.at_limit = at_limit;
        ended
    }

    /// The span still open at the end of the run.
    pub(super) fn finish(&mut self) -> Option<LimitSpan> {
        self.span.take()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chattering_at_a_limit_is_one_span_and_a_pause_ends_it() {
        let mut watch = LimitWatch::default();
        let mut spans = Vec::new();
        // 700 entries, one every 2 ms, then 0.2 s away from the limit, then one more entry.
        for k in 0..1400u64 {
            let t = k as f64 * 1e-3;
            spans.extend(watch.step(k, t, k % 2 == 0, false));
        }
        for k in 1400..1600u64 {
            spans.extend(watch.step(k, k as f64 * 1e-3, false, false));
        }
        spans.extend(watch.step(1600, 1.6, true, true));
        spans.extend(watch.finish());
        assert_eq!(spans.len(), 2, "{spans:?}");
        assert_eq!(spans[0].entries, 700);
        assert!((spans[0].last_on - 1.398).abs() < 1e-12);
        assert!(
            spans[0].text().contains("reached 700 times"),
            "{}",
            spans[0].text()
        );
        assert!(spans[1].current && spans[1].text().contains("current limit"));
    }
}
