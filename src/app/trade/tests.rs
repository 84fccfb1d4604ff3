use super::*;

const TRADE: &str = r#"
name = "t"
scene = "scene.toml"
set = ["run.t_end=1e-8"]
[reference]
label = "fine"
set = ["discretisation.dx=8e-6"]
[[settings]]
label = "coarse"
set = ["discretisation.dx=1e-5"]
[[settings]]
label = "fast"
set = ["time.cfl_acoustic=0.45"]
[[figures]]
name = "spread"
key = "splat.max_spread_factor"
error = "relative"
[[figures]]
name = "energy"
key = "conservation.energy_error_rel_kinetic"
error = "value"
"#;

fn parse(text: &str) -> Result<Trade> {
    Trade::from_toml(text, Path::new("/x/trade.toml"))
}

fn err(text: &str) -> String {
    format!("{:#}", parse(text).unwrap_err())
}

#[test]
fn a_trade_file_parses_reference_first() {
    let t = parse(TRADE).unwrap();
    assert_eq!(t.scene, PathBuf::from("/x/scene.toml"));
    assert_eq!(t.cost, CostMeasure::WallS);
    let labels: Vec<&str> = t.settings.iter().map(|s| s.label.as_str()).collect();
    assert_eq!(labels, ["fine", "coarse", "fast"]);
    assert!(t.settings[0].reference && !t.settings[1].reference);
    let c = t.cases();
    assert_eq!(c[2].name, "case_002");
    assert_eq!(c[2].overrides, ["run.t_end=1e-8", "time.cfl_acoustic=0.45"]);
    assert_eq!(c[0].values, [("setting".to_string(), "fine".to_string())]);
}

#[test]
fn bad_trade_files_are_refused_by_name() {
    let e = err(&TRADE.replace("error = \"value\"", "error = \"value\"\nunits = \"1\""));
    assert!(e.contains("unknown field `units`"), "{e}");
    let e = err(&TRADE.replace("label = \"fast\"", "label = \"coarse\""));
    assert!(e.contains("`coarse` is used twice"), "{e}");
    let e = err(&TRADE.replace("label = \"fast\"", "label = \"fine\""));
    assert!(e.contains("`fine` is used twice (the reference"), "{e}");
    let e = err(&TRADE.replace("name = \"energy\"", "name = \"spread\""));
    assert!(e.contains("figure name `spread` is used twice"), "{e}");
    let e = err(&TRADE.replace("\"relative\"", "\"squared\""));
    assert!(e.contains("unknown variant `squared`"), "{e}");
    let e = err(&TRADE.replace("splat.max_spread_factor", "splat..max"));
    assert!(e.contains("figure `spread`: key `splat..max`"), "{e}");
    let e = err(&TRADE.replace("error = \"value\"", "error = \"value\"\nexact = 0.1"));
    assert!(
        e.contains("figure `energy`: `exact` with error = \"value\""),
        "{e}"
    );
    let e = err(&TRADE.replace("error = \"relative\"", "error = \"relative\"\nexact = 0"));
    assert!(e.contains("exact = 0 with error = \"relative\""), "{e}");
    let cut = TRADE.find("[reference]").unwrap();
    let tail = TRADE.find("[[settings]]").unwrap();
    let e = err(&format!("{}{}", &TRADE[..cut], &TRADE[tail..]));
    assert!(e.contains("no [reference]"), "{e}");
    let e = err(&TRADE[..TRADE.find("[[settings]]").unwrap()]);
    assert!(e.contains("no [[settings]]"), "{e}");
    let e = err(&TRADE[..TRADE.find("[[figures]]").unwrap()]);
    assert!(e.contains("no [[figures]]"), "{e}");
    let e = err(&TRADE.replace("label = \"fast\"", "label = \"a\\nb\""));
    assert!(e.contains("control character"), "{e}");
    let e = err(&TRADE
        .replace("cost = ", "")
        .replace("name = \"t\"", "name = \"t\"\ncost = \"watts\""));
    assert!(e.contains("unknown variant `watts`"), "{e}");
}

#[test]
fn the_pareto_front_keeps_the_undominated() {
    let p = [
        Some((1.0, 0.5)),
        Some((2.0, 0.1)),
        Some((2.0, 0.2)), // dominated by (2, 0.1)
        Some((3.0, 0.0)),
        None,
        Some((4.0, 0.0)), // dominated by (3, 0)
        Some((1.0, 0.5)), // equal to the first: both stay
    ];
    assert_eq!(pareto(&p), [true, true, false, true, false, false, true]);
}

#[test]
fn errors_by_kind() {
    assert_eq!(error_of(ErrorKind::Relative, 1.5, Some(2.0)), Ok(0.25));
    assert_eq!(error_of(ErrorKind::Absolute, 1.5, Some(2.0)), Ok(0.5));
    assert_eq!(error_of(ErrorKind::Value, 1e-3, None), Ok(1e-3));
    assert!(error_of(ErrorKind::Relative, 1.0, Some(0.0)).is_err());
    assert!(error_of(ErrorKind::Absolute, 1.0, None).is_err());
}

