//! Plays a scene: steps its simulation to each frame's time, turns the CV positions into a
//! palette, poses its skeleton, moves the meteors and the anvil, and renders the frame.
//!
//! A scene of several objects plays each with its own palette, in one world ([`Bodies`]);
//! with instancing on ([`Instancing`]), objects that are copies of one model in one kind of
//! lattice, placed, are drawn as instances of one deformable mesh (the first such object's),
//! every other object as its own mesh. The
//! first object is the scene's own (its skeleton, morph targets and highlights are the first
//! object's).
//!
//! Ownership: a [`Player`] owns the simulation, the renderer and every GPU mesh of the scene.
//! Frames must be requested in increasing order (the simulation only runs forward); asking for
//! an earlier frame restarts the simulation from rest, so any frame can be rendered alone and
//! comes out bit-identical.

use std::sync::Arc;
use std::time::{Duration, Instant};

use glam::{DMat4, Vec3};

use crate::deformable::Deformable;
use crate::ffd::DeformSettings;
use crate::ffd::Palette;
use crate::ffd::file::LatticeFile;
use crate::gpu::Context;
use crate::mesh::{Mesh, SurfaceVertex};
use crate::overlay::Overlay;
use crate::render::{
    DeformDraw, DeformableMesh, Frame, FrameOutput, GpuMesh, Readback, Renderer, TargetDesc,
};
use crate::scene::Scene;
use crate::sim::{Bodies, Simulation};
use crate::skeleton::layer::LayeredRig;
use crate::view::{Style, View};
use crate::{Result, mesh};

mod meshes;
mod objects;
mod overlay;

pub use meshes::Instancing;
use meshes::{DrawnAs, upload_objects};
pub use objects::ObjectCv;

/// A moving object of the scene and its GPU mesh.
struct MovingObject {
    kind: ObjectKind,
    rest: Vec<SurfaceVertex>,
    gpu: GpuMesh,
}

#[derive(Debug, Clone, Copy)]
enum ObjectKind {
    Meteor(usize),
    Anvil(usize),
}

/// An object of the scene after the first: its pose.
struct OtherObject {
    palette: Palette,
    /// Its undeformed mesh for pass-through renders (built on first use).
    rest_mesh: Option<GpuMesh>,
}

/// How [`Player::render_rest`] draws the undeformed objects.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum RestDraw {
    /// One static mesh per object, a draw each per pass.
    #[default]
    PerObject,
    /// Every object's mesh merged into one static mesh: one draw per pass.
    Merged,
    /// As the deformed objects are drawn, undeformed: through their deformable meshes (where
    /// instancing is on, objects that share a model as instances of one, one draw per mesh and
    /// pass).
    Instanced,
}

/// Options that override the scene's own.
#[derive(Debug, Clone, Copy, Default)]
pub struct PlayerOverrides {
    /// Image size instead of the scene's.
    pub size: Option<[u32; 2]>,
    /// Blend settings instead of the scene's.
    pub settings: Option<DeformSettings>,
    /// Samples per pixel instead of the scene's.
    pub samples: Option<u32>,
    /// Keep the model file's triangle and vertex order instead of reordering for the vertex
    /// cache (see [`Mesh::optimize_vertex_order`]).
    pub keep_vertex_order: bool,
    /// Whether objects that share a model are drawn as instances of one mesh.
    pub instancing: Instancing,
}

/// Timings of one played frame, with the simulation's share.
#[derive(Debug, Clone, Copy, Default)]
pub struct PlayedFrame {
    /// Time spent stepping the simulation: each object's own step (forces, springs, planes,
    /// meteors, the anvil)...
    pub simulate: Duration,
    /// ...and, in a scene of several objects, keeping them apart (`sim::Bodies`' contacts).
    pub contacts: Duration,
    /// Time spent turning CV positions into the palette.
    pub palette: Duration,
}

