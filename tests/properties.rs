//! Property tests (proptest, a fixed number of cases each, a few seconds in all): the scene parser and its
//! validation on the schema's keys set to random values of random types, the checkpoint reader on random cuts
//! and byte flips of a real checkpoint, and the sweep expander on random parameters. Each input is either
//! accepted whole or refused with an error; none panics.

mod cli;
use cli::{bin, fresh_dir, ok};

use proptest::prelude::*;
use splat::scene::Scene;
use std::path::PathBuf;
use std::sync::OnceLock;

/// Cases per property: enough to reach every key and kind of value several times, few enough that each
/// property takes a few seconds in a debug build.
const CASES: u32 = 256;

fn config() -> ProptestConfig {
    ProptestConfig {
        cases: CASES,
        failure_persistence: None,
        ..ProptestConfig::default()
    }
}

/// The shipped tiny box scene, resolved: every key of the schema that a scene of boxes has.
fn base_scene() -> &'static (String, Vec<String>) {
    static BASE: OnceLock<(String, Vec<String>)> = OnceLock::new();
    BASE.get_or_init(|| {
        let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs/tiny_box.toml");
        let scene = Scene::from_file(&path).unwrap();
        let text = scene.to_toml_string();
        let value: toml::Value = toml::from_str(&text).unwrap();
        let mut keys = Vec::new();
        leaf_keys(&value, String::new(), &mut keys);
        (text, keys)
    })
}

/// The dotted paths (array elements by index) of every leaf of `v`.
fn leaf_keys(v: &toml::Value, prefix: String, out: &mut Vec<String>) {
    let join = |k: &str| {
        if prefix.is_empty() {
            k.to_string()
        } else {
            format!("{prefix}.{k}")
        }
    };
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                leaf_keys(x, join(k), out);
            }
        }
        toml::Value::Array(a) if a.iter().any(|x| x.is_table()) => {
            for (i, x) in a.iter().enumerate() {
                leaf_keys(x, join(&i.to_string()), out);
            }
        }
        _ => out.push(prefix),
    }
}

/// A TOML value of a random type, as `--set` takes it.
fn any_value() -> impl Strategy<Value = String> {
    prop_oneof![
        any::<i64>().prop_map(|v| v.to_string()),
        any::<f64>().prop_map(|v| format!("{v:e}")),
        prop_oneof![
            Just(0.0),
            Just(-1.0),
            Just(1e-300),
            Just(1e300),
            Just(0.5),
            Just(2.0)
        ]
        .prop_map(|v: f64| format!("{v:e}")),
        Just("nan".to_string()),
        Just("inf".to_string()),
        Just("-inf".to_string()),
        any::<bool>().prop_map(|v| v.to_string()),
        "[a-z_]{0,8}".prop_map(|s| format!("\"{s}\"")),
        "[a-z_]{1,8}",
        Just("[]".to_string()),
        Just("[1.0, 2.0, 3.0]".to_string()),
        Just("[\"a\"]".to_string()),
        Just("{ a = 1 }".to_string()),
    ]
}

/// Checks what the parser made of `result`: a scene that was accepted validates, and its TOML parses back to
/// the same scene with the same identity.
fn accepted_whole(result: Result<Scene, splat::scene::SceneError>) -> Result<(), TestCaseError> {
    if let Ok(scene) = result {
        prop_assert!(scene.validate().is_ok());
        let text = scene.to_toml_string();
        let back = Scene::from_toml_str(&text);
        prop_assert!(back.is_ok(), "its own TOML is refused: {:?}", back.err());
        let back = back.unwrap();
        prop_assert_eq!(back.to_toml_string(), text);
        prop_assert_eq!(
            splat::io::checkpoint::scene_identity(&back),
            splat::io::checkpoint::scene_identity(&scene)
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn scene_keys_with_random_values_are_accepted_whole_or_refused(
        picks in proptest::collection::vec((any::<prop::sample::Index>(), any_value()), 1..4),
        extra in proptest::option::of(("[a-z]{1,6}\\.[a-z]{1,6}", any_value())),
    ) {
        let (text, keys) = base_scene();
        let mut overrides: Vec<String> =
            picks.iter().map(|(i, v)| format!("{}={v}", i.get(keys))).collect();
        if let Some((k, v)) = extra {
            overrides.push(format!("{k}={v}"));
        }
        accepted_whole(Scene::from_toml_str_with_overrides(text, &overrides))?;
    }

    #[test]
    fn scene_text_with_random_cuts_is_accepted_whole_or_refused(
        cut in any::<prop::sample::Index>(),
        len in 0usize..64,
        insert in "[ -~\n]{0,8}",
    ) {
        let (text, _) = base_scene();
        let bytes = text.as_bytes();
        let at = cut.index(bytes.len());
        let end = (at + len).min(bytes.len());
        let mut mutated = bytes[..at].to_vec();
        mutated.extend_from_slice(insert.as_bytes());
        mutated.extend_from_slice(&bytes[end..]);
        if let Ok(s) = String::from_utf8(mutated) {
            accepted_whole(Scene::from_toml_str(&s))?;
        }
    }
}

/// The bytes of a real checkpoint: the tiny box scene run to 1 ns.
fn checkpoint_bytes() -> &'static Vec<u8> {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let dir = fresh_dir("property_checkpoint");
        ok(
            bin()
                .arg("run")
                .arg(cli::config("tiny_box.toml"))
                .arg("--out")
                .arg(&dir)
                .args(["--t-end", "1e-9", "--quiet"])
                .output()
                .unwrap(),
            "the tiny_box run",
        );
        let bytes = std::fs::read(dir.join(splat::io::checkpoint::FILE)).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(splat::io::checkpoint::decode(&bytes).is_ok());
        bytes
    })
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn cut_checkpoints_are_refused(cut in any::<prop::sample::Index>()) {
        let bytes = checkpoint_bytes();
        let at = cut.index(bytes.len());
        prop_assert!(splat::io::checkpoint::decode(&bytes[..at]).is_err(), "cut at {} of {}", at, bytes.len());
    }

    #[test]
    fn flipped_checkpoints_are_refused(
        flips in proptest::collection::vec((any::<prop::sample::Index>(), 1u8..=255), 1..4),
    ) {
        let mut bytes = checkpoint_bytes().clone();
        for (i, x) in &flips {
            let at = i.index(bytes.len());
            bytes[at] ^= x;
        }
        if bytes != *checkpoint_bytes() {
            prop_assert!(splat::io::checkpoint::decode(&bytes).is_err());
        }
    }

    #[test]
    fn random_bytes_are_refused(junk in proptest::collection::vec(any::<u8>(), 0..512)) {
        prop_assert!(splat::io::checkpoint::decode(&junk).is_err());
    }
}

