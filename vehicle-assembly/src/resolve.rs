//! Parameter-file resolution and `--set` overrides.

use serde_json::Value;

use crate::error::TopologyError;
use crate::AssemblyError;

/// Reads the parameter files a topology references. `base` is the location of the topology
/// (a directory path or `builtin:<dir>`), `reference` the string in the topology.
pub trait FileResolver {
    /// The JSON text of `reference` seen from `base`, and the resolved name used in errors.
    fn read(&self, base: &str, reference: &str) -> Result<(String, String), String>;
}

/// Joins a reference with a base: `builtin:` and absolute paths stand alone.
pub fn join(base: &str, reference: &str) -> String {
    if reference.starts_with("builtin:") || reference.starts_with('/') || base.is_empty() {
        return reference.to_string();
    }
    let sep = if base.ends_with('/') || base.ends_with(':') {
        ""
    } else {
        "/"
    };
    format!("{base}{sep}{reference}")
}

/// The directory part of a resolved file name (`builtin:wsu_p2/ess.json` -> `builtin:wsu_p2`).
pub fn dir_of(name: &str) -> String {
    match name.rfind('/') {
        Some(i) => name[..i].to_string(),
        None => match name.strip_prefix("builtin:") {
            Some(_) => "builtin:".to_string(),
            None => String::new(),
        },
    }
}

fn load(
    resolver: &dyn FileResolver,
    id: &str,
    base: &str,
    reference: &str,
) -> Result<(Value, String), AssemblyError> {
    let (text, name) =
        resolver
            .read(base, reference)
            .map_err(|message| AssemblyError::ParamFile {
                id: id.to_string(),
                file: reference.to_string(),
                message,
            })?;
    let v: Value = serde_json::from_str(&text).map_err(|e| AssemblyError::ParamFile {
        id: id.to_string(),
        file: name.clone(),
        message: e.to_string(),
    })?;
    Ok((v, name))
}

/// Merges `over` into `base`: objects into objects key by key, anything else replaced.
pub(crate) fn merge(base: &mut Value, over: Value) {
    match (base, over) {
        (Value::Object(b), Value::Object(o)) => {
            for (k, v) in o {
                match b.get_mut(&k) {
                    Some(slot) if slot.is_object() && v.is_object() => merge(slot, v),
                    _ => {
                        b.insert(k, v);
                    }
                }
            }
        }
        (b, o) => *b = o,
    }
}

/// Joins the file references of a component's `params` with `dir` by the rules of
/// [`resolve_params`]: a string `params` names a file, so does a `$base`, and so does any other
/// member's string that ends in `.json` (how a topology read from a base in another folder keeps
/// its files). An empty `dir` leaves them as written.
pub fn rebase_params(params: &mut Value, dir: &str) {
    fn walk(v: &mut Value, dir: &str, top: bool) {
        match v {
            Value::String(s) if top || s.ends_with(".json") => *s = join(dir, s),
            Value::Object(m) => {
                for (k, x) in m.iter_mut() {
                    if matches!(x, Value::String(_)) {
                        walk(x, dir, k == "$base");
                    }
                }
            }
            _ => {}
        }
    }
    walk(params, dir, true);
}

/// Resolves a component's `params` to one JSON object (rules in [`crate::topology`]).
/// Returns the value and the name of the main file (for error messages; empty when inline).
/// A file that includes itself, directly or through others, is an error naming both files.
pub fn resolve_params(
    resolver: &dyn FileResolver,
    id: &str,
    base: &str,
    params: &Value,
) -> Result<(Value, String), AssemblyError> {
    let mut walk = Walk {
        chain: Vec::new(),
        loads: 0,
    };
    resolve_in(resolver, id, base, params, &mut walk)
}

/// Deepest chain of included files.
const MAX_INCLUDE_DEPTH: usize = 16;

/// Most files one component's parameters may load, includes of includes counted each time
/// (a file that includes the next one eight times, twelve levels deep, would load 8^12).
const MAX_INCLUDE_LOADS: usize = 1000;

/// The state of one resolution: the include chain (outermost first) and the files loaded.
struct Walk {
    chain: Vec<String>,
    loads: usize,
}