/// A scene being played on a GPU.
pub struct Player {
    /// The scene being played.
    pub scene: Scene,
    /// How the mesh is blended.
    pub settings: DeformSettings,
    /// How frames look.
    pub style: Style,
    simulation: Option<Bodies>,
    frame: Option<usize>,
    /// Simulated seconds of the current frame.
    time: f64,
    /// CVs drawn in their own colour (the viewer's grabbed ones), over the lattice's, each
    /// with the point it is pulled to (in the lattice's space), drawn with a line to it.
    highlights: Vec<(usize, [f32; 3], glam::DVec3)>,
    palette: Palette,
    /// The skeleton's skinning matrices at the current frame (empty without a skeleton).
    skinning: Vec<DMat4>,
    /// The morph weights the deformable's shape was made with (empty: the base shape).
    morph_weights: Vec<f64>,
    furniture: Overlay,
    objects: Vec<MovingObject>,
    /// The undeformed mesh for pass-through renders (built on first use).
    rest_mesh: Option<GpuMesh>,
    /// Every object's undeformed mesh merged into one (built on first use).
    merged_rest_mesh: Option<GpuMesh>,
    /// The deformable meshes: the first object's first, then each object's that is not an
    /// instance of an earlier one.
    meshes: Vec<DeformableMesh>,
    /// Each object's mesh and instance in it, in the scene's order.
    drawn_as: Vec<DrawnAs>,
    others: Vec<OtherObject>,
    renderer: Renderer,
    view: View,
}

impl Player {
    /// Prepares `scene` for playing on `ctx`: reorders its mesh for the vertex cache (unless
    /// told not to), uploads it and its moving objects, and builds the renderer.
    pub fn new(ctx: &Arc<Context>, mut scene: Scene, overrides: PlayerOverrides) -> Result<Self> {
        if !overrides.keep_vertex_order
            && let Some(remap) = scene.mesh.optimize_vertex_order()
        {
            if let Some(skin) = scene.skeleton.as_mut().and_then(|s| s.skin.as_mut()) {
                skin.vertices = mesh::permute(&skin.vertices, &remap);
            }
            if let Some(morph) = scene.morph.as_mut() {
                morph.targets.permute(&remap);
            }
        }
        if !overrides.keep_vertex_order {
            for other in &mut scene.others {
                other.mesh.optimize_vertex_order();
            }
        }
        let [width, height] = overrides.size.unwrap_or(scene.size);
        // Both were checked where they entered: the scene file, the command line.
        let settings = overrides.settings.unwrap_or(scene.settings);
        let renderer = Renderer::new(
            ctx,
            TargetDesc {
                width,
                height,
                samples: overrides.samples.unwrap_or(scene.samples),
            },
        )?;
        let mut renderer = renderer;
        if let Some(texture) = &scene.mesh.texture {
            renderer.set_base_texture(texture.width, texture.height, &texture.rgba)?;
        }
        // Skin weights follow the mesh's final vertex order.
        let rig: Option<LayeredRig> = match &scene.skeleton {
            Some(spec) => Some(spec.rig_for(&scene.mesh)?),
            None => None,
        };
        let (meshes, drawn_as) = upload_objects(
            ctx,
            &scene,
            rig.as_ref(),
            overrides.instancing.instanced(ctx),
        )?;
        if scene.object_count() > 1 {
            log::info!(
                "{} objects drawn as {} deformable meshes ({} one draw per mesh and pass)",
                scene.object_count(),
                meshes.len(),
                if meshes.len() < scene.object_count() {
                    "objects that share a model instanced,"
                } else {
                    "no instances,"
                }
            );
        }
        let others = scene
            .others
            .iter()
            .map(|o| OtherObject {
                palette: o.palette.clone(),
                rest_mesh: None,
            })
            .collect();
        let simulation = scene.new_world()?;
        let mut objects = Vec::new();
        if let Some((_, world)) = &scene.simulation {
            for (i, meteor) in world.meteors.iter().enumerate() {
                let rock = mesh::generate::ellipsoid(
                    &mesh::Bounds {
                        min: Vec3::splat(-meteor.radius as f32),
                        max: Vec3::splat(meteor.radius as f32),
                    },
                    260,
                    [0.46, 0.36, 0.3],
                );
                objects.push(MovingObject {
                    kind: ObjectKind::Meteor(i),
                    rest: rock.surface(),
                    gpu: GpuMesh::upload(ctx, &rock)?,
                });
            }
            for (i, anvil) in world.anvils.iter().enumerate() {
                let shape = mesh::generate::anvil(Vec3::ZERO, anvil.half_extent.as_vec3());
                objects.push(MovingObject {
                    kind: ObjectKind::Anvil(i),
                    rest: shape.surface(),
                    gpu: GpuMesh::upload(ctx, &shape)?,
                });
            }
        }
        let aspect = width as f32 / height as f32;
        let view = View {
            camera: scene.camera(aspect),
            light: scene.light,
        };
        let mut player = Self {
            settings,
            style: scene.style,
            furniture: scene.furniture(),
            palette: scene.palette.clone(),
            // Set, with the morphed shape, by `pose` below.
            skinning: Vec::new(),
            simulation,
            frame: None,
            time: 0.0,
            highlights: Vec::new(),
            objects,
            rest_mesh: None,
            merged_rest_mesh: None,
            meshes,
            drawn_as,
            others,
            renderer,
            view,
            scene,
            morph_weights: Vec::new(),
        };
        player.pose(0.0)?;
        Ok(player)
    }