/// A folder with the tiny box scene, for the sweep files to name.
fn sweep_dir() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let dir = fresh_dir("property_sweeps");
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::copy(cli::config("tiny_box.toml"), dir.join("tiny_box.toml")).unwrap();
        dir
    })
}

/// One `[[parameters]]` of a sweep file: a key (some repeated on purpose) with `values` or a `range`.
fn any_parameter() -> impl Strategy<Value = String> {
    let key = prop_oneof![
        Just("bodies.0.velocity.2"),
        Just("discretisation.dx"),
        Just("run.t_end"),
        Just("no.such.key"),
    ];
    let values = proptest::collection::vec(
        prop_oneof![
            any::<f64>().prop_map(|v| format!("{v:e}")),
            "[a-z]{0,4}".prop_map(|s| format!("\"{s}\"")),
            any::<bool>().prop_map(|v| v.to_string()),
        ],
        0..5,
    )
    .prop_map(|v| format!("values = [{}]", v.join(", ")));
    let count = prop_oneof![
        0u64..30,
        Just(10_000),
        Just(10_001),
        Just(100_000_000_000),
        Just(u64::MAX >> 1)
    ];
    let end = prop_oneof![any::<f64>(), -1e3..1e3f64, Just(f64::NAN), Just(0.0)];
    let range = (end.clone(), end, count, any::<bool>()).prop_map(|(a, b, n, log)| {
        let f = |v: f64| {
            if v.is_nan() {
                "nan".to_string()
            } else {
                format!("{v:e}")
            }
        };
        format!(
            "range = {{ start = {}, stop = {}, count = {n}, log = {log} }}",
            f(a),
            f(b)
        )
    });
    (key, prop_oneof![values, range])
        .prop_map(|(k, v)| format!("[[parameters]]\nkey = \"{k}\"\n{v}\n"))
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn sweeps_expand_to_their_product_or_are_refused(
        params in proptest::collection::vec(any_parameter(), 0..4),
    ) {
        let dir = sweep_dir();
        let path = dir.join(format!("sweep_{}.toml", std::process::id()));
        let text = format!("scene = \"tiny_box.toml\"\n{}", params.concat());
        std::fs::write(&path, &text).unwrap();
        if let Ok(sweep) = splat::app::sweep::Sweep::from_file(&path) {
            let product: usize = sweep.parameters.iter().map(|p| p.values.len()).product();
            prop_assert!((1..=splat::app::sweep::MAX_CASES).contains(&product), "{}", text);
            let cases = sweep.cases();
            prop_assert_eq!(cases.len(), product);
            let mut names: Vec<&str> = cases.iter().map(|c| c.name.as_str()).collect();
            names.sort();
            names.dedup();
            prop_assert_eq!(names.len(), product);
            for c in &cases {
                prop_assert_eq!(c.values.len(), sweep.parameters.len());
                for ((k, v), p) in c.values.iter().zip(&sweep.parameters) {
                    prop_assert_eq!(k, &p.key);
                    prop_assert!(p.values.contains(v));
                }
            }
        }
    }
}
