//! `--set KEY=VALUE`: overrides any key of a scenario with a TOML value, for sweeps from a
//! shell: `--set controller.eps=0.02`, `--set 'initial.q=[0,0,0,-0.4,2.1,-0.1]'`,
//! `--set integrator.method=rk4` (a bare word that is not a TOML value is taken as a string).
//! A key may index an array, 0-based: `--set 'task[1].frame="tool0"'` sets the frame of the
//! second `[[task]]`, `--set 'initial.q[2]=0.1'` one element of `q`.

/// One step of a key: a name, then the indices that follow it (`task[1]` → `("task", [1])`).
fn segment(text: &str) -> Result<(&str, Vec<usize>), String> {
    let (name, mut rest) = match text.find('[') {
        Some(k) => (&text[..k], &text[k..]),
        None => (text, ""),
    };
    let mut indices = Vec::new();
    while !rest.is_empty() {
        let inner = rest
            .strip_prefix('[')
            .and_then(|r| r.split_once(']'))
            .ok_or_else(|| format!("`{text}`: expected `name[index]`, e.g. `task[1]`"))?;
        let index = inner.0.trim().parse::<usize>().map_err(|_| {
            format!(
                "`{text}`: index `{}` is not a whole number >= 0 (indices are 0-based)",
                inner.0
            )
        })?;
        indices.push(index);
        rest = inner.1;
    }
    if name.is_empty() {
        return Err(format!("`{text}` has no name before its index"));
    }
    Ok((name, indices))
}

/// `value[indices…]`, with a message naming `path` (the key so far) when an index is out of
/// range or the value is not an array.
fn index_into<'v>(
    mut value: &'v mut toml::Value,
    indices: &[usize],
    path: &mut String,
) -> Result<&'v mut toml::Value, String> {
    for &i in indices {
        let toml::Value::Array(items) = value else {
            return Err(format!("`{path}` is not an array: it cannot take `[{i}]`"));
        };
        let len = items.len();
        value = items.get_mut(i).ok_or_else(|| {
            format!("`{path}[{i}]` is out of range: `{path}` has {len} entries (0-based)")
        })?;
        path.push_str(&format!("[{i}]"));
    }
    Ok(value)
}

/// Applies one `KEY=VALUE` to `table`.
///
/// # Errors
/// A message if the argument has no `=`, the key is empty, a parent is not a table, or an
/// index is malformed or out of range.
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
    let mut parts: Vec<(&str, Vec<usize>)> =
        key.split('.').map(segment).collect::<Result<_, _>>()?;
    let (leaf, leaf_indices) = parts.pop().expect("non-empty");
    let mut cur = table;
    let mut path = String::new();
    for (name, indices) in &parts {
        if !path.is_empty() {
            path.push('.');
        }
        path.push_str(name);
        // A missing plain table is made; a missing array is not guessed.
        let entry = if indices.is_empty() {
            cur.entry((*name).to_string())
                .or_insert_with(|| toml::Value::Table(toml::Table::new()))
        } else {
            cur.get_mut(*name)
                .ok_or_else(|| format!("`{path}` is not in the scenario: it cannot be indexed"))?
        };
        let entry = index_into(entry, indices, &mut path)?;
        cur = entry
            .as_table_mut()
            .ok_or_else(|| format!("`{path}` is not a table"))?;
    }
    if leaf_indices.is_empty() {
        cur.insert(leaf.to_string(), value);
        return Ok(());
    }
    if !path.is_empty() {
        path.push('.');
    }
    path.push_str(leaf);
    let array = cur
        .get_mut(leaf)
        .ok_or_else(|| format!("`{path}` is not in the scenario: it cannot be indexed"))?;
    *index_into(array, &leaf_indices, &mut path)? = value;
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

    #[test]
    fn issue_25_an_index_reaches_one_table_of_an_array_or_one_element() {
        let mut t: toml::Table =
            "[[task]]\nframe = \"a\"\n[[task]]\nframe = \"b\"\n[initial]\nq = [1, 2, 3]\n"
                .parse()
                .unwrap();
        apply(&mut t, "task[1].frame=\"tool0\"").unwrap();
        assert_eq!(t["task"][0]["frame"].as_str(), Some("a"));
        assert_eq!(t["task"][1]["frame"].as_str(), Some("tool0"));
        apply(&mut t, "initial.q[2]=0.5").unwrap();
        assert_eq!(t["initial"]["q"][2].as_float(), Some(0.5));
        let err = |arg: &str| apply(&mut t.clone(), arg).unwrap_err();
        assert_eq!(
            err("task[2].frame=x"),
            "`task[2]` is out of range: `task` has 2 entries (0-based)"
        );
        assert!(
            err("task[-1].frame=x").contains("not a whole number"),
            "{}",
            err("task[-1].frame=x")
        );
        assert!(err("task[1.frame=x").contains("expected `name[index]`"));
        assert_eq!(
            err("robot[0].urdf=x"),
            "`robot` is not in the scenario: it cannot be indexed"
        );
        assert!(err("initial[0].q=1").contains("`initial` is not an array"));
    }
}