    /// Poses the model at `t` seconds: the skeleton's skinning matrices and, when the model
    /// has morph targets, its morphed shape (set only when the weights changed).
    fn pose(&mut self, t: f64) -> Result<()> {
        let Some(spec) = &self.scene.skeleton else {
            return self.morph_to(t);
        };
        self.skinning = spec.skeleton.skinning_matrices(t);
        self.morph_to(t)
    }

    fn morph_to(&mut self, t: f64) -> Result<()> {
        let Some(morph) = &self.scene.morph else {
            return Ok(());
        };
        let t = self
            .scene
            .skeleton
            .as_ref()
            .map_or(t, |s| s.skeleton.animation_time(t));
        let weights = morph.targets.weights(morph.clip, t);
        if weights == self.morph_weights {
            return Ok(());
        }
        let mesh = &self.scene.mesh;
        let points: Vec<glam::DVec3> = mesh.positions.iter().map(|p| p.as_dvec3()).collect();
        let normals: Vec<glam::DVec3> = mesh.normals.iter().map(|n| n.as_dvec3()).collect();
        let (p, n) = morph.targets.apply(&weights, &points, &normals);
        self.meshes[0].set_shape(&SurfaceVertex::from_f64(&p, &n))?;
        self.morph_weights = weights;
        Ok(())
    }

    /// Seconds at frame `k`.
    #[must_use]
    pub fn frame_time(&self, k: usize) -> f64 {
        k as f64 / self.scene.fps
    }

    /// Runs the simulation to frame `k` and updates the palette.
    pub fn advance(&mut self, k: usize) -> Result<PlayedFrame> {
        let mut played = PlayedFrame::default();
        if self.frame.is_some_and(|f| f > k) {
            self.simulation = self.scene.new_world()?;
            self.frame = None;
        }
        self.scene.check_frame("frame", k)?;
        let first = self.frame.map_or(1, |f| f + 1);
        let fps = self.scene.fps;
        if let Some(sim) = self.simulation.as_mut() {
            let started = Instant::now();
            // Frame by frame, so that sub-steps (sized per frame interval) are the same however
            // the frames are requested.
            let contacts_before = sim.stats.contact_time;
            for j in first..=k {
                sim.advance_to(j as f64 / fps)?;
            }
            played.contacts = sim.stats.contact_time - contacts_before;
            played.simulate = started.elapsed().saturating_sub(played.contacts);
            played.palette = self.update_palettes()?;
        }
        self.pose(k as f64 / fps)?;
        self.frame = Some(k);
        self.time = k as f64 / fps;
        Ok(played)
    }

