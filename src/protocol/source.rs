//! One source per role on a port that carries several (docs/wire-formats.md §2.7): a NMEA
//! multiplexer puts two compasses, or a compass and a dual-antenna receiver, on one line, and
//! their headings must not be fused as if they were one instrument.
//!
//! A source is named by its sentence address (`HCHDG`, `GPTHS`, `PASHR`). [`SourceSelector`]
//! uses one: the configured one, or else the first that gives a valid value, kept while it
//! keeps giving them (a valid value within the failover time) and replaced by the next valid
//! one when it stops. The others are counted, and compared with the used one: two headings
//! that keep disagreeing beyond their σ are reported, never averaged. Pure logic: times are
//! the caller's (host arrival seconds), no I/O.

/// Sources tallied one by one; further ones are counted together in
/// [`SourceSelector::untallied`].
pub const MAX_SOURCES: usize = 8;

/// Comparisons that a source's mean difference from the used one is taken over.
const COMPARISONS: f64 = 20.0;

/// How recent the used source's last value must be to compare another with it, s.
const COMPARE_WINDOW_S: f64 = 1.0;

/// A sentence address, at most 8 bytes (a longer one is cut): small, `Copy`, no allocation
/// per sentence.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct SourceName {
    bytes: [u8; 8],
    len: u8,
}

impl SourceName {
    /// `name` cut to 8 bytes at a character boundary.
    pub fn new(name: &str) -> Self {
        let mut len = name.len().min(8);
        while !name.is_char_boundary(len) {
            len -= 1;
        }
        let mut bytes = [0u8; 8];
        bytes[..len].copy_from_slice(&name.as_bytes()[..len]);
        Self {
            bytes,
            len: len as u8,
        }
    }

    /// The name as text.
    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.bytes[..usize::from(self.len)]).unwrap_or("")
    }
}

impl std::fmt::Debug for SourceName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

impl std::fmt::Display for SourceName {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.as_str())
    }
}

/// What one source on the port has given.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SourceTally {
    pub name: SourceName,
    /// Valid values used.
    pub used: u64,
    /// Valid values not used (another source was in use).
    pub ignored: u64,
    /// Host time of its last valid value, s.
    last_s: f64,
    /// Its last valid value (a heading, deg) and that value's σ, deg.
    last_value: f64,
    last_std_deg: f64,
    /// Mean difference from the used source's heading over the last comparisons, deg
    /// (this source minus the used one); `None` before the first comparison.
    pub mean_difference_deg: Option<f64>,
    /// Comparisons made.
    comparisons: u64,
    /// Whether it disagrees with the used source beyond the σ of their difference.
    pub disagrees: bool,
}

/// What to do with one valid value.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Selection {
    /// Use it: it is from the source in use.
    Use,
    /// Use it: its source is now the one in use, in place of `replaced` (none at the first).
    Switched { replaced: Option<SourceName> },
    /// Do not use it: another source is in use.
    Ignore,
}

/// Picks one source among those on a port (module doc).
#[derive(Clone, Debug)]
pub struct SourceSelector {
    fixed: Option<SourceName>,
    failover_s: f64,
    sources: Vec<SourceTally>,
    selected: Option<usize>,
    switches: u64,
    untallied: u64,
}

/// `a - b` wrapped into [-180, 180), deg.
fn angle_difference_deg(a: f64, b: f64) -> f64 {
    (a - b + 180.0).rem_euclid(360.0) - 180.0
}

impl SourceSelector {
    /// A selector using only `fixed` if given (its address, e.g. `HEHDT`), else the first
    /// valid source, kept while it gives a value at least every `failover_s`. Another source
    /// whose mean heading differs from the used one's by more than the σ of the difference of
    /// their headings (from each value's σ) is flagged.
    pub fn new(fixed: Option<&str>, failover_s: f64) -> Self {
        Self {
            fixed: fixed.map(SourceName::new),
            failover_s,
            sources: Vec::new(),
            selected: None,
            switches: 0,
            untallied: 0,
        }
    }

