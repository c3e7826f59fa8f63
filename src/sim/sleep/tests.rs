//! `sim::sleep`'s tests: stacks of cubes that fall asleep, lie still and are woken.

use glam::DVec3;

use super::{SleepState, wake_disturbed};
use crate::sim::bodies::tests::{config, cube, highest, lowest, stack};
use crate::sim::{Anvil, Bodies, Drag, Pin, Sleep};

fn positions(bodies: &Bodies) -> Vec<DVec3> {
    bodies
        .bodies
        .iter()
        .flat_map(|b| b.positions().to_vec())
        .collect()
}

fn run_to(bodies: &mut Bodies, from_frame: usize, to_frame: usize) {
    for frame in from_frame..=to_frame {
        bodies.advance_to(frame as f64 / 30.0).unwrap();
    }
}

#[test]
fn a_settled_stack_falls_asleep_and_then_lies_bit_still() {
    let mut bodies = stack();
    run_to(&mut bodies, 1, 150);
    assert!(bodies.asleep(0) && bodies.asleep(1));
    assert_eq!(bodies.stats.sleeps, 2);
    let before = positions(&bodies);
    let contacts = bodies.stats.contacts;
    run_to(&mut bodies, 151, 240);
    assert_eq!(positions(&bodies), before);
    // Two sleeping objects skip their contacts.
    assert_eq!(bodies.stats.contacts, contacts);
    // The top cube still rests on the bottom one.
    let gap = lowest(&bodies.bodies[1]) - highest(&bodies.bodies[0]);
    assert!(gap > 0.0 && gap < 0.6, "gap {gap}");
}

#[test]
fn with_sleep_off_a_stack_never_sleeps() {
    let mut awake = config();
    awake.sleep = Sleep {
        speed: 0.0,
        ..Sleep::default()
    };
    let floor = -20.0;
    let mut bodies = Bodies::new(vec![
        cube(DVec3::new(0.0, floor + 1.0, 0.0), 2.0, &awake),
        cube(DVec3::new(0.3, floor + 4.0, 0.2), 2.0, &awake),
    ])
    .unwrap();
    run_to(&mut bodies, 1, 150);
    assert!(!bodies.asleep(0) && !bodies.asleep(1));
    assert_eq!(bodies.stats.sleeps, 0);
}

#[test]
fn a_falling_anvil_wakes_a_sleeping_stack_and_flattens_it() {
    let mut bodies = stack();
    for body in &mut bodies.bodies {
        body.world.anvils.push(Anvil {
            drop_time: 5.5,
            start: DVec3::new(0.0, -8.0, 0.0),
            half_extent: DVec3::new(3.0, 1.0, 3.0),
            gravity: 16.0,
            stop_bottom: -18.5,
            restitution: 0.0,
        });
    }
    run_to(&mut bodies, 1, 160);
    assert!(bodies.asleep(0) && bodies.asleep(1));
    let top = highest(&bodies.bodies[1]);
    run_to(&mut bodies, 161, 210);
    assert!(
        bodies.stats.wakes >= 2,
        "woken {} times",
        bodies.stats.wakes
    );
    // Its bottom stops 1.5 above the floor: the top cube is pressed well below where it lay.
    let pressed = highest(&bodies.bodies[1]);
    assert!(pressed < top - 1.0, "top {top} -> {pressed}");
}

#[test]
fn what_rests_on_a_sleeping_object_wakes_when_it_is_dragged_away() {
    let mut bodies = stack();
    // From 5.5 s the bottom cube is pulled 3 units along x (the cubes are 2 across).
    let every_cv: Vec<usize> = (0..64).collect();
    bodies.bodies[0].world.drags.push(Drag::new(
        every_cv,
        40.0,
        vec![(5.5, DVec3::ZERO), (17.5, DVec3::new(3.0, 0.0, 0.0))],
    ));
    let center_x =
        |b: &Bodies, i: usize| b.bodies[i].positions().iter().map(|p| p.x).sum::<f64>() / 64.0;
    run_to(&mut bodies, 1, 160);
    assert!(bodies.asleep(0) && bodies.asleep(1));
    let (bottom, top) = (center_x(&bodies, 0), center_x(&bodies, 1));
    run_to(&mut bodies, 161, 600);
    // Woken, the top cube rides on the bottom one (friction carries it), still on it,
    // rather than hanging asleep where it was.
    let moved = [center_x(&bodies, 0) - bottom, center_x(&bodies, 1) - top];
    assert!(moved[0] > 2.5 && moved[1] > 2.0, "moved {moved:?}");
    let gap = lowest(&bodies.bodies[1]) - highest(&bodies.bodies[0]);
    assert!(gap > 0.0 && gap < 0.6, "gap {gap}");
}

#[test]
fn a_sleeper_wakes_when_what_it_touched_moves_away_and_not_before() {
    let mut bodies = vec![
        cube(DVec3::new(0.0, -19.0, 0.0), 2.0, &config()),
        cube(DVec3::new(0.0, -16.9, 0.0), 2.0, &config()),
    ];
    let mut sleep: Vec<SleepState> = bodies.iter().map(SleepState::new).collect();
    let under = (0, bodies[0].state.x.clone());
    sleep[1].fall_asleep(&mut bodies[1], vec![under]);
    // The sleep radius is 2% of the diagonal (3.46) a second for a second: 0.069.
    for x in &mut bodies[0].state.x {
        x.x += 0.05;
    }
    assert_eq!(wake_disturbed(&bodies, &mut sleep, 1.0, 0.005), 0);
    assert!(sleep[1].asleep());
    bodies[0].state.x[7].x += 0.05;
    assert_eq!(wake_disturbed(&bodies, &mut sleep, 1.0, 0.005), 1);
    assert!(!sleep[1].asleep());
}

#[test]
fn an_object_held_in_the_air_by_a_pin_sleeps_there_and_falls_when_it_lets_go() {
    let mut bodies = stack();
    // The top cube starts a unit above the bottom one; held there until 2.5 s.
    bodies.bodies[1].world.pins.push(Pin {
        cvs: (0..64).collect(),
        from: 0.0,
        until: Some(2.5),
    });
    run_to(&mut bodies, 1, 70);
    assert!(bodies.asleep(1), "held still, it sleeps");
    let held = lowest(&bodies.bodies[1]);
    run_to(&mut bodies, 71, 150);
    let gap = lowest(&bodies.bodies[1]) - highest(&bodies.bodies[0]);
    assert!(
        lowest(&bodies.bodies[1]) < held - 0.5,
        "it stayed at {held}"
    );
    assert!(gap > 0.0 && gap < 0.6, "gap {gap}");
}
