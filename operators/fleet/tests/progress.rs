//! Progress comes from the network, and lets go of reservations: a report that cannot be true
//! is refused and counted, and changes nothing; a true one is taken.

use fleet::Dispatcher;
use roadmap::RoadMap;
use roadmap::orders::Progress;

#[test]
fn impossible_progress_is_refused_and_lets_go_of_nothing() {
    let map = RoadMap::load("../../maps/factory.geojson").unwrap();
    let homes = map.parking_places();
    let missions = fleet::dispatch::random_missions(&map, 1, 1, 3).unwrap();
    let mut d = Dispatcher::new(
        &map,
        fleet::Safety::stack(),
        &["forklift-1".to_string()],
        &homes[..1],
        missions,
    )
    .unwrap();
    d.step(0.0, &[None]);
    let f = &d.forklifts()[0];
    let (grant, granted) = (f.orders.grant, f.granted_m);
    assert!(grant > 0 && granted > 1.0, "{grant} {granted}");
    let report = |along_m: f64, done: bool| {
        Some(Progress {
            grant,
            along_m,
            done,
            tasks_done: 0,
            failed: None,
        })
    };
    let mut t = 0.05;
    let mut step = |d: &mut Dispatcher, p| {
        let log = d.step(t, &[p]);
        t += 0.05;
        log
    };
    // Infinitely far (it would let go of every reservation), beyond the limit, done at the start.
    let log = step(&mut d, report(f64::INFINITY, false));
    assert!(
        log.iter()
            .any(|l| l.contains("progress refused (inf m along")),
        "{log:?}"
    );
    step(&mut d, report(granted + 5.0, false));
    step(&mut d, report(f64::NAN, false));
    step(&mut d, report(0.0, true));
    let f = &d.forklifts()[0];
    assert_eq!(f.refused_progress, 4);
    assert_eq!(
        (f.along_m, f.done),
        (0.0, 0),
        "an impossible report was taken"
    );
    // A true one is taken.
    step(&mut d, report(0.5 * granted, false));
    let f = &d.forklifts()[0];
    assert_eq!(f.along_m, 0.5 * granted);
    assert_eq!(f.refused_progress, 4);
}