    /// A valid heading `value_deg` of σ `std_deg` from `name` that arrived at `t_s`: whether
    /// to use it. A value that is not finite (NaN for a GNSS receiver's fix) is selected on,
    /// never compared.
    pub fn offer(&mut self, name: &str, t_s: f64, value_deg: f64, std_deg: f64) -> Selection {
        let name = SourceName::new(name);
        let Some(i) = self.tally_index(name) else {
            // Beyond MAX_SOURCES: counted, never used unless configured.
            self.untallied += 1;
            return Selection::Ignore;
        };
        let choice = match (self.fixed, self.selected) {
            (Some(fixed), _) if fixed != name => Selection::Ignore,
            (Some(_), Some(_)) => Selection::Use,
            (None, Some(s)) if s == i => Selection::Use,
            (None, Some(s)) if t_s - self.sources[s].last_s <= self.failover_s => Selection::Ignore,
            (_, current) => Selection::Switched {
                replaced: current.map(|s| self.sources[s].name),
            },
        };
        match choice {
            Selection::Use => self.sources[i].used += 1,
            Selection::Switched { .. } => {
                self.switches += u64::from(self.selected.is_some());
                self.selected = Some(i);
                self.sources[i].used += 1;
                // Comparisons were against the replaced source.
                for s in &mut self.sources {
                    s.mean_difference_deg = None;
                    s.comparisons = 0;
                    s.disagrees = false;
                }
            }
            Selection::Ignore => {
                self.sources[i].ignored += 1;
                self.compare(i, t_s, value_deg, std_deg);
            }
        }
        let s = &mut self.sources[i];
        s.last_s = t_s;
        s.last_value = value_deg;
        s.last_std_deg = std_deg;
        choice
    }

    fn tally_index(&mut self, name: SourceName) -> Option<usize> {
        if let Some(i) = self.sources.iter().position(|s| s.name == name) {
            return Some(i);
        }
        if self.sources.len() >= MAX_SOURCES {
            return None;
        }
        self.sources.push(SourceTally {
            name,
            used: 0,
            ignored: 0,
            last_s: f64::NEG_INFINITY,
            last_value: 0.0,
            last_std_deg: 0.0,
            mean_difference_deg: None,
            comparisons: 0,
            disagrees: false,
        });
        Some(self.sources.len() - 1)
    }

    /// Compares an ignored source's value with the used source's last one, if recent. The
    /// mean is an exponential one over about [`COMPARISONS`]; the flag has hysteresis (set
    /// above the threshold after as many comparisons, cleared below half of it).
    fn compare(&mut self, i: usize, t_s: f64, value_deg: f64, std_deg: f64) {
        let Some(s) = self.selected else { return };
        // Not a heading (a GNSS receiver's report): nothing to compare.
        if !value_deg.is_finite() {
            return;
        }
        let used = self.sources[s];
        let age_s = t_s - used.last_s;
        if age_s.is_nan() || age_s > COMPARE_WINDOW_S {
            return;
        }
        let d = angle_difference_deg(value_deg, used.last_value);
        let threshold = std_deg.hypot(used.last_std_deg);
        let t = &mut self.sources[i];
        t.comparisons += 1;
        let mean = match t.mean_difference_deg {
            None => d,
            Some(m) => m + (d - m) / COMPARISONS.min(t.comparisons as f64),
        };
        t.mean_difference_deg = Some(mean);
        if t.comparisons as f64 >= COMPARISONS && mean.abs() > threshold {
            t.disagrees = true;
        } else if mean.abs() < 0.5 * threshold {
            t.disagrees = false;
        }
    }

    /// The source in use, if any yet.
    pub fn selected(&self) -> Option<SourceName> {
        self.selected.map(|i| self.sources[i].name)
    }

    /// The configured source, if any.
    pub fn fixed(&self) -> Option<SourceName> {
        self.fixed
    }

    /// Every source seen (up to [`MAX_SOURCES`]), in order of first appearance.
    pub fn sources(&self) -> &[SourceTally] {
        &self.sources
    }

    /// Times the source in use was replaced (a failover; the first choice is not counted).
    pub fn switches(&self) -> u64 {
        self.switches
    }

    /// Valid values from sources beyond the first [`MAX_SOURCES`], not used.
    pub fn untallied(&self) -> u64 {
        self.untallied
    }

