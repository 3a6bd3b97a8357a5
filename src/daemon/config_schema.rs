//! The JSON Schema of robeld's configuration file, generated from the
//! configuration's types (`schemars`, from the same serde attributes that
//! read the file), so that it cannot drift from what robeld accepts.
//!
//! It is shipped as `config/robeld.schema.json` (a test checks the shipped
//! copy is the generated one) and printed by `robeld --config-schema`.
//! Editors that read JSON Schemas for TOML (taplo, "Even Better TOML")
//! complete and check a configuration that starts with the line
//! `#:schema ./robeld.schema.json`.

use schemars::generate::SchemaSettings;

use super::config::Config;

/// Where the schema is shipped, under the data root (src/shipped.rs).
pub const SCHEMA_FILE: &str = "config/robeld.schema.json";

/// The schema of [`Config`], as JSON Schema draft 7 (the version TOML
/// editors read).
pub fn config_schema() -> serde_json::Value {
    let generator = SchemaSettings::draft07().into_generator();
    let schema = generator.into_root_schema_for::<Config>();
    schema.to_value()
}

/// The schema as the shipped file holds it: pretty-printed, ending in a newline.
pub fn config_schema_text() -> String {
    let mut text = serde_json::to_string_pretty(&config_schema()).expect("a schema serializes");
    text.push('\n');
    text
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Resolves `{"$ref": "#/definitions/X"}` against the root.
    fn resolve<'a>(root: &'a serde_json::Value, node: &'a serde_json::Value) -> &'a serde_json::Value {
        let mut node = node;
        // a field with a default is `allOf: [{$ref}]` (draft 7 ignores a $ref's siblings);
        // `Option<T>` is `anyOf: [{$ref}, {type: null}]`; a plain field is the $ref itself
        for _ in 0..4 {
            if let Some([only]) = node.get("allOf").and_then(|a| a.as_array()).map(Vec::as_slice) {
                node = only;
            } else if let Some(r) = node.get("$ref").and_then(|r| r.as_str()) {
                let name = r.trim_start_matches("#/definitions/");
                node = &root["definitions"][name];
            } else if let Some(any) = node.get("anyOf").and_then(|a| a.as_array()) {
                node = any.iter().find(|n| n.get("type") != Some(&serde_json::json!("null"))).unwrap_or(node);
                if node.get("$ref").is_none() {
                    break;
                }
            } else {
                break;
            }
        }
        node
    }

    /// Every key of `table` is a property of `schema`, recursively: the
    /// schema would not flag any key robeld accepts in this file.
    fn keys_known(root: &serde_json::Value, schema: &serde_json::Value, table: &toml::Table, at: &str) {
        let schema = resolve(root, schema);
        let properties = schema.get("properties").and_then(|p| p.as_object());
        let open_map = schema.get("additionalProperties").filter(|a| a.is_object());
        for (key, value) in table {
            let child = match (properties.and_then(|p| p.get(key)), open_map) {
                (Some(child), _) => child,
                (None, Some(map_values)) => map_values,
                (None, None) => panic!("{at}{key}: not in the schema"),
            };
            if let toml::Value::Table(t) = value {
                keys_known(root, child, t, &format!("{at}{key}."));
            }
        }
    }

    #[test]
    fn shipped_schema_is_the_generated_one() {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(SCHEMA_FILE);
        let shipped = std::fs::read_to_string(&path).unwrap_or_default();
        assert!(
            shipped == config_schema_text(),
            "{} is out of date: regenerate it with `robeld --config-schema > {SCHEMA_FILE}`",
            path.display()
        );
    }

    #[test]
    fn schema_closes_every_section_and_knows_the_shipped_configs() {
        let root = config_schema();
        // deny_unknown_fields becomes additionalProperties: false, so editors flag typos
        assert_eq!(root["additionalProperties"], serde_json::json!(false));
        for section in ["robot", "socket", "access", "watchdog", "log", "faults", "control", "supervisor", "fleet"] {
            let s = resolve(&root, &root["properties"][section]);
            assert_eq!(s["additionalProperties"], serde_json::json!(false), "[{section}] is not closed");
        }
        let outcome = resolve(&root, &resolve(&root, &root["properties"]["supervisor"])["properties"]["outcome"]);
        assert!(outcome["properties"].get("timeout_s").is_some());
        for file in ["config/robeld.toml", "deploy/etc/robel/robeld.toml"] {
            let text = std::fs::read_to_string(std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(file)).unwrap();
            let table: toml::Table = toml::from_str(&text).unwrap();
            keys_known(&root, &root, &table, "");
        }
    }

    #[test]
    fn a_key_robeld_refuses_is_outside_the_schema() {
        let root = config_schema();
        let table: toml::Table = toml::from_str("[control]\nfailure_cots = 3.0\n").unwrap();
        let refused = std::panic::catch_unwind(|| keys_known(&root, &root, &table, ""));
        assert!(refused.is_err());
        assert!(toml::from_str::<Config>("[control]\nfailure_cots = 3.0\n").is_err());
    }

    #[test]
    fn enums_list_the_spellings_serde_reads() {
        let root = config_schema();
        let text = serde_json::to_string(&root).unwrap();
        for spelling in ["\"on-failure\"", "\"journald\"", "\"initial_expansion\"", "\"hardware\""] {
            assert!(text.contains(spelling), "{spelling} missing from the schema");
        }
    }
}
