//! The `[simulation]`, `[world]`, `[[plane]]`, `[[event]]` and `[[muscle]]` sections of a scene
//! file, each resolved by its own function into the simulation's config and world; every
//! error names the scene-file field (`event[3].radius`, `muscle[1].pairs`).

use glam::DVec3;

use super::file::{self, Event, SceneFile};
use super::spec::SkeletonSpec;
use crate::ffd::Lattice;
use crate::mesh::Mesh;
use crate::sim::{
    self, Anvil, Drag, Impulse, Meteor, Muscle, MuscleDrive, Pin, Plane, Proxies, Shell, SimConfig,
    World,
};
use crate::skeleton::Skeleton;
use crate::{Error, Result};

/// The simulation of a scene file whose `[simulation]` is enabled, around `lattice` (`mesh`
/// gives the proxy points, `skeleton` the bones muscles follow, `duration` the scene's length).
pub(super) fn simulation_of(
    file: &SceneFile,
    lattice: &Lattice,
    mesh: &Mesh,
    skeleton: Option<&SkeletonSpec>,
    duration: f64,
) -> Result<(SimConfig, World)> {
    let config = config_of(&file.simulation)?;
    let mut world = World {
        planes: planes_of(file)?,
        object_restitution: file.world.object_restitution,
        ..World::default()
    };
    add_events(&mut world, file, lattice, config.gravity)?;
    world.muscles = muscles_of(file, lattice, skeleton, duration)?;
    if file.simulation.proxies > 0 {
        world.proxies = Some(proxies(lattice, mesh, file.simulation.proxies));
    }
    // What only a running lattice knows (its stiffness against its mass), checked now, so
    // the error names this file rather than surfacing when the scene is played.
    sim::Simulation::new(lattice, config.clone(), world.clone())?;
    Ok((config, world))
}

/// `[simulation]`: integrator, springs, masses, forces and steps.
fn config_of(s: &file::SimulationSection) -> Result<SimConfig> {
    let config = SimConfig {
        integrator: s.integrator,
        topology: s.springs,
        ks: s.ks,
        kd: s.kd,
        mass: s.mass,
        gravity: DVec3::from(s.gravity),
        damping: s.damping,
        friction: s.friction,
        collision: s.collision,
        shape_matching: s.shape_matching,
        plasticity: s.plasticity,
        max_step: s.max_step,
        substeps: s.substeps,
        sleep: s.sleep.unwrap_or_default(),
    };
    config.validate()?;
    Ok(config)
}

/// `[world]`'s floor or box and the `[[plane]]`s.
fn planes_of(file: &SceneFile) -> Result<Vec<Plane>> {
    let w = &file.world;
    let mut planes: Vec<Plane> = match (w.size, w.floor) {
        (Some(size), _) => sim::collide::world_planes(size, w.restitution, w.friction),
        (None, Some(y)) => vec![Plane {
            normal: DVec3::Y,
            offset: -y,
            restitution: w.restitution,
            friction: w.friction,
        }],
        (None, None) => Vec::new(),
    };
    for (i, p) in file.planes.iter().enumerate() {
        let normal = DVec3::from(p.normal);
        if !normal.is_finite() || normal.length() < 1e-9 || !p.offset.is_finite() {
            return Err(Error::field(
                "scene",
                format!("plane[{i}]"),
                "normal must be non-zero and finite",
            ));
        }
        let length = normal.length();
        planes.push(Plane {
            normal: normal / length,
            offset: p.offset / length,
            restitution: p.restitution,
            friction: p.friction,
        });
    }
    Ok(planes)
}