    /// Runs the simulation on to `t` seconds in one span (the viewer's frames, whose times
    /// follow the clock) and updates the palette and skeleton. A `t` before the current time
    /// leaves the simulation where it is. Frame-numbered calls to [`Player::advance`] and
    /// this one must not be mixed; [`Player::reset`] starts either afresh.
    pub fn advance_live(&mut self, t: f64) -> Result<PlayedFrame> {
        let mut played = PlayedFrame::default();
        if let Some(sim) = self.simulation.as_mut() {
            let started = Instant::now();
            let contacts_before = sim.stats.contact_time;
            sim.advance_to(t)?;
            played.contacts = sim.stats.contact_time - contacts_before;
            played.simulate = started.elapsed().saturating_sub(played.contacts);
            played.palette = self.update_palettes()?;
        }
        self.time = self.time.max(t);
        self.pose(self.time)?;
        Ok(played)
    }

    /// Every object's palette from where the simulation has its CVs; returns the time taken.
    fn update_palettes(&mut self) -> Result<Duration> {
        let started = Instant::now();
        if let Some(world) = &self.simulation {
            self.palette = world.first().palette()?;
            for (other, body) in self.others.iter_mut().zip(&world.bodies[1..]) {
                other.palette = body.palette()?;
            }
        }
        Ok(started.elapsed())
    }

    /// Back to the scene's start: a new simulation at rest, time 0.
    pub fn reset(&mut self) -> Result<()> {
        self.simulation = self.scene.new_world()?;
        self.frame = None;
        self.time = 0.0;
        self.palette = self.scene.palette.clone();
        for (other, object) in self.others.iter_mut().zip(&self.scene.others) {
            other.palette = object.palette.clone();
        }
        self.pose(0.0)
    }

    /// Simulated seconds of the current frame.
    #[must_use]
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Draws at `width` x `height` from the next frame on.
    pub fn resize(&mut self, width: u32, height: u32) -> Result<()> {
        self.renderer.resize(width, height)
    }

    /// Draws in a window's byte order (blue first) or not; see [`Renderer::set_blue_first`].
    pub fn set_blue_first(&mut self, blue_first: bool) -> Result<()> {
        self.renderer.set_blue_first(blue_first)
    }

    /// The size frames are drawn at.
    #[must_use]
    pub fn size(&self) -> [u32; 2] {
        let target = self.renderer.target();
        [target.width, target.height]
    }

    /// Sees the scene from `camera` from the next frame on.
    pub fn set_camera(&mut self, camera: crate::view::Camera) {
        self.view.camera = camera;
    }

    /// Every object's simulation in one world, if the scene simulates.
    #[must_use]
    pub fn world(&self) -> Option<&Bodies> {
        self.simulation.as_ref()
    }

    /// Draws these CVs (numbered across every object, see [`Player::cv_object`]) in their own
    /// colours from the next frame on, each with a line to the point it is pulled to (its
    /// lattice's space), as the demo draws its drag (`g_MouseDragPos`).
    pub fn set_highlights(&mut self, highlights: Vec<(usize, [f32; 3], glam::DVec3)>) {
        self.highlights = highlights;
    }

    /// The CVs where the frame draws them: the palette's positions, carried by the lattice's
    /// bone for a skinned mesh.
    #[must_use]
    pub fn cv_world_positions(&self) -> Vec<Vec3> {
        let carrier = self.lattice_carrier();
        self.palette
            .positions(&self.scene.lattice)
            .iter()
            .map(|p| carrier.transform_point3(*p).as_vec3())
            .collect()
    }

    /// The bone transform that carries the lattice (identity without a skeleton).
    #[must_use]
    pub fn lattice_carrier(&self) -> DMat4 {
        self.scene
            .skeleton
            .as_ref()
            .and_then(|spec| self.skinning.get(spec.lattice_bone))
            .copied()
            .unwrap_or(DMat4::IDENTITY)
    }

    /// The renderer (the window presents its finished image).
    #[cfg(feature = "view")]
    pub(crate) fn renderer(&self) -> &Renderer {
        &self.renderer
    }

    /// The first object's simulation, if the scene has one.
    #[must_use]
    pub fn simulation(&self) -> Option<&Simulation> {
        self.simulation.as_ref().map(Bodies::first)
    }

