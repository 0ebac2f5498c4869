//! Reading a Zenoh endpoints value (`connect/endpoints`, `listen/endpoints`):
//! shared by the configuration and the exposure check, which neither
//! imports the other for it.

/// The endpoint strings of a `connect/endpoints` or `listen/endpoints`
/// value: a list, or a list per mode (that of `mode`, or with `None` every
/// mode's).
pub(crate) fn endpoints_in(value: Option<&serde_json::Value>, mode: Option<&str>) -> Vec<String> {
    let strings = |v: &serde_json::Value| -> Vec<String> {
        v.as_array().into_iter().flatten().filter_map(|e| e.as_str().map(str::to_owned)).collect()
    };
    match (value, mode) {
        (Some(serde_json::Value::Object(per_mode)), Some(mode)) => per_mode.get(mode).map(strings).unwrap_or_default(),
        (Some(serde_json::Value::Object(per_mode)), None) => per_mode.values().flat_map(strings).collect(),
        (Some(list), _) => strings(list),
        (None, _) => Vec::new(),
    }
}
