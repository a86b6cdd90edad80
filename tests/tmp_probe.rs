#[test]
fn probe() {
    let text = std::fs::read_to_string(std::env::var("PROBE").unwrap()).unwrap();
    let mut s = stickslip::Scenario::from_json_str(&text).unwrap();
    if std::env::var("EXACT").is_ok() {
        s.solver.engine = stickslip::scenario::EngineKind::Exact;
    }
    let r = stickslip::run(&s);
    println!("{:?}", r.map(|r| (r.events.len(), r.steady_step)));
}