    /// The palette of the current frame.
    #[must_use]
    pub fn palette(&self) -> &Palette {
        &self.palette
    }

    /// The skeleton's skinning matrices at the current frame (empty without a skeleton).
    #[must_use]
    pub fn skinning(&self) -> &[DMat4] {
        &self.skinning
    }

    /// The current lattice in the lattice-file format `deform` reads.
    #[must_use]
    pub fn lattice_json(&self) -> String {
        LatticeFile::describe(&self.scene.lattice, &self.palette).to_json()
    }

    /// The view (camera and light).
    #[must_use]
    pub fn view(&self) -> &View {
        &self.view
    }

    /// The first object's deformable mesh (for CPU references).
    #[must_use]
    pub fn deformable(&self) -> &DeformableMesh {
        &self.meshes[0]
    }

    /// Object `object`'s mesh to deform on the CPU (its own copy where it is an instance).
    fn source(&self, object: usize) -> &Deformable {
        let DrawnAs { mesh, instance } = self.drawn_as[object];
        let mesh = &self.meshes[mesh];
        match instance {
            0 => &mesh.source,
            i => &mesh.instances[i - 1].source,
        }
    }

    /// How many deformable meshes draw the scene's objects (those that share a model are
    /// instances of one).
    #[must_use]
    pub fn mesh_count(&self) -> usize {
        self.meshes.len()
    }

    /// Renders the current frame (call [`Player::advance`] first).
    pub fn render(&mut self, readback: Readback) -> Result<FrameOutput> {
        self.render_with(self.settings, &self.style.clone(), readback)
    }

    /// Renders the current frame with the models undeformed: the pass-through baseline of
    /// profiles; `how` draws them as static meshes (one per object, or merged) or as the
    /// deformed objects are drawn (instanced).
    pub fn render_rest(&mut self, readback: Readback, how: RestDraw) -> Result<FrameOutput> {
        let ctx = self.renderer.context().clone();
        match how {
            RestDraw::Instanced => {
                let style = self.style;
                return self.draw_objects(self.settings, &style, readback, true);
            }
            RestDraw::PerObject => {
                if self.rest_mesh.is_none() {
                    self.rest_mesh = Some(GpuMesh::upload(&ctx, &self.scene.mesh)?);
                }
                for (other, object) in self.others.iter_mut().zip(&self.scene.others) {
                    if other.rest_mesh.is_none() {
                        other.rest_mesh = Some(GpuMesh::upload(&ctx, &object.mesh)?);
                    }
                }
            }
            RestDraw::Merged if self.merged_rest_mesh.is_none() => {
                let meshes: Vec<&Mesh> = self.scene.meshes().collect();
                let merged = Mesh::merged(&format!("{} merged", self.scene.name), &meshes)?;
                self.merged_rest_mesh = Some(GpuMesh::upload(&ctx, &merged)?);
            }
            RestDraw::Merged => {}
        }
        // The same furniture and lattice as a deformed frame, so the two differ only by the
        // deformation.
        let overlay = self.frame_overlay();
        let mut statics: Vec<&GpuMesh> = match how {
            RestDraw::PerObject => self
                .rest_mesh
                .iter()
                .chain(self.others.iter().filter_map(|o| o.rest_mesh.as_ref()))
                .collect(),
            RestDraw::Merged => self.merged_rest_mesh.iter().collect(),
            RestDraw::Instanced => Vec::new(),
        };
        statics.extend(self.objects.iter().map(|o| &o.gpu));
        let style = self.style;
        self.renderer.render_frame(
            Frame {
                deforms: Vec::new(),
                statics: &statics,
                overlay: Some(&overlay),
                readback,
            },
            &self.view,
            &style,
        )
    }

    /// Turns on vertex-shader counts (and timestamps where meaningful) for every frame.
    pub fn enable_profiling(&mut self) -> Result<crate::render::Profiling> {
        self.renderer.enable_profiling()
    }

    /// Renders the current frame with other blend settings or style (comparisons).
    pub fn render_with(
        &mut self,
        settings: DeformSettings,
        style: &Style,
        readback: Readback,
    ) -> Result<FrameOutput> {
        self.draw_objects(settings, style, readback, false)
    }