/// Loads `reference` seen from `base` as a link of the include `chain` (the files being
/// resolved, outermost first) and resolves what it holds.
fn include(
    resolver: &dyn FileResolver,
    id: &str,
    base: &str,
    reference: &str,
    walk: &mut Walk,
) -> Result<(Value, String), AssemblyError> {
    walk.loads += 1;
    if walk.loads > MAX_INCLUDE_LOADS {
        return Err(AssemblyError::ParamFile {
            id: id.into(),
            file: reference.into(),
            message: format!(
                "the parameters load more than {MAX_INCLUDE_LOADS} files (includes of includes)"
            ),
        });
    }
    let chain = &mut walk.chain;
    let (v, name) = load(resolver, id, base, reference)?;
    if let Some(i) = chain.iter().position(|f| *f == name) {
        let includer = chain.last().cloned().unwrap_or_default();
        let via = if i + 1 < chain.len() {
            format!(" (through {})", chain[i + 1..].join(", "))
        } else {
            String::new()
        };
        return Err(AssemblyError::ParamFile {
            id: id.into(),
            file: includer,
            message: format!("includes {name}, which includes it again{via}: an include loop"),
        });
    }
    if chain.len() >= MAX_INCLUDE_DEPTH {
        return Err(AssemblyError::ParamFile {
            id: id.into(),
            file: name,
            message: format!("parameter files nest more than {MAX_INCLUDE_DEPTH} deep"),
        });
    }
    chain.push(name.clone());
    let r = resolve_in(resolver, id, &dir_of(&name), &v, walk);
    walk.chain.pop();
    Ok((r?.0, name))
}

fn resolve_in(
    resolver: &dyn FileResolver,
    id: &str,
    base: &str,
    params: &Value,
    walk: &mut Walk,
) -> Result<(Value, String), AssemblyError> {
    match params {
        Value::String(reference) => include(resolver, id, base, reference, walk),
        Value::Object(map) => {
            let mut out = Value::Object(Default::default());
            let mut file = String::new();
            if let Some(Value::String(reference)) = map.get("$base") {
                let (v, name) = include(resolver, id, base, reference, walk)?;
                out = v;
                file = name;
            }
            let mut rest = serde_json::Map::new();
            for (k, v) in map {
                if k == "$base" {
                    continue;
                }
                let v = match v {
                    Value::String(s) if s.ends_with(".json") => {
                        include(resolver, id, base, s, walk)?.0
                    }
                    _ => v.clone(),
                };
                rest.insert(k.clone(), v);
            }
            merge(&mut out, Value::Object(rest));
            Ok((out, file))
        }
        other => Ok((other.clone(), String::new())),
    }
}

/// Sets `path` (dot-separated, e.g. `thermal.mass_kg` or `gear_ratios.0`) in `params` to
/// `value`. The path must already exist: an unknown path is an error listing the keys there.
///
/// One exception: `ext.<key>` may name an extension parameter that is not yet set (the
/// component's parameter schema then decides whether it exists), so that a model extension
/// or a fault can be switched on from the command line.
pub fn set_path(params: &mut Value, path: &str, value: Value) -> Result<(), TopologyError> {
    set_path_in(params, path, value).map_err(|message| TopologyError::ParamPath {
        path: path.to_string(),
        message,
    })
}

fn set_path_in(params: &mut Value, path: &str, value: Value) -> Result<(), String> {
    if let (Some(key), Value::Object(map)) = (path.strip_prefix("ext."), &mut *params) {
        if !key.contains('.') {
            let ext = map
                .entry("ext")
                .or_insert_with(|| Value::Object(Default::default()));
            if let Value::Object(e) = ext {
                e.insert(key.to_string(), value);
                return Ok(());
            }
        }
    }
    let mut cur = params;
    let parts: Vec<&str> = path.split('.').collect();
    for (n, part) in parts.iter().enumerate() {
        let last = n + 1 == parts.len();
        match cur {
            Value::Object(map) => {
                if !map.contains_key(*part) {
                    let mut keys: Vec<&String> = map.keys().collect();
                    keys.sort();
                    let keys: Vec<&str> = keys.iter().map(|s| s.as_str()).collect();
                    return Err(format!(
                        "no parameter \"{part}\" here; parameters: {}",
                        keys.join(", ")
                    ));
                }
                let slot = map
                    .get_mut(*part)
                    .ok_or_else(|| format!("no parameter \"{part}\""))?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                cur = slot;
            }
            Value::Array(items) => {
                let i: usize = part
                    .parse()
                    .map_err(|_| format!("\"{part}\" is not an index into a list"))?;
                let len = items.len();
                let slot = items
                    .get_mut(i)
                    .ok_or_else(|| format!("index {i} is past the end of a list of {len}"))?;
                if last {
                    *slot = value;
                    return Ok(());
                }
                cur = slot;
            }
            _ => return Err(format!("\"{part}\" is inside a value that has no fields")),
        }
    }
    Ok(())
}

