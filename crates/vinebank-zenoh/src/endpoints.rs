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

/// The host part of a Zenoh endpoint `proto/host[:port][#...|?...]`, an
/// IPv6 address without its brackets; `None` without a protocol.
#[must_use]
pub fn endpoint_host(endpoint: &str) -> Option<&str> {
    let (_proto, rest) = endpoint.split_once('/')?;
    let addr = rest.split(['#', '?']).next().unwrap_or(rest);
    let host = addr.rsplit_once(':').map_or(addr, |(h, _port)| h);
    Some(host.trim_start_matches('[').trim_end_matches(']'))
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_host_of_an_endpoint() {
        use super::endpoint_host;
        assert_eq!(endpoint_host("tls/router.farm:7447"), Some("router.farm"));
        assert_eq!(endpoint_host("tls/[fd00::1]:7447#iface=eth0"), Some("fd00::1"));
        assert_eq!(endpoint_host("tcp/10.0.0.1:7447"), Some("10.0.0.1"));
        assert_eq!(endpoint_host("nonsense"), None);
    }
}