    /// Renders the current frame's objects as deformable meshes, deformed as `settings` say or
    /// `undeformed` (each instance placed, the pass-through baseline).
    fn draw_objects(
        &mut self,
        settings: DeformSettings,
        style: &Style,
        readback: Readback,
        undeformed: bool,
    ) -> Result<FrameOutput> {
        let t = self.time;
        let overlay = self.frame_overlay();
        let mut visible = Vec::new();
        if let (Some((_, world)), Some(sim)) = (
            &self.scene.simulation,
            self.simulation.as_ref().map(Bodies::first),
        ) {
            for (index, object) in self.objects.iter_mut().enumerate() {
                let placement = match object.kind {
                    ObjectKind::Meteor(i) => {
                        let state = sim.meteors()[i];
                        state.active.then_some(state.position)
                    }
                    ObjectKind::Anvil(i) => Some(world.anvils[i].motion(t).0),
                };
                if let Some(center) = placement {
                    let offset = center.as_vec3();
                    let moved: Vec<SurfaceVertex> = object
                        .rest
                        .iter()
                        .map(|v| SurfaceVertex {
                            position: (Vec3::from(v.position) + offset).to_array(),
                            normal: v.normal,
                        })
                        .collect();
                    object.gpu.write_surface(&moved)?;
                    visible.push(index);
                }
            }
        }
        let statics: Vec<&GpuMesh> = visible.iter().map(|&i| &self.objects[i].gpu).collect();
        let palettes: Vec<&Palette> = std::iter::once(&self.palette)
            .chain(self.others.iter().map(|o| &o.palette))
            .collect();
        let mut by_mesh: Vec<Vec<&Palette>> = vec![Vec::new(); self.meshes.len()];
        for (drawn, palette) in self.drawn_as.iter().zip(&palettes) {
            by_mesh[drawn.mesh].push(palette);
        }
        let skinning = &self.skinning;
        let deforms = self
            .meshes
            .iter_mut()
            .zip(by_mesh)
            .zip(0..)
            .map(|((mesh, palettes), index)| DeformDraw {
                mesh,
                palettes,
                // Only the first object has a skeleton.
                skinning: if index == 0 { skinning } else { &[] },
                settings,
                undeformed,
            })
            .collect();
        let mut output = self.renderer.render_frame(
            Frame {
                deforms,
                statics: &statics,
                overlay: Some(&overlay),
                readback,
            },
            &self.view,
            style,
        )?;
        if let Some(captured) = output.captured.take() {
            output.captured = Some(meshes::in_object_order(
                &self.meshes,
                &self.drawn_as,
                &captured,
            )?);
        }
        Ok(output)
    }

    /// The scene's mesh.
    #[must_use]
    pub fn mesh(&self) -> &Mesh {
        &self.scene.mesh
    }

    /// Replaces the model's vertex colours (heatmap renders); `None` restores the materials.
    /// The colours are every object's, one after another in the scene's order (as
    /// [`Player::cpu_surface`] lists the vertices).
    pub fn set_colors(&mut self, colors: Option<&[[u8; 4]]>) -> Result<()> {
        let first = self.scene.mesh.vertex_count();
        let part = |at: usize, count: usize| -> Result<Option<&[[u8; 4]]>> {
            colors
                .map(|c| {
                    c.get(at..at + count).ok_or_else(|| {
                        crate::Error::Invalid(format!(
                            "{} vertex colours for a scene of more vertices",
                            c.len()
                        ))
                    })
                })
                .transpose()
        };
        let stream = crate::render::color_stream(&self.scene.mesh, part(0, first)?);
        self.meshes[0].set_colors(0, &stream)?;
        let mut at = first;
        for (drawn, object) in self.drawn_as[1..].iter().zip(&self.scene.others) {
            let count = object.mesh.vertex_count();
            let stream = crate::render::color_stream(&object.mesh, part(at, count)?);
            self.meshes[drawn.mesh].set_colors(drawn.instance, &stream)?;
            at += count;
        }
        Ok(())
    }
}
