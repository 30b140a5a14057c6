//! Helpers shared by the loopback tests.

/// A UDP port on 127.0.0.1 that was free a moment ago.
#[allow(dead_code)]
pub fn free_udp_port() -> u16 {
    std::net::UdpSocket::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// Checks `value` against the JSON-schema keywords the recording's schemas
/// use (`type`, `enum`, `minimum`, `maximum`, `properties`, `required`,
/// `items`); the error names the path of the first mismatch.
#[allow(dead_code)]
pub fn validate(
    schema: &serde_json::Value,
    value: &serde_json::Value,
    path: &str,
) -> Result<(), String> {
    use serde_json::Value;
    let fits = |t: &str| match t {
        "object" => value.is_object(),
        "array" => value.is_array(),
        "string" => value.is_string(),
        "number" => value.is_number(),
        "integer" => value.is_i64() || value.is_u64(),
        "boolean" => value.is_boolean(),
        "null" => value.is_null(),
        _ => true,
    };
    match schema.get("type") {
        Some(Value::String(t)) if !fits(t) => return Err(format!("{path}: not {t}: {value}")),
        Some(Value::Array(ts)) if !ts.iter().any(|t| t.as_str().is_some_and(fits)) => {
            return Err(format!("{path}: none of {ts:?}: {value}"))
        }
        _ => {}
    }
    if let Some(Value::Array(e)) = schema.get("enum") {
        if !e.contains(value) {
            return Err(format!("{path}: {value} not in {e:?}"));
        }
    }
    if let (Some(min), Some(x)) = (
        schema.get("minimum").and_then(Value::as_f64),
        value.as_f64(),
    ) {
        if x < min {
            return Err(format!("{path}: {x} < {min}"));
        }
    }
    if let (Some(max), Some(x)) = (
        schema.get("maximum").and_then(Value::as_f64),
        value.as_f64(),
    ) {
        if x > max {
            return Err(format!("{path}: {x} > {max}"));
        }
    }
    if let (Some(Value::Array(req)), Some(obj)) = (schema.get("required"), value.as_object()) {
        for r in req.iter().filter_map(Value::as_str) {
            if !obj.contains_key(r) {
                return Err(format!("{path}: `{r}` missing"));
            }
        }
    }
    if let (Some(Value::Object(props)), Some(obj)) = (schema.get("properties"), value.as_object()) {
        for (k, s) in props {
            if let Some(v) = obj.get(k) {
                validate(s, v, &format!("{path}.{k}"))?;
            }
        }
    }
    if let (Some(items), Some(arr)) = (schema.get("items"), value.as_array()) {
        for (k, v) in arr.iter().enumerate() {
            validate(items, v, &format!("{path}[{k}]"))?;
        }
    }
    Ok(())
}