/// The `[[event]]`s: drags, impulses, pins, meteors, storms and anvils.
fn add_events(
    world: &mut World,
    file: &SceneFile,
    lattice: &Lattice,
    gravity: DVec3,
) -> Result<()> {
    let dims = lattice.dims;
    for (i, event) in file.events.iter().enumerate() {
        let field = |name: &str| format!("event[{i}].{name}");
        match event {
            Event::Drag(d) => {
                let keys = d
                    .keys
                    .iter()
                    .map(|k| (k[0], DVec3::new(k[1], k[2], k[3])))
                    .collect::<Vec<_>>();
                if keys.windows(2).any(|w| w[1].0 < w[0].0) {
                    return Err(Error::field("scene", field("keys"), "times must increase"));
                }
                world
                    .drags
                    .push(Drag::new(d.cvs.resolve(&field("cvs"), dims)?, d.ks, keys));
            }
            Event::Impulse(e) => world.impulses.push(Impulse {
                time: e.time,
                cvs: e.cvs.resolve(&field("cvs"), dims)?,
                velocity: DVec3::from(e.velocity),
            }),
            Event::Pin(p) => world.pins.push(Pin {
                cvs: p.cvs.resolve(&field("cvs"), dims)?,
                from: p.from,
                until: p.until,
            }),
            Event::Meteor(m) => {
                if !(m.radius.is_finite() && m.radius > 0.0) {
                    return Err(Error::field("scene", field("radius"), "must be positive"));
                }
                let meteor = Meteor {
                    spawn_time: m.time,
                    start: DVec3::from(m.position),
                    velocity: DVec3::from(m.velocity),
                    radius: m.radius,
                    mass: m.mass.unwrap_or_else(|| rock_mass(m.radius, 1.0)),
                    restitution: m.restitution,
                };
                if !(meteor.mass.is_finite() && meteor.mass > 0.0) {
                    return Err(Error::field("scene", field("mass"), "must be positive"));
                }
                if !(meteor.start.is_finite() && meteor.velocity.is_finite()) {
                    return Err(Error::field(
                        "scene",
                        field("position"),
                        "position and velocity must be finite",
                    ));
                }
                world.meteors.push(meteor);
            }
            Event::Storm(storm) => {
                if storm.radius[0] <= 0.0
                    || storm.radius[1] < storm.radius[0]
                    || storm.end < storm.start
                {
                    return Err(Error::field(
                        "scene",
                        field("radius"),
                        "needs 0 < min <= max and start <= end",
                    ));
                }
                let meteors = storm_meteors(storm);
                if !meteors.iter().all(Meteor::is_valid) {
                    return Err(Error::field(
                        "scene",
                        field("density"),
                        "the storm's meteors need positive, finite sizes, speeds and density",
                    ));
                }
                world.meteors.extend(meteors);
            }
            Event::Anvil(a) => {
                let half = DVec3::from(a.size) * 0.5;
                if half.min_element() <= 0.0 || !half.is_finite() {
                    return Err(Error::field("scene", field("size"), "must be positive"));
                }
                world.anvils.push(Anvil {
                    drop_time: a.time,
                    start: DVec3::from(a.position),
                    half_extent: half,
                    gravity: gravity.length(),
                    stop_bottom: a.stop,
                    restitution: a.restitution,
                });
            }
        }
    }
    Ok(())
}

