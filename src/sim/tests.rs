//! Tests of the simulation: stability, determinism, energy, contacts, events.

use super::*;

fn free_config(integrator: Integrator) -> SimConfig {
    SimConfig {
        integrator,
        gravity: DVec3::ZERO,
        damping: 0.0,
        friction: Friction::None,
        ..SimConfig::default()
    }
}

fn kicked(config: SimConfig) -> Simulation {
    let lattice = Lattice::lander();
    let world = World {
        impulses: vec![Impulse {
            time: 0.0,
            cvs: vec![0, 5, 21, 63],
            velocity: DVec3::new(3.0, -2.0, 1.0),
        }],
        ..World::default()
    };
    Simulation::new(&lattice, config, world).unwrap()
}

#[test]
fn momentum_is_conserved_without_external_forces() {
    for integrator in [
        Integrator::SymplecticEuler,
        Integrator::Verlet,
        Integrator::Rk4,
    ] {
        let mut sim = kicked(SimConfig {
            kd: 0.0,
            ..free_config(integrator)
        });
        sim.advance_to(1e-9).unwrap();
        let before = sim.momentum();
        sim.advance_to(2.0).unwrap();
        let after = sim.momentum();
        assert!(
            (before - after).length() < 1e-9 * before.length().max(1.0),
            "{integrator:?}: {before} -> {after}"
        );
    }
}

#[test]
fn energy_decays_with_damping() {
    let mut sim = kicked(SimConfig {
        shape_matching: 0.0,
        ..free_config(Integrator::SymplecticEuler)
    });
    sim.advance_to(1e-9).unwrap();
    let start = sim.energy();
    let mut previous = start;
    for frame in 1..=20 {
        sim.advance_to(frame as f64 * 0.25).unwrap();
        let energy = sim.energy();
        assert!(
            energy <= previous * 1.05 + 1e-9,
            "energy rose at frame {frame}: {previous} -> {energy}"
        );
        previous = energy;
    }
    assert!(previous < 0.2 * start, "energy {start} -> {previous}");
}

#[test]
fn stable_below_the_bound_and_divergence_detected_above_it() {
    for integrator in [
        Integrator::SymplecticEuler,
        Integrator::Verlet,
        Integrator::Rk4,
        Integrator::ExplicitEuler,
        Integrator::Midpoint,
    ] {
        let probe = kicked(SimConfig {
            integrator,
            ..SimConfig::default()
        });
        let bound = probe.stable_step();
        assert!(bound > 0.0, "{integrator:?}");
        let run = |factor: f64| {
            let mut sim = kicked(SimConfig {
                integrator,
                gravity: DVec3::ZERO,
                substeps: Some(1),
                ..SimConfig::default()
            });
            let h = bound * factor;
            (1..=3000).try_for_each(|i| sim.advance_to(i as f64 * h))
        };
        assert!(
            run(0.9).is_ok(),
            "{integrator:?} diverged at 0.9x its bound {bound}"
        );
        let error = run(1.6).expect_err("beyond the bound the run must diverge");
        assert!(matches!(error, Error::Diverged(_)), "{error}");
    }
}

#[test]
fn absurd_stiffness_and_time_spans_are_refused_not_run() {
    let lattice = Lattice::lander();
    let stiff = SimConfig {
        ks: 1e15,
        ..SimConfig::default()
    };
    let Err(error) = Simulation::new(&lattice, stiff, World::default()) else {
        panic!("a lattice needing billions of sub-steps is refused");
    };
    assert!(
        error.to_string().contains("`ks`: the lattice is too stiff"),
        "{error}"
    );
    let tiny_step = SimConfig {
        max_step: 1e-12,
        ..SimConfig::default()
    };
    let error = tiny_step
        .validate()
        .expect_err("a 1e-12 s max_step is refused");
    assert!(error.to_string().contains("`max_step`"), "{error}");
    let many = SimConfig {
        substeps: Some(usize::MAX),
        ..SimConfig::default()
    };
    assert!(many.validate().is_err());
    let mut sim = kicked(SimConfig::default());
    assert!(sim.advance_to(1e12).is_err());
    assert!(sim.advance_to(f64::NAN).is_err());
    assert!(sim.advance_to(f64::INFINITY).is_err());
}

#[test]
fn no_cv_below_the_floor_after_contacts() {
    let lattice = Lattice::lander();
    for collision in [CollisionMode::Project, CollisionMode::Lander] {
        let config = SimConfig {
            collision,
            integrator: Integrator::SymplecticEuler,
            ..SimConfig::default()
        };
        let world = World {
            planes: collide::world_planes(15.0, 0.6, 0.3),
            ..World::default()
        };
        let mut sim = Simulation::new(&lattice, config, world).unwrap();
        let mut lowest = f64::INFINITY;
        for frame in 1..=120 {
            sim.advance_to(frame as f64 / 30.0).unwrap();
            for x in sim.positions() {
                lowest = lowest.min(x.y);
                assert!(
                    x.y >= -7.5 - 1e-9,
                    "{collision:?}: CV below the floor at {x}"
                );
            }
        }
        assert!(
            lowest < -7.4,
            "{collision:?}: the lattice reached the floor ({lowest})"
        );
        assert!(sim.stats.contacts > 0);
    }
}