/// Parses a `--set` value: JSON when it parses (numbers, booleans, lists), else a string.
pub fn parse_value(text: &str) -> Value {
    serde_json::from_str(text).unwrap_or_else(|_| Value::String(text.to_string()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::HashMap;

    struct Mem(HashMap<String, String>);
    impl FileResolver for Mem {
        fn read(&self, base: &str, reference: &str) -> Result<(String, String), String> {
            let name = join(base, reference);
            self.0
                .get(&name)
                .cloned()
                .map(|t| (t, name.clone()))
                .ok_or(format!("{name}: no such file"))
        }
    }

    #[test]
    fn resolves_strings_bases_and_nested_files() {
        let mut m = HashMap::new();
        m.insert(
            "builtin:ref/a.json".to_string(),
            r#"{"x": 1, "sub": {"y": 2, "z": 3}}"#.to_string(),
        );
        m.insert("builtin:ref/b.json".to_string(), r#"{"w": 4}"#.to_string());
        let r = Mem(m);
        let (v, f) =
            resolve_params(&r, "c", "builtin:ref", &Value::String("a.json".into())).unwrap();
        assert_eq!(v["sub"]["z"], 3);
        assert_eq!(f, "builtin:ref/a.json");
        let p = serde_json::json!({"$base": "a.json", "sub": {"z": 9}, "other": "b.json"});
        let (v, _) = resolve_params(&r, "c", "builtin:ref", &p).unwrap();
        assert_eq!(v["sub"]["y"], 2);
        assert_eq!(v["sub"]["z"], 9);
        assert_eq!(v["other"]["w"], 4);
        let e =
            resolve_params(&r, "c", "builtin:ref", &Value::String("nope.json".into())).unwrap_err();
        assert!(e.to_string().contains("nope.json"), "{e}");
    }

    #[test]
    fn include_loops_name_both_files() {
        let mut m = HashMap::new();
        m.insert(
            "d/a.json".to_string(),
            r#"{"$base": "b.json", "x": 1}"#.to_string(),
        );
        m.insert("d/b.json".to_string(), r#"{"sub": "a.json"}"#.to_string());
        m.insert("d/c.json".to_string(), r#""c.json""#.to_string());
        let r = Mem(m);
        let e = resolve_params(&r, "ess", "d", &Value::String("a.json".into())).unwrap_err();
        let msg = e.to_string();
        assert!(
            msg.contains("d/b.json") && msg.contains("includes d/a.json") && msg.contains("loop"),
            "{msg}"
        );
        let e = resolve_params(&r, "ess", "d", &Value::String("c.json".into())).unwrap_err();
        assert!(e.to_string().contains("d/c.json: includes d/c.json"), "{e}");
        // The same file twice, side by side, is no loop.
        let mut m = HashMap::new();
        m.insert(
            "d/a.json".to_string(),
            r#"{"p": "b.json", "q": "b.json"}"#.to_string(),
        );
        m.insert("d/b.json".to_string(), r#"{"w": 4}"#.to_string());
        let (v, _) = resolve_params(&Mem(m), "c", "d", &Value::String("a.json".into())).unwrap();
        assert_eq!(v["q"]["w"], 4);
        // A fan-out of includes is bounded: 8 references per file, 12 files deep.
        let mut m = HashMap::new();
        for level in 0..12 {
            let refs: serde_json::Map<String, Value> = (0..8)
                .map(|k| (format!("k{k}"), Value::from(format!("f{}.json", level + 1))))
                .collect();
            m.insert(format!("d/f{level}.json"), Value::Object(refs).to_string());
        }
        m.insert("d/f12.json".to_string(), "{}".to_string());
        let e = resolve_params(&Mem(m), "c", "d", &Value::String("f0.json".into())).unwrap_err();
        assert!(e.to_string().contains("more than 1000 files"), "{e}");
    }

    #[test]
    fn set_path_requires_an_existing_parameter() {
        let mut v = serde_json::json!({"mass_kg": 1.0, "ratios": [1.0, 2.0], "t": {"a": 1}});
        set_path(&mut v, "mass_kg", parse_value("2.5")).unwrap();
        set_path(&mut v, "ratios.1", parse_value("3")).unwrap();
        set_path(&mut v, "t.a", parse_value("7")).unwrap();
        assert_eq!(v["mass_kg"], 2.5);
        assert_eq!(v["ratios"][1], 3);
        let e = set_path(&mut v, "masss_kg", parse_value("1")).unwrap_err();
        assert_eq!(
            e.to_string(),
            "no parameter \"masss_kg\" here; parameters: mass_kg, ratios, t"
        );
        set_path(&mut v, "ext.extra_mass_kg", parse_value("100")).unwrap();
        assert_eq!(v["ext"]["extra_mass_kg"], 100);
    }
}
