//! THE list of the library's learners. Every front end reads it: `lqc algorithms`, the
//! names `--algorithm` takes, the sweep's `algorithm` key, Python's `lqc.algorithms()`,
//! the defaults in help texts. A line here is all a new learner adds outside its own file.

use serde_json::{Map, Value};

use super::{Algorithm, Kind, Learner};
use crate::error::SettingsError;
use crate::model_free::{ModelFreeCeSettings, ReinforceSettings};
use crate::settings::{
    GaussNewtonSettings, IpoSettings, ModelFreeIpoSettings, ModelFreeRpgSettings, RpgSettings,
};
use crate::TransferSettings;

/// The library's learners, exact first.
pub static LEARNERS: &[Registered] = &[
    Registered::of::<RpgSettings>(),
    Registered::of::<IpoSettings>(),
    Registered::of::<GaussNewtonSettings>(),
    Registered::of::<TransferSettings>(),
    Registered::of::<ModelFreeRpgSettings>(),
    Registered::of::<ModelFreeIpoSettings>(),
    Registered::of::<ModelFreeCeSettings>(),
    Registered::of::<ReinforceSettings>(),
];

/// The library's learners ([`LEARNERS`]).
pub fn learners() -> &'static [Registered] {
    LEARNERS
}

/// The registry as `lqc algorithms --json` and Python's `lqc.algorithms()` give it:
/// `[{"name", "kind", "summary", "settings": {KEY: {"default", "doc"}}}]`.
pub fn to_json() -> Value {
    Value::Array(
        LEARNERS
            .iter()
            .map(|r| {
                let settings: Map<String, Value> = r
                    .settings()
                    .into_iter()
                    .map(|d| {
                        (
                            d.key,
                            serde_json::json!({"default": d.default, "doc": d.doc}),
                        )
                    })
                    .collect();
                serde_json::json!({
                    "name": r.name,
                    "kind": r.kind.as_str(),
                    "summary": r.summary,
                    "settings": settings,
                })
            })
            .collect(),
    )
}

/// One learner of the registry: its name, kind, summary, defaults and settings' docs.
pub struct Registered {
    /// The learner's name.
    pub name: &'static str,
    /// Exact or model-free.
    pub kind: Kind,
    /// One line on what it does.
    pub summary: &'static str,
    defaults: fn() -> Algorithm,
    parse: fn(Value) -> Result<Algorithm, serde_json::Error>,
    schema: fn() -> schemars::Schema,
}

/// One setting of a learner: its key, default and one-line doc.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SettingDoc {
    /// The key (`--set KEY=VALUE`, a `[[run]]` key, a Python keyword).
    pub key: String,
    /// The default (`null`: unset, the doc says what rule applies).
    pub default: Value,
    /// The first sentence of the field's doc comment.
    pub doc: String,
}

impl Registered {
    /// The entry of learner `T`.
    pub const fn of<T: Learner>() -> Self {
        Self {
            name: T::NAME,
            kind: T::KIND,
            summary: T::SUMMARY,
            defaults: defaults_of::<T>,
            parse: parse_as::<T>,
            schema: schema_of::<T>,
        }
    }

    /// The learner with its defaults.
    pub fn defaults(&self) -> Algorithm {
        (self.defaults)()
    }

    /// The learner with the settings of a JSON object (its run file's `settings` without
    /// the tag), by the settings' own deserializer.
    pub fn parse(&self, settings: Value) -> Result<Algorithm, SettingsError> {
        (self.parse)(settings)
            .map_err(|e| SettingsError::Malformed(format!("algorithm {}: {e}", self.name)))
    }