    /// The sources that disagree with the one in use.
    pub fn disagreeing(&self) -> impl Iterator<Item = &SourceTally> {
        self.sources.iter().filter(|s| s.disagrees)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_valid_source_is_kept_while_it_stays_valid() {
        let mut sel = SourceSelector::new(None, 2.0);
        assert_eq!(
            sel.offer("HCHDT", 0.0, 10.0, 2.0),
            Selection::Switched { replaced: None }
        );
        for k in 1..50 {
            let t = f64::from(k) * 0.1;
            assert_eq!(sel.offer("GPTHS", t, 10.0, 2.0), Selection::Ignore);
            if k % 10 == 0 {
                assert_eq!(sel.offer("HCHDT", t, 10.0, 2.0), Selection::Use);
            }
        }
        assert_eq!(
            sel.selected().map(|s| s.to_string()).as_deref(),
            Some("HCHDT")
        );
        assert_eq!(sel.switches(), 0);
        // HDT stops at 4.0 s; at 6.1 s it has been silent beyond the failover time.
        assert_eq!(sel.offer("GPTHS", 5.9, 10.0, 2.0), Selection::Ignore);
        assert_eq!(
            sel.offer("GPTHS", 6.1, 10.0, 2.0),
            Selection::Switched {
                replaced: Some(SourceName::new("HCHDT"))
            }
        );
        assert_eq!(sel.switches(), 1);
        // HDT comes back: it is not taken back while THS stays valid.
        assert_eq!(sel.offer("HCHDT", 6.2, 10.0, 2.0), Selection::Ignore);
        assert_eq!(sel.offer("GPTHS", 6.3, 10.0, 2.0), Selection::Use);
        let hdt = sel.sources()[0];
        assert_eq!((hdt.name.as_str(), hdt.used, hdt.ignored), ("HCHDT", 5, 1));
    }

    #[test]
    fn a_configured_source_is_the_only_one_used() {
        let mut sel = SourceSelector::new(Some("HEHDT"), 2.0);
        assert_eq!(sel.offer("HCHDG", 0.0, 1.0, 2.0), Selection::Ignore);
        assert_eq!(sel.selected(), None);
        assert_eq!(
            sel.offer("HEHDT", 0.1, 1.0, 2.0),
            Selection::Switched { replaced: None }
        );
        // Silent for a minute, it is still the one: nothing fails over to HDG.
        assert_eq!(sel.offer("HCHDG", 60.0, 1.0, 2.0), Selection::Ignore);
        assert_eq!(sel.offer("HEHDT", 61.0, 1.0, 2.0), Selection::Use);
        assert_eq!(sel.switches(), 0);
    }

    #[test]
    fn two_compasses_apart_are_flagged_and_close_ones_are_not() {
        // The multiplexer log of the issue: HDG 182.1 and HDM 186.5, 4.4 deg apart.
        let mut sel = SourceSelector::new(None, 2.0);
        let mut flagged_at = None;
        for k in 0..100 {
            let t = f64::from(k) * 0.5;
            let noise = if k % 2 == 0 { 0.5 } else { -0.5 };
            sel.offer("24HDG", t, 182.1 + noise, 2.0);
            sel.offer("04HDM", t + 0.1, 186.5 - noise, 2.0);
            if flagged_at.is_none() && sel.disagreeing().count() == 1 {
                flagged_at = Some(k);
            }
        }
        let hdm = sel.sources()[1];
        assert!(hdm.disagrees);
        assert!(
            (hdm.mean_difference_deg.unwrap() - 4.4).abs() < 0.6,
            "{hdm:?}"
        );
        assert_eq!(flagged_at, Some(19), "after COMPARISONS comparisons");
        // Across north: 359.5 and 0.5 are 1 deg apart, not 359.
        let mut sel = SourceSelector::new(None, 2.0);
        for k in 0..100 {
            let t = f64::from(k) * 0.5;
            sel.offer("HCHDT", t, 359.5, 2.0);
            sel.offer("GPTHS", t + 0.1, 0.5, 2.0);
        }
        let ths = sel.sources()[1];
        assert!(!ths.disagrees);
        assert!((ths.mean_difference_deg.unwrap() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn the_threshold_is_the_sigma_of_the_difference_of_the_two_sources() {
        // 1.5 deg apart: a compass of 3 deg and a dual antenna of 0.3 agree (σ of their
        // difference 3.01), two dual antennas of 0.3 do not (0.42).
        let run = |used_std: f64, other_std: f64| {
            let mut sel = SourceSelector::new(None, 2.0);
            for k in 0..100 {
                let t = f64::from(k) * 0.2;
                sel.offer("HCHDG", t, 100.0, used_std);
                sel.offer("GNHDT", t + 0.05, 101.5, other_std);
            }
            sel.sources()[1].disagrees
        };
        assert!(!run(3.0, 0.3));
        assert!(!run(0.3, 3.0));
        assert!(run(0.3, 0.3));
    }

    #[test]
    fn values_without_a_heading_are_selected_on_and_never_compared() {
        let mut sel = SourceSelector::new(None, 2.0);
        for k in 0..50 {
            let t = f64::from(k) * 0.2;
            sel.offer("GP", t, f64::NAN, 2.0);
            assert_eq!(sel.offer("GN", t, f64::NAN, 2.0), Selection::Ignore);
        }
        let gn = sel.sources()[1];
        assert_eq!((gn.used, gn.ignored, gn.mean_difference_deg), (0, 50, None));
        assert!(!gn.disagrees);
    }

    #[test]
    fn sources_beyond_the_tally_are_counted_and_never_used() {
        let mut sel = SourceSelector::new(None, 2.0);
        for k in 0..(MAX_SOURCES + 3) {
            sel.offer(&format!("P{k:02}"), 0.0, 0.0, 2.0);
        }
        assert_eq!(sel.sources().len(), MAX_SOURCES);
        assert_eq!(sel.untallied(), 3);
        assert_eq!(SourceName::new("PASHRLONGER").as_str(), "PASHRLON");
        assert_eq!(SourceName::new("ééééé").as_str(), "éééé");
    }
}
