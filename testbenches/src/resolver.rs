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
