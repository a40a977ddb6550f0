//! `lqc algorithms`: the library's registry of learners, each setting with its default
//! and doc (generated from the settings types); and the `--set KEY=VALUE` settings every
//! learning command takes.

use lqc::learner::registry::learners;
use lqc::Kind;
use lqc_io::error::{UserError, UserResult};
use serde_json::{Map, Value};

/// Flags of `lqc algorithms`.
#[derive(clap::Args, Debug)]
pub struct AlgorithmsArgs {
    /// Print JSON: [{"name", "kind", "summary", "settings": {KEY: {"default", "doc"}}}].
    #[arg(long)]
    pub json: bool,
}

/// The registry's learners of `kind` (every one: `None`) as text: name, summary, and each
/// setting's key, default and doc. `short`: model-free learners by their short names.
pub fn listing(kind: Option<Kind>, short: bool) -> String {
    let mut out = String::new();
    for r in learners()
        .iter()
        .filter(|r| kind.is_none_or(|k| r.kind == k))
    {
        let name = if short { r.short_name() } else { r.name };
        out.push_str(&format!("{name} ({}): {}\n", r.kind.as_str(), r.summary));
        for d in r.settings() {
            out.push_str(&format!("    {} = {}  {}\n", d.key, d.default, d.doc));
        }
    }
    out
}

/// The help text after a learning command's flags: its learners and their settings.
pub fn help(kind: Kind) -> String {
    format!(
        "Learners (--algorithm) and their settings (--set KEY=VALUE, VALUE as JSON or a \
         string; `null` for unset):\n{}",
        listing(Some(kind), true)
    )
}

/// Every `--set KEY=VALUE` of a `command` as a settings map (VALUE is JSON, or a string).
pub fn parse_set(command: &str, items: &[String]) -> UserResult<Map<String, Value>> {
    let mut given = Map::new();
    for item in items {
        let Some((key, value)) = item.split_once('=') else {
            return Err(UserError::input(format!(
                "{command}: --set {}: expected KEY=VALUE",
                lqc::error::cut(item)
            )));
        };
        let value = serde_json::from_str(value.trim())
            .unwrap_or_else(|_| Value::String(value.trim().to_string()));
        given.insert(key.trim().to_string(), value);
    }
    Ok(given)
}

/// Run `lqc algorithms`.
pub fn run_cmd(a: &AlgorithmsArgs) -> UserResult<()> {
    let text = if a.json {
        serde_json::to_string_pretty(&lqc::learner::registry::to_json())
            .expect("JSON of the registry")
            + "\n"
    } else {
        listing(None, false)
    };
    lqc_io::output::write_rendered(None, text)
}