/// The `[[muscle]]`s: springs whose rest length follows a sine or a bone's bend.
fn muscles_of(
    file: &SceneFile,
    lattice: &Lattice,
    skeleton: Option<&SkeletonSpec>,
    duration: f64,
) -> Result<Vec<Muscle>> {
    let dims = lattice.dims;
    let mut muscles = Vec::with_capacity(file.muscles.len());
    for (i, m) in file.muscles.iter().enumerate() {
        let field = |name: &str| format!("muscle[{i}].{name}");
        let pairs: Vec<(usize, usize)> = match (&m.cvs, m.pairs.is_empty()) {
            (Some(cvs), true) => {
                let axis = m.along.ok_or_else(|| {
                    Error::field("scene", field("along"), "`cvs` needs `along` (x, y or z)")
                })?;
                let chosen = cvs.resolve(&field("cvs"), dims)?;
                neighbour_pairs(lattice, &chosen, axis)
            }
            (None, false) => m.pairs.iter().map(|p| (p[0], p[1])).collect(),
            _ => {
                return Err(Error::field(
                    "scene",
                    field("pairs"),
                    "give either `pairs` or `cvs` with `along`",
                ));
            }
        };
        if pairs.is_empty() {
            return Err(Error::field(
                "scene",
                field("cvs"),
                "selects no neighbouring CVs",
            ));
        }
        if pairs
            .iter()
            .any(|&(a, b)| a >= lattice.cv_count() || b >= lattice.cv_count() || a == b)
        {
            return Err(Error::field(
                "scene",
                field("pairs"),
                "pairs must join two different existing CVs",
            ));
        }
        let drive = match (&m.follow, m.frequency) {
            (Some(bone), None) => {
                let spec = skeleton.ok_or_else(|| {
                    Error::field("scene", field("follow"), "the scene has no [skeleton]")
                })?;
                let index = spec.skeleton.find(bone).ok_or_else(|| {
                    Error::field("scene", field("follow"), format!("no bone `{bone}`"))
                })?;
                MuscleDrive::Keys(bend_keys(&spec.skeleton, index, duration))
            }
            (None, Some(frequency)) => MuscleDrive::Sine {
                frequency,
                phase: m.phase,
            },
            _ => {
                return Err(Error::field(
                    "scene",
                    field("frequency"),
                    "give either `frequency` (a sine) or `follow` (a bone)",
                ));
            }
        };
        if let MuscleDrive::Sine { frequency, phase } = drive
            && !(frequency.is_finite() && frequency >= 0.0 && phase.is_finite())
        {
            return Err(Error::field(
                "scene",
                field("frequency"),
                "frequency and phase must be finite, the frequency not negative",
            ));
        }
        let muscle = Muscle {
            pairs,
            amplitude: m.amplitude,
            drive,
            ks: m.ks,
            kd: m.kd,
        };
        if !muscle.has_valid_strength() {
            return Err(Error::field(
                "scene",
                field("amplitude"),
                "amplitude must be within -1..1 (exclusive), ks and kd finite and not negative",
            ));
        }
        muscles.push(muscle);
    }
    Ok(muscles)
}

/// Pairs of selected CVs that are neighbours along `axis` (i, j or k one apart).
fn neighbour_pairs(lattice: &Lattice, chosen: &[usize], axis: file::Axis) -> Vec<(usize, usize)> {
    let step = match axis {
        file::Axis::X => [1, 0, 0],
        file::Axis::Y => [0, 1, 0],
        file::Axis::Z => [0, 0, 1],
    };
    let mut pairs = Vec::new();
    for &a in chosen {
        let [i, j, k] = lattice.ijk(a);
        let [ni, nj, nk] = [i + step[0], j + step[1], k + step[2]];
        if ni < lattice.dims[0] && nj < lattice.dims[1] && nk < lattice.dims[2] {
            let b = lattice.index(ni, nj, nk);
            if chosen.contains(&b) {
                pairs.push((a, b));
            }
        }
    }
    pairs
}

/// A bone's bend as a muscle activation, (1 − cos θ)/2, sampled every 1/240 s over `duration`.
fn bend_keys(skeleton: &Skeleton, bone: usize, duration: f64) -> Vec<(f64, f64)> {
    let steps = ((duration * 240.0).ceil() as usize).clamp(1, 1_000_000);
    (0..=steps)
        .map(|s| {
            let t = duration * s as f64 / steps as f64;
            (t, 0.5 * (1.0 - skeleton.bend(bone, t).cos()))
        })
        .collect()
}

/// The mass of a rock of `radius` and `density`.
fn rock_mass(radius: f64, density: f64) -> f64 {
    density * 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3)
}

