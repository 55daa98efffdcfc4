//! Where parameter and topology files come from: files on disk, or files shipped inside
//! p2sim (`builtin:<path>`: the reference parameter sets and the shipped topologies).

use plant_vehicle_assembly::resolve::join;
use plant_vehicle_assembly::FileResolver;

/// Resolves `builtin:` names through [`crate::builtin`] and everything else on disk.
#[derive(Debug, Clone, Copy, Default)]
pub struct Resolver;

impl FileResolver for Resolver {
    fn read(&self, base: &str, reference: &str) -> Result<(String, String), String> {
        let name = join(base, reference);
        if let Some(path) = name.strip_prefix("builtin:") {
            return crate::builtin::file(path)
                .map(|t| (t.to_string(), name.clone()))
                .ok_or_else(|| {
                    format!(
                        "no such shipped file{}; shipped files: {}",
                        resolved_note(reference, &name),
                        crate::builtin::names().join(", ")
                    )
                });
        }
        plant_data::files::read_json_text(std::path::Path::new(&name))
            .map(|t| (t, name.clone()))
            .map_err(|e| format!("{e}{}", resolved_note(reference, &name)))
    }
}

/// " (resolved to NAME)" when the reference was relative, else nothing (the caller names the
/// reference already).
fn resolved_note(reference: &str, name: &str) -> String {
    if reference == name {
        String::new()
    } else {
        format!(" (resolved to {name})")
    }
}

/// The files the parameters of `topo` read, every include followed (as the assembly reads
/// them: references resolved from the working folder, shipped `builtin:` files left out): the
/// inputs an output must not overwrite. A reference that does not resolve is left out (the
/// build reports it).
pub fn parameter_files(topo: &plant_vehicle_assembly::Topology) -> Vec<std::path::PathBuf> {
    struct Recording(std::cell::RefCell<Vec<String>>);
    impl FileResolver for Recording {
        fn read(&self, base: &str, reference: &str) -> Result<(String, String), String> {
            let r = Resolver.read(base, reference);
            if let Ok((_, name)) = &r {
                self.0.borrow_mut().push(name.clone());
            }
            r
        }
    }
    let rec = Recording(Default::default());
    for c in &topo.components {
        let _ = plant_vehicle_assembly::resolve::resolve_params(&rec, &c.id, "", &c.params);
    }
    let mut names = rec.0.into_inner();
    names.sort();
    names.dedup();
    names
        .into_iter()
        .filter(|n| !n.starts_with("builtin:"))
        .map(std::path::PathBuf::from)
        .collect()
}