#[test]
fn runs_are_bit_identical() {
    let run = || {
        let lattice = Lattice::lander();
        let world = World {
            planes: collide::world_planes(15.0, 0.6, 0.3),
            ..World::default()
        };
        let mut sim = Simulation::new(
            &lattice,
            SimConfig {
                shape_matching: 20.0,
                ..SimConfig::default()
            },
            world,
        )
        .unwrap();
        sim.advance_to(3.0).unwrap();
        sim.state.clone()
    };
    assert_eq!(run(), run());
}

#[test]
fn shape_matching_keeps_a_dropped_lattice_from_collapsing() {
    let lattice = Lattice::lander();
    // Mean signed cell volume relative to rest: a sheared or flattened cell loses it.
    let volume_ratio = |shape_matching: f64| {
        let config = SimConfig {
            topology: Topology::Structural,
            shape_matching,
            ..SimConfig::default()
        };
        let world = World {
            planes: collide::world_planes(15.0, 0.2, 0.5),
            impulses: vec![Impulse {
                time: 0.0,
                cvs: Vec::new(),
                velocity: DVec3::new(4.0, 0.0, 2.0),
            }],
            ..World::default()
        };
        let mut sim = Simulation::new(&lattice, config, world).unwrap();
        sim.advance_to(4.0).unwrap();
        let x = sim.positions();
        let cell_volume = |x: &[DVec3], i: usize, j: usize, k: usize| {
            let p = |di, dj, dk| x[lattice.index(i + di, j + dj, k + dk)];
            (p(1, 0, 0) - p(0, 0, 0)).dot((p(0, 1, 0) - p(0, 0, 0)).cross(p(0, 0, 1) - p(0, 0, 0)))
        };
        let rest = lattice.rest_positions();
        let mut ratio = 0.0;
        for k in 0..3 {
            for j in 0..3 {
                for i in 0..3 {
                    ratio += cell_volume(x, i, j, k) / cell_volume(&rest, i, j, k);
                }
            }
        }
        ratio / 27.0
    };
    let collapsed = volume_ratio(0.0);
    let kept = volume_ratio(60.0);
    assert!(
        kept > 0.8,
        "with shape matching the box keeps {kept:.2} of its volume"
    );
    assert!(
        kept > collapsed + 0.1,
        "shape matching helps: {collapsed:.2} -> {kept:.2}"
    );
}

#[test]
fn plasticity_keeps_a_dent() {
    let lattice = Lattice::lander();
    let dent = |plasticity: Option<Plasticity>| {
        let top: Vec<usize> = (0..64).filter(|&i| lattice.ijk(i)[1] == 3).collect();
        let bottom: Vec<usize> = (0..64).filter(|&i| lattice.ijk(i)[1] == 0).collect();
        // Press the top layer down against a pinned bottom, then let go at 1 s.
        let world = World {
            drags: vec![Drag::new(
                top.clone(),
                60.0,
                vec![
                    (0.0, DVec3::ZERO),
                    (0.5, DVec3::new(0.0, -1.5, 0.0)),
                    (1.0, DVec3::new(0.0, -1.5, 0.0)),
                ],
            )],
            pins: vec![Pin {
                cvs: bottom,
                from: 0.0,
                until: None,
            }],
            ..World::default()
        };
        let config = SimConfig {
            gravity: DVec3::ZERO,
            plasticity,
            ..SimConfig::default()
        };
        let mut sim = Simulation::new(&lattice, config, world).unwrap();
        sim.advance_to(4.0).unwrap();
        let mean_top = top.iter().map(|&i| sim.positions()[i].y).sum::<f64>() / top.len() as f64;
        let mean_bottom = (0..64)
            .filter(|&i| lattice.ijk(i)[1] == 0)
            .map(|i| sim.positions()[i].y)
            .sum::<f64>()
            / 16.0;
        mean_top - mean_bottom
    };
    let elastic = dent(None);
    let plastic = dent(Some(Plasticity {
        yield_strain: 0.05,
        creep: 5.0,
    }));
    assert!(
        (elastic - 4.2).abs() < 0.3,
        "an elastic lattice springs back: height {elastic}"
    );
    assert!(
        plastic < elastic - 0.4,
        "a plastic one keeps its dent: {plastic} vs {elastic}"
    );
}

#[test]
fn muscles_move_the_lattice() {
    let lattice = Lattice::lander();
    let world = World {
        muscles: vec![Muscle {
            pairs: vec![(lattice.index(0, 1, 1), lattice.index(3, 1, 1))],
            amplitude: 0.3,
            drive: MuscleDrive::Sine {
                frequency: 1.0,
                phase: 0.0,
            },
            ks: 200.0,
            kd: 1.0,
        }],
        ..World::default()
    };
    let config = SimConfig {
        gravity: DVec3::ZERO,
        ..SimConfig::default()
    };
    let mut sim = Simulation::new(&lattice, config, world).unwrap();
    sim.advance_to(0.25).unwrap();
    let width =
        sim.positions()[lattice.index(3, 1, 1)].x - sim.positions()[lattice.index(0, 1, 1)].x;
    assert!(width > 6.2, "the muscle lengthened: {width}");
}
