//! The scene reference in docs/scenes.md against the schema: its example scene parses and validates, the
//! values it shows for the optional sections are the schema's defaults, and every key the schema has is named in
//! the reference pages. A key added, renamed or given another default without the docs fails here.

use splat::scene::Scene;
use toml::{Table, Value};

const SCENES_MD: &str = include_str!("../docs/scenes.md");
/// Pages that document sections of their own (linked from docs/scenes.md).
const OTHER_PAGES: [&str; 3] = [
    include_str!("../docs/contacts.md"),
    include_str!("../docs/symmetry.md"),
    include_str!("../docs/outputs.md"),
];

/// Sections of a scene that are optional as a whole: the example shows their defaults.
const OPTIONAL_SECTIONS: [&str; 7] = [
    "correction",
    "neighbours",
    "mechanics",
    "time",
    "conservation",
    "heat",
    "output",
];

/// Keys of the optional sections whose example value is not the default, each with the reason it is shown.
const SHOWN_OTHER_THAN_DEFAULT: [(&str, &str); 3] = [
    // On by default only when the bodies' temperatures differ: the example states it.
    ("heat.enabled", "derived from the bodies' temperatures"),
    // The example asks for an extra frame field and two post-contact outputs to show the syntax.
    ("output.extra_frame_fields", "an example of the list"),
    ("output.after_contact", "an example of the list"),
];

/// The ```toml block of docs/scenes.md.
fn example() -> String {
    let start = SCENES_MD.find("```toml\n").expect("a toml block") + "```toml\n".len();
    let len = SCENES_MD[start..].find("```").expect("its end");
    SCENES_MD[start..start + len].to_string()
}

fn table_of(scene: &Scene) -> Table {
    toml::from_str(&scene.to_toml_string()).expect("a scene serialises to a table")
}

/// Every dotted key path of the leaves of `v` (arrays of tables by their entries' keys, without an index).
fn leaf_keys(prefix: &str, v: &Value, out: &mut Vec<String>) {
    match v {
        Value::Table(t) => {
            for (k, x) in t {
                let p = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaf_keys(&p, x, out);
            }
        }
        Value::Array(a) if a.iter().all(Value::is_table) && !a.is_empty() => {
            for x in a {
                leaf_keys(prefix, x, out);
            }
        }
        _ => out.push(prefix.to_string()),
    }
}

/// Equal as TOML values, an integer equal to a float of the same value (`0` and `0.0`).
fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::Float(x), Value::Integer(i)) | (Value::Integer(i), Value::Float(x)) => {
            *x == *i as f64
        }
        (Value::Array(x), Value::Array(y)) => {
            x.len() == y.len() && x.iter().zip(y).all(|(p, q)| same(p, q))
        }
        _ => a == b,
    }
}

#[test]
fn the_example_scene_parses_and_validates() {
    Scene::from_toml_str(&example()).unwrap_or_else(|e| panic!("docs/scenes.md's example: {e}"));
}

#[test]
fn the_example_shows_the_defaults_of_the_optional_sections() {
    let text = example();
    let given: Table = toml::from_str(&text).unwrap();
    let mut bare = given.clone();
    for s in OPTIONAL_SECTIONS {
        bare.remove(s);
    }
    let defaults = table_of(&Scene::from_toml_str(&toml::to_string(&bare).unwrap()).unwrap());
    let mut wrong = Vec::new();
    let mut compare = |path: String, shown: &Value, default: Option<&Value>| {
        if SHOWN_OTHER_THAN_DEFAULT.iter().any(|(k, _)| *k == path) {
            return;
        }
        if !default.is_some_and(|d| same(shown, d)) {
            wrong.push(format!(
                "{path}: docs show {shown}, the default is {default:?}"
            ));
        }
    };
    for s in OPTIONAL_SECTIONS {
        let Some(Value::Table(shown)) = given.get(s) else {
            continue;
        };
        let Some(Value::Table(def)) = defaults.get(s) else {
            panic!("the defaults have no [{s}]");
        };
        for (k, v) in shown {
            match v {
                Value::Table(sub) => {
                    for (k2, v2) in sub {
                        let d = def.get(k).and_then(|t| t.get(k2));
                        compare(format!("{s}.{k}.{k2}"), v2, d);
                    }
                }
                _ => compare(format!("{s}.{k}"), v, def.get(k)),
            }
        }
    }
    assert!(
        wrong.is_empty(),
        "docs/scenes.md is out of date:\n{}",
        wrong.join("\n")
    );
}

#[test]
fn every_schema_key_is_named_in_the_reference() {
    // The shipped scenes together use every section; their serialised forms hold every key with its default.
    let mut keys = Vec::new();
    for entry in std::fs::read_dir(concat!(env!("CARGO_MANIFEST_DIR"), "/configs")).unwrap() {
        let path = entry.unwrap().path();
        let text = std::fs::read_to_string(&path).unwrap();
        let Ok(scene) = Scene::from_toml_str(&text) else {
            continue; // sweep and trade files
        };
        leaf_keys("", &Value::Table(table_of(&scene)), &mut keys);
    }
    keys.sort();
    keys.dedup();
    assert!(keys.len() > 50, "{keys:?}");
    let pages: Vec<&str> = std::iter::once(SCENES_MD).chain(OTHER_PAGES).collect();
    let named = |word: &str| {
        pages.iter().any(|p| {
            p.match_indices(word).any(|(i, _)| {
                let before = p[..i].chars().next_back();
                let after = p[i + word.len()..].chars().next();
                let edge = |c: Option<char>| !c.is_some_and(|c| c.is_alphanumeric() || c == '_');
                edge(before) && edge(after)
            })
        })
    };
    let missing: Vec<&String> = keys
        .iter()
        .filter(|k| {
            let leaf = k.rsplit('.').next().unwrap();
            // Materials and bodies are keyed by the user's names.
            !named(leaf)
        })
        .collect();
    assert!(
        missing.is_empty(),
        "keys the reference pages do not name: {missing:?}"
    );
}