    /// The name a front end of one kind shows: a model-free learner without its
    /// `model-free-` prefix (`lqc model-free --algorithm ipo`, Python's
    /// `lqc.model_free(algorithm="ipo")`).
    pub fn short_name(&self) -> &'static str {
        match self.kind {
            Kind::ModelFree => self.name.strip_prefix("model-free-").unwrap_or(self.name),
            Kind::Exact => self.name,
        }
    }

    /// Every setting with its default and doc, generated from the settings type (its
    /// serde defaults and the doc comments of its fields, through its JSON schema). The
    /// keys of a variant the defaults do not use (the critic's keys of model-free RPG)
    /// are listed with that variant's defaults.
    pub fn settings(&self) -> Vec<SettingDoc> {
        let defaults = self.defaults().settings_map();
        let schema = (self.schema)();
        let root = schema.as_value();
        let mut found: Map<String, Value> = Map::new();
        collect(root, root, &mut found, 0);
        let mut docs: Vec<SettingDoc> = found
            .into_iter()
            .map(|(key, info)| {
                let default = defaults
                    .get(&key)
                    .cloned()
                    .or_else(|| info.get("default").cloned())
                    .unwrap_or(Value::Null);
                let doc = info
                    .get("description")
                    .and_then(Value::as_str)
                    .map(first_sentence)
                    .unwrap_or_default();
                SettingDoc { key, default, doc }
            })
            .collect();
        // The defaults' order (the struct's) first, then the other variants' keys.
        let position = |k: &str| defaults.keys().position(|d| d == k).unwrap_or(usize::MAX);
        docs.sort_by_key(|d| position(&d.key));
        docs
    }
}

fn defaults_of<T: Learner>() -> Algorithm {
    Algorithm::new(T::default())
}

fn parse_as<T: Learner>(v: Value) -> Result<Algorithm, serde_json::Error> {
    serde_json::from_value::<T>(v).map(Algorithm::new)
}

fn schema_of<T: Learner>() -> schemars::Schema {
    schemars::schema_for!(T)
}

/// The properties of `schema` and of every subschema it combines (`allOf`, `oneOf`,
/// `anyOf`, `$ref` into `$defs`), into `out`: a tag property (`const`) becomes a doc
/// listing the variants.
fn collect(schema: &Value, root: &Value, out: &mut Map<String, Value>, depth: usize) {
    if depth > 16 {
        return;
    }
    if let Some(r) = schema.get("$ref").and_then(Value::as_str) {
        if let Some(name) = r.strip_prefix("#/$defs/") {
            if let Some(def) = root.get("$defs").and_then(|d| d.get(name)) {
                collect(def, root, out, depth + 1);
            }
        }
    }
    if let Some(props) = schema.get("properties").and_then(Value::as_object) {
        for (key, p) in props {
            if let Some(tag) = p.get("const").and_then(Value::as_str) {
                let entry = out
                    .entry(key.clone())
                    .or_insert_with(|| serde_json::json!({"description": "", "variants": []}));
                if let Some(v) = entry.get_mut("variants").and_then(Value::as_array_mut) {
                    v.push(Value::String(tag.to_string()));
                    let names: Vec<&str> = v.iter().filter_map(Value::as_str).collect();
                    let doc = format!("One of: {}.", names.join(", "));
                    entry["description"] = Value::String(doc);
                }
                continue;
            }
            out.entry(key.clone()).or_insert_with(|| p.clone());
        }
    }
    for combinator in ["allOf", "oneOf", "anyOf"] {
        if let Some(subs) = schema.get(combinator).and_then(Value::as_array) {
            for s in subs {
                collect(s, root, out, depth + 1);
            }
        }
    }
}

/// The first sentence (or line) of a doc comment, joined to one line, its intra-doc links
/// as plain code (`` [`X`] `` as `` `X` ``).
fn first_sentence(doc: &str) -> String {
    let para = doc
        .split("\n\n")
        .next()
        .unwrap_or(doc)
        .replace('\n', " ")
        .replace("[`", "`")
        .replace("`]", "`")
        .replace("``", "")
        .replace("`super::", "`")
        .replace("`crate::", "`");
    match para.find(". ") {
        Some(i) => para[..=i].to_string(),
        None => para.trim().to_string(),
    }
}

/// The learner named `name`: any name of [`LEARNERS`]; with `kind`, only that kind's
/// learners, by their [`Registered::short_name`] too. An unknown name lists the known
/// ones.
pub fn find(name: &str, kind: Option<Kind>) -> Result<&'static Registered, SettingsError> {
    let of_kind = |r: &&Registered| kind.is_none_or(|k| r.kind == k);
    LEARNERS
        .iter()
        .filter(of_kind)
        .find(|r| r.name == name || (kind.is_some() && r.short_name() == name))
        .ok_or_else(|| {
            let names: Vec<&str> = LEARNERS
                .iter()
                .filter(of_kind)
                .map(|r| {
                    if kind.is_some() {
                        r.short_name()
                    } else {
                        r.name
                    }
                })
                .collect();
            SettingsError::Malformed(format!(
                "unknown algorithm `{}` (known: {})",
                crate::error::cut(name),
                names.join(", ")
            ))
        })
}