/// Deterministic meteors of a storm (a 64-bit LCG from the seed).
fn storm_meteors(storm: &file::StormEvent) -> Vec<Meteor> {
    let mut state = storm
        .seed
        .wrapping_mul(0x9E37_79B9_7F4A_7C15)
        .wrapping_add(1);
    let mut next = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    (0..storm.count)
        .map(|_| {
            let time = storm.start + (storm.end - storm.start) * next();
            let radius = storm.radius[0] + (storm.radius[1] - storm.radius[0]) * next();
            let aim = DVec3::from(storm.target)
                + DVec3::new(
                    (next() * 2.0 - 1.0) * storm.spread[0],
                    0.0,
                    (next() * 2.0 - 1.0) * storm.spread[1],
                );
            // Up to 40 degrees off vertical, any heading.
            let tilt = next() * 40f64.to_radians();
            let heading = next() * std::f64::consts::TAU;
            let direction = DVec3::new(
                tilt.sin() * heading.cos(),
                tilt.cos(),
                tilt.sin() * heading.sin(),
            );
            let start = aim + direction * storm.height;
            Meteor {
                spawn_time: time,
                start,
                velocity: -direction * storm.speed,
                radius,
                mass: rock_mass(radius, storm.density),
                restitution: storm.restitution,
            }
        })
        .collect()
}

/// The shell of an object in a scene of several: `count` spheres centred on the mesh's
/// vertices, chosen farthest-first from the first vertex (deterministic, and spread evenly
/// over the surface however its vertices are spread), each as large as the farthest any vertex
/// is from its nearest centre, so the spheres cover every vertex; with their FFD weights.
/// Contacts between shells take the world's `restitution` and `friction`.
pub(super) fn shell(
    lattice: &Lattice,
    mesh: &Mesh,
    count: usize,
    restitution: f64,
    friction: f64,
) -> Option<Shell> {
    let points: Vec<DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
    if count == 0 || points.is_empty() {
        return None;
    }
    let mut nearest = vec![f64::INFINITY; points.len()];
    let mut chosen = vec![0usize];
    loop {
        let last = points[chosen[chosen.len() - 1]];
        for (d, p) in nearest.iter_mut().zip(&points) {
            *d = d.min(p.distance_squared(last));
        }
        let (far, distance) =
            nearest.iter().enumerate().fold(
                (0, 0.0),
                |best, (i, &d)| if d > best.1 { (i, d) } else { best },
            );
        if chosen.len() == count || distance == 0.0 {
            let rest: Vec<DVec3> = chosen.iter().map(|&i| points[i]).collect();
            let mut weights = vec![0.0; rest.len() * lattice.cv_count()];
            for (p, w) in rest
                .iter()
                .zip(weights.chunks_exact_mut(lattice.cv_count()))
            {
                lattice.weights(*p, w);
            }
            // A mesh of one point gets spheres of a hundredth of its lattice.
            let radius = if distance > 0.0 {
                distance.sqrt()
            } else {
                0.01 * lattice.diagonal()
            };
            return Some(Shell {
                rest,
                weights,
                radius,
                restitution,
                friction,
            });
        }
        chosen.push(far);
    }
}

/// `count` mesh vertices spread evenly through the vertex list, with their FFD weights.
fn proxies(lattice: &Lattice, mesh: &Mesh, count: usize) -> Proxies {
    let n = mesh.vertex_count();
    let step = (n / count.max(1)).max(1);
    let rest: Vec<DVec3> = (0..n)
        .step_by(step)
        .take(count)
        .map(|i| mesh.positions[i].as_dvec3())
        .collect();
    let mut weights = vec![0.0; rest.len() * lattice.cv_count()];
    for (p, w) in rest
        .iter()
        .zip(weights.chunks_exact_mut(lattice.cv_count()))
    {
        lattice.weights(*p, w);
    }
    Proxies { rest, weights }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn storms_are_deterministic() {
        let storm = file::StormEvent {
            count: 5,
            seed: 3,
            start: 0.0,
            end: 2.0,
            radius: [0.5, 1.0],
            target: [0.0, 0.0, 0.0],
            spread: [2.0, 2.0],
            height: 10.0,
            speed: 5.0,
            density: 1.0,
            restitution: 0.3,
        };
        let a = storm_meteors(&storm);
        assert_eq!(a, storm_meteors(&storm));
        assert!(
            a.iter()
                .all(|m| (0.0..=2.0).contains(&m.spawn_time) && m.start.y > 7.0)
        );
    }
}