#[test]
fn keys_walk_objects_and_arrays() {
    let v: serde_json::Value = serde_json::json!({
        "splat": {"max_spread_factor": 1.5, "first_contact_s": null},
        "bodies": [{"particles": 10}, {"particles": 20}]
    });
    assert_eq!(number_at(&v, "splat.max_spread_factor"), Ok(1.5));
    assert_eq!(number_at(&v, "bodies.1.particles"), Ok(20.0));
    assert!(number_at(&v, "splat.first_contact_s")
        .unwrap_err()
        .contains("null"));
    assert!(number_at(&v, "splat")
        .unwrap_err()
        .contains("several values"));
    assert!(number_at(&v, "splat.spread")
        .unwrap_err()
        .contains("has no `splat.spread`"));
    assert_eq!(
        suggestions(&v, "max_spread_factor"),
        ["splat.max_spread_factor"]
    );
}

/// A trade folder with fake runs: the reference and two settings; `runs[k]` is case k's run.json or None.
fn folder(name: &str, figures: Vec<Figure>, runs: &[Option<serde_json::Value>]) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("splat_trade_{name}_{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let plan = TradePlan {
        name: name.into(),
        scene: "s.toml".into(),
        set: vec![],
        cost: CostMeasure::WallS,
        settings: (0..runs.len())
            .map(|k| Setting {
                label: format!("s{k}"),
                set: vec![],
                reference: k == 0,
            })
            .collect(),
        figures,
    };
    crate::io::output::write_json(&dir.join(PLAN_FILE), &plan).unwrap();
    for (k, r) in runs.iter().enumerate() {
        if let Some(r) = r {
            let d = dir.join(crate::app::plan::case_name(k));
            std::fs::create_dir_all(&d).unwrap();
            crate::io::output::write_json(&d.join("run.json"), r).unwrap();
        }
    }
    dir
}

fn run(status: &str, wall: f64, spread: f64) -> Option<serde_json::Value> {
    Some(serde_json::json!({
        "status": status, "wall_s": wall, "steps": 100, "particles": 10, "gpu_bytes": 2097152,
        "splat": {"max_spread_factor": spread}
    }))
}

fn spread(error: ErrorKind, exact: Option<f64>) -> Figure {
    Figure {
        name: "spread".into(),
        key: "splat.max_spread_factor".into(),
        error,
        exact,
    }
}

#[test]
fn collect_measures_against_the_reference_and_marks_the_front() {
    let dir = folder(
        "front",
        vec![
            spread(ErrorKind::Relative, None),
            Figure {
                name: "typo".into(),
                key: "splat.max_spread".into(),
                error: ErrorKind::Absolute,
                exact: None,
            },
        ],
        &[
            run("completed", 10.0, 2.0),
            run("completed", 5.0, 1.5),
            run("completed", 6.0, 1.0),
            run("stopped: NaN", 1.0, 2.0),
            None,
        ],
    );
    let c = collect(&dir).unwrap();
    let e: Vec<Option<f64>> = c.rows.iter().map(|r| r.figures[0].error).collect();
    assert_eq!(e, [Some(0.0), Some(0.25), Some(0.5), None, None]);
    let front: Vec<bool> = c.rows.iter().map(|r| r.figures[0].pareto).collect();
    assert_eq!(front, [true, true, false, false, false]);
    assert_eq!(c.rows[1].particle_steps, Some(1000.0));
    assert_eq!(c.rows[4].status, "not run");
    // The mistyped key: empty cells and a note that names it and what run.json has.
    assert!(c.rows.iter().all(|r| r.figures[1].error.is_none()));
    let notes = c.notes.join("\n");
    assert!(
        notes.contains(
            "typo: no completed run has `splat.max_spread` (run.json has splat.max_spread_factor)"
        ),
        "{notes}"
    );
    let md = std::fs::read_to_string(dir.join("trade.md")).unwrap();
    assert!(
        md.contains("| s0 (reference) | completed | 10.0 | 1000 | 100 | 10 | 2.0 | 0* | - |"),
        "{md}"
    );
    let csv = std::fs::read_to_string(dir.join("trade.csv")).unwrap();
    assert!(csv.starts_with("setting,case,reference,status,wall_s,particle_steps,steps,particles,gpu_bytes,spread value,spread error,spread pareto,"), "{csv}");
    assert!(dir.join("trade.png").exists() && dir.join("trade.json").exists());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn exact_values_and_a_missing_reference() {
    let dir = folder(
        "exact",
        vec![
            spread(ErrorKind::Absolute, Some(1.0)),
            spread(ErrorKind::Relative, None),
        ]
        .into_iter()
        .enumerate()
        .map(|(k, mut f)| {
            f.name = format!("f{k}");
            f
        })
        .collect(),
        &[None, run("completed", 5.0, 1.5)],
    );
    let c = tabulate(&dir).unwrap();
    assert_eq!(c.rows[1].figures[0].error, Some(0.5));
    assert_eq!(c.rows[1].figures[0].target, Some(1.0));
    assert!(c.rows[1].figures[1].error.is_none());
    assert!(c
        .notes
        .iter()
        .any(|n| n.contains("f1: no errors: the reference `s0` has not completed")));
    // Nothing run: refused.
    let none = folder(
        "none",
        vec![spread(ErrorKind::Relative, None)],
        &[None, None],
    );
    let e = collect(&none).unwrap_err().to_string();
    assert!(e.contains("none of the 2 settings has run"), "{e}");
    assert!(!none.join("trade.csv").exists());
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&none);
}
