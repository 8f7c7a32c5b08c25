use super::*;

fn cc(v: &[(f64, usize)]) -> Vec<CountChange> {
    v.iter()
        .map(|&(turn, count)| CountChange { turn, count })
        .collect()
}

#[test]
fn onset_needs_the_count_to_persist_and_the_record_to_last() {
    // A flicker at 5 (3 turns), bands from 20 on.
    let h = cc(&[(0.0, 0), (5.0, 2), (8.0, 0), (20.0, 3), (40.0, 4)]);
    assert_eq!(onset_turn(&h, 10.0, 150.0), Some(20.0));
    // Bands at 145 of a 150-turn record have not persisted 10 turns.
    assert_eq!(onset_turn(&cc(&[(0.0, 0), (145.0, 2)]), 10.0, 150.0), None);
    assert_eq!(onset_turn(&cc(&[(0.0, 0)]), 10.0, 150.0), None);
    // A change between two non-zero counts does not restart the clock.
    let h = cc(&[(0.0, 0), (30.0, 2), (35.0, 4), (38.0, 0)]);
    assert_eq!(onset_turn(&h, 10.0, 150.0), None);
    assert_eq!(onset_turn(&h, 8.0, 150.0), Some(30.0));
    assert_eq!(count_at(&h, 36.0), 4);
    assert_eq!(count_at(&h, 35.0), 4);
    assert_eq!(count_at(&h, 10.0), 0);
    assert_eq!(count_at(&[], 10.0), 0);
}

#[test]
fn the_contrast_is_the_spread_across_slices() {
    assert!((axial_std(&[0.2, 0.4, f64::NAN, 0.2, 0.4]) - 0.1).abs() < 1e-15);
    assert_eq!(axial_std(&[0.3; 8]), 0.0);
}

#[test]
fn f32_at_larger_steps_is_a_setting_judged_beside_its_sweep_dt() {
    let o = OutcomeOptions {
        f32_dts: vec![0.0125, 0.005, 0.01],
        ..OutcomeOptions::full()
    };
    let keys: Vec<String> = o.settings().iter().map(Setting::key).collect();
    assert_eq!(
        keys[7..10],
        ["dt0.005-f32", "dt0.01-f32", "dt0.0125-f32"].map(String::from)
    );
    assert!(
        o.settings()[7..10]
            .iter()
            .all(|s| s.knob() == Knob::Arithmetic)
    );
    o.validate().unwrap();
    // An f32 dt outside the f64 sweep has nothing to be judged with.
    let outside = OutcomeOptions {
        f32_dts: vec![0.011],
        ..OutcomeOptions::full()
    };
    let e = outside.validate().unwrap_err().to_string();
    assert!(e.contains("0.011") && e.contains("add"), "{e}");
}

#[test]
fn settings_keys_and_the_plan_order() {
    let o = OutcomeOptions::full();
    let keys: Vec<String> = o.settings().iter().map(Setting::key).collect();
    assert_eq!(
        keys,
        [
            "dt0.0025",
            "dt0.005",
            "dt0.0075",
            "dt0.01",
            "dt0.0125",
            "dt0.015",
            "dt0.02",
            "dt0.005-f32",
            "dt0.005-skin0.8"
        ]
    );
    let plan = o.plan();
    assert_eq!(plan.len(), 2 * 9 * 5);
    // The reference and the paper's dt of the segregating scene come first, seed by seed.
    let head: Vec<(Scene, String, u64)> = plan[..10]
        .iter()
        .map(|r| (r.scene, r.setting.key(), r.seed))
        .collect();
    assert_eq!(head[0], (Scene::A, "dt0.0025".into(), 1));
    assert_eq!(head[4], (Scene::A, "dt0.0025".into(), 5));
    assert_eq!(head[5], (Scene::A, "dt0.005".into(), 1));
    // Then A's other dts up to 0.0125, then the control.
    assert!(plan[10..25].iter().all(|r| r.scene == Scene::A));
    assert_eq!(plan[25].scene, Scene::F);
    assert_eq!(plan[25].setting, o.reference());
    assert!(plan.last().unwrap().setting.dt > 0.0125);
    assert_eq!(
        plan[0].file_name(&o),
        "A-L64-T150-dt0.0025-seed1.json".to_string()
    );
    o.validate().unwrap();
}
