//! What the command line prints: results on stdout (a closed pipe ends the program quietly),
//! warnings on stderr, and the common fields of every `--json` object.

use std::io::Write;

use serde_json::Value;

/// The error of a write to a closed stdout (`p2sim list | head -1`): the program ends with
/// exit code 0 and prints nothing more.
#[derive(Debug, thiserror::Error)]
#[error("stdout closed")]
pub struct ClosedStdout;

/// Writes `text` to stdout. A closed pipe is [`ClosedStdout`]; another write error is an error.
pub fn print(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match out.write_all(text.as_bytes()).and_then(|_| out.flush()) {
        Ok(()) => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Err(ClosedStdout.into()),
        Err(e) => Err(anyhow::anyhow!("writing to stdout: {e}")),
    }
}

/// Prints `warning: <msg>` on stderr (a closed stderr is ignored).
pub fn warn(msg: &str) {
    let _ = writeln!(std::io::stderr().lock(), "warning: {msg}");
}

/// The provenance header of a report written now from the log at `data`: this program's
/// version, its command line (shell-quoted) and the log's checksum.
pub fn provenance(data: &[std::path::PathBuf]) -> anyhow::Result<plant_report::Provenance> {
    let files = data
        .iter()
        .map(|d| plant_report::DataFile::of(d).map_err(|e| anyhow::anyhow!("{}: {e}", d.display())))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let args: Vec<String> = std::env::args_os()
        .map(|a| a.to_string_lossy().into_owned())
        .collect();
    Ok(plant_report::Provenance::now(
        format!("p2sim {}", crate::cli::VERSION),
        plant_report::shell_join(&args),
        files,
    ))
}

/// The `--json` object of a command: `value` (an object) with `schema_version` and
/// `warnings` (the command's and any the object carried), and no `null`: a value that could
/// not be computed is taken out and named in `omitted` (with a warning: it is a gap in the
/// program, not in the data).
pub fn json_object(mut value: Value, warnings: &[String]) -> Value {
    if !value.is_object() {
        value = serde_json::json!({ "result": value });
    }
    let mut all: Vec<String> = Vec::new();
    if let Some(Value::Array(w)) = value.get("warnings") {
        all.extend(w.iter().filter_map(|x| x.as_str().map(String::from)));
    }
    for w in warnings {
        if !all.contains(w) {
            all.push(w.clone());
        }
    }
    let mut nulls = Vec::new();
    strip_nulls(&mut value, "", &mut nulls);
    if let Some(obj) = value.as_object_mut() {
        if !nulls.is_empty() {
            let omitted = obj
                .entry("omitted")
                .or_insert_with(|| Value::Object(Default::default()));
            if let Value::Object(o) = omitted {
                for n in &nulls {
                    o.entry(n.clone())
                        .or_insert_with(|| Value::from("could not be computed"));
                }
            }
            all.push(format!(
                "could not be computed and left out: {}",
                nulls.join(", ")
            ));
        }
        obj.insert(
            "schema_version".into(),
            Value::from(plant_testbenches::run::SCHEMA_VERSION),
        );
        obj.insert("warnings".into(), Value::from(all));
    }
    value
}

/// Removes every `null` member of every object (and replaces a `null` array element by the
/// string `"n/a"`), collecting the paths.
fn strip_nulls(v: &mut Value, path: &str, found: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            let keys: Vec<String> = m.keys().cloned().collect();
            for k in keys {
                let p = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                if m.get(&k).is_some_and(Value::is_null) {
                    m.remove(&k);
                    found.push(p);
                } else if let Some(x) = m.get_mut(&k) {
                    strip_nulls(x, &p, found);
                }
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter_mut().enumerate() {
                let p = format!("{path}[{i}]");
                if x.is_null() {
                    *x = Value::from("n/a");
                    found.push(p);
                } else {
                    strip_nulls(x, &p, found);
                }
            }
        }
        _ => {}
    }
}

/// Prints the `--json` object of a command (see [`json_object`]).
pub fn print_json(value: Value, warnings: &[String]) -> anyhow::Result<()> {
    let v = json_object(value, warnings);
    print(&(serde_json::to_string_pretty(&v)? + "\n"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn json_objects_have_no_null_and_carry_the_common_fields() {
        let v = json_object(
            serde_json::json!({"a": 1.0, "b": f64::NAN, "c": {"d": null}, "e": [1, null],
                               "warnings": ["x"]}),
            &["y".to_string(), "x".to_string()],
        );
        let text = v.to_string();
        assert!(!text.contains("null"), "{text}");
        assert_eq!(v["schema_version"], plant_testbenches::run::SCHEMA_VERSION);
        let w: Vec<&str> = v["warnings"]
            .as_array()
            .into_iter()
            .flatten()
            .filter_map(|x| x.as_str())
            .collect();
        assert_eq!(w[..2], ["x", "y"]);
        assert!(w[2].contains("b") && w[2].contains("c.d"), "{w:?}");
        assert!(v["omitted"]["b"].is_string());
    }
}
