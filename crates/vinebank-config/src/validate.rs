//! Range checks, collected in one place so each key's rule is written once.

/// A failed check: dotted key and reason.
pub(crate) type Violation = (String, String);

/// Collects the first violation of a list of rules.
#[derive(Default)]
pub(crate) struct Checker {
    first: Option<Violation>,
}

impl Checker {
    fn fail(&mut self, key: &str, reason: String) {
        if self.first.is_none() {
            self.first = Some((key.to_owned(), reason));
        }
    }

    /// `value` must be finite and > 0.
    pub(crate) fn positive(&mut self, key: &str, value: f64) {
        if !(value.is_finite() && value > 0.0) {
            self.fail(key, format!("{value} must be a positive number"));
        }
    }

    /// `value` must be finite and >= 0.
    pub(crate) fn non_negative(&mut self, key: &str, value: f64) {
        if !(value.is_finite() && value >= 0.0) {
            self.fail(key, format!("{value} must be zero or more"));
        }
    }

    /// `value` must lie in `[lo, hi]`.
    pub(crate) fn within(&mut self, key: &str, value: f64, lo: f64, hi: f64) {
        if !(value.is_finite() && value >= lo && value <= hi) {
            self.fail(key, format!("{value} is out of range (must be in [{lo}, {hi}])"));
        }
    }

    /// A free-form rule.
    pub(crate) fn rule(&mut self, key: &str, ok: bool, reason: impl FnOnce() -> String) {
        if !ok {
            self.fail(key, reason());
        }
    }

    /// The first violation, if any.
    pub(crate) fn finish(self) -> Result<(), Violation> {
        self.first.map_or(Ok(()), Err)
    }
}
