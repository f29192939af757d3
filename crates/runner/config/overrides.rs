//! `--set KEY=VALUE`: overrides any key of a scenario with a TOML value, for sweeps from a
//! shell: `--set controller.eps=0.02`, `--set 'initial.q=[0,0,0,-0.4,2.1,-0.1]'`,
//! `--set integrator.method=rk4` (a bare word that is not a TOML value is taken as a string).

/// Applies one `KEY=VALUE` to `table`.
///
/// # Errors
/// A message if the argument has no `=`, the key is empty, or a parent is not a table.
pub fn apply(table: &mut toml::Table, arg: &str) -> Result<(), String> {
    let (key, raw) = arg
        .split_once('=')
        .ok_or_else(|| "expected KEY=VALUE, e.g. controller.eps=0.02".to_string())?;
    let key = key.trim();
    if key.is_empty() || key.split('.').any(str::is_empty) {
        return Err(format!(
            "key `{key}` is not a dotted path like `controller.eps`"
        ));
    }
    let value = parse_value(raw.trim());
    let mut parts: Vec<&str> = key.split('.').collect();
    let leaf = parts.pop().expect("non-empty");
    let mut cur = table;
    for (depth, p) in parts.iter().enumerate() {
        let entry = cur
            .entry((*p).to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        cur = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{}` is not a table", parts[..=depth].join(".")))?;
    }
    cur.insert(leaf.to_string(), value);
    Ok(())
}

/// A TOML value, or the raw text as a string.
fn parse_value(raw: &str) -> toml::Value {
    let doc = format!("v = {raw}");
    match doc.parse::<toml::Table>() {
        Ok(mut t) => t.remove("v").expect("parsed key"),
        Err(_) => toml::Value::String(raw.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn overrides_numbers_arrays_and_words() {
        let mut t: toml::Table = "[controller]\neps = 0.01\n".parse().unwrap();
        apply(&mut t, "controller.eps=0.02").unwrap();
        apply(&mut t, "initial.q=[0,0,0,-0.4,2.1,-0.1]").unwrap();
        apply(&mut t, "integrator.method=rk4").unwrap();
        assert_eq!(t["controller"]["eps"].as_float(), Some(0.02));
        assert_eq!(t["initial"]["q"].as_array().unwrap().len(), 6);
        assert_eq!(t["integrator"]["method"].as_str(), Some("rk4"));
        assert!(apply(&mut t, "controller.eps").is_err());
        assert!(apply(&mut t, "controller.eps.x=1").is_err());
    }
}
