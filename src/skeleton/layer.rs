//! An FFD lattice riding a bone of a skeleton: skin and lattice in one palette.
//!
//! The lattice is placed around its bone at rest, so it lives in that bone's space: its CVs'
//! matrices Cᵢ act on rest positions, and the simulation moves them there. The composition is
//! "the lattice deforms in bone space, then the skin applies": with the lattice bone L, a
//! vertex's skin weights sᵦ and FFD weights wᵢ,
//!
//! ```text
//! x' = s_L · S_L · Σᵢ wᵢ Cᵢ x  +  Σ_{b ≠ L} sᵦ · Sᵦ x
//!    = Σᵢ (s_L wᵢ) · (S_L Cᵢ) x  +  Σ_{b ≠ L} sᵦ · Sᵦ x
//! ```
//!
//! so one palette holds the composed CV matrices S_L·Cᵢ (the lattice inherits its bone's and
//! every ancestor's transform) followed by the bones' skinning matrices Sᵦ, and each vertex's
//! weights are its FFD weights *scaled* by its share s_L of the lattice bone, *blended* with the
//! other bones' weights. They sum to one because the FFD weights and the skin weights each do.
//! A vertex the skin gives wholly to other bones ignores the lattice; one on the lattice bone
//! alone is the plain FFD carried by the bone. Pruned modes (K matrices per vertex, as on DX7
//! hardware with one palette) keep every other bone the vertex has and give the lattice the
//! remaining K − b slots: the top K − b FFD weights, re-weighted (renormalised or continuous)
//! to sum to s_L. Pruning the combined weights blindly would let CVs crowd out bones and shift
//! the skin's blend across the joint; scaling the pruned FFD part keeps it exact. The other
//! modes evaluate the lattice part exactly and add the bones.
//!
//! Normals: blended normals use the cofactor of the blended linear parts; Jacobian normals the
//! cofactor of s_L·J_F + Σ sᵦ·Aᵦ, where J_F is the exact Jacobian of the bone-carried FFD (skin
//! weights are taken as constant, as linear-blend skinning does); rest normals stay as stored.
//!
//! The article's second abstraction ([`LatticeTarget::Joints`]): the lattice deforms a chain of
//! joints inside the bone instead of the vertices. Each joint's matrix is the FFD's first-order
//! map about it, Mⱼ x = F(pⱼ) + J(pⱼ)(x − pⱼ); vertices blend the two joints nearest along the
//! bone (their lattice share split linearly), so only the joints are evaluated per frame.

use glam::{DMat3, DMat4, DVec3};
use rayon::prelude::*;

use super::{MAX_INFLUENCES, Skeleton, SkinWeights};
use crate::ffd::deform::{cofactor_times, ffd_at, unit_or};
use crate::ffd::palette::Affine;
use crate::ffd::prune::{PruneMode, select};
use crate::ffd::{Lattice, NormalMode, Palette};
use crate::{Error, Result};

/// What the lattice deforms.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LatticeTarget {
    /// Every vertex (per-vertex FFD).
    Vertices,
    /// A chain of joints inside the lattice bone, which the vertices are skinned to (the
    /// `joints` mode).
    Joints {
        /// How many joints.
        count: usize,
    },
}

/// A skeleton, its skin, and the bone its lattice rides.
#[derive(Debug, Clone, PartialEq)]
pub struct LayeredRig {
    /// The bones.
    pub skeleton: Skeleton,
    /// Each vertex's bone weights.
    pub skin: SkinWeights,
    /// The bone the lattice rides.
    pub lattice_bone: usize,
    /// The inner joints' rest positions along the lattice bone (for [`LatticeTarget::Joints`]).
    pub joints: Vec<DVec3>,
}

/// The most inner joints a lattice may drive (they share the CV block of the palette).
pub const MAX_JOINTS: usize = 32;

impl LayeredRig {
    /// Checks the parts against each other; `joint_count` inner joints are spaced evenly along
    /// the lattice bone.
    pub fn new(
        skeleton: Skeleton,
        skin: SkinWeights,
        lattice_bone: usize,
        joint_count: usize,
    ) -> Result<Self> {
        skin.validate(skeleton.bones.len())?;
        if lattice_bone >= skeleton.bones.len() {
            return Err(Error::field("skeleton", "lattice_bone", "names no bone"));
        }
        if !(2..=MAX_JOINTS).contains(&joint_count) {
            return Err(Error::field(
                "skeleton",
                "joints",
                format!("{joint_count}: use 2 to {MAX_JOINTS} joints"),
            ));
        }
        let bone = &skeleton.bones[lattice_bone];
        let joints = (0..joint_count)
            .map(|j| {
                bone.head
                    .lerp(bone.tail, j as f64 / (joint_count - 1) as f64)
            })
            .collect();
        Ok(Self {
            skeleton,
            skin,
            lattice_bone,
            joints,
        })
    }

    /// The number of bones.
    #[must_use]
    pub fn bone_count(&self) -> usize {
        self.skeleton.bones.len()
    }

    /// The vertex's share of the lattice bone.
    #[must_use]
    pub fn lattice_share(&self, vertex: usize) -> f64 {
        self.skin.vertices[vertex].weight_of(self.lattice_bone)
    }

    /// The other bones (palette index offset by `block`) and weights of a vertex: what the
    /// shaders' skin attributes hold. The lattice bone's slot is zeroed.
    #[must_use]
    pub fn other_bones(
        &self,
        vertex: usize,
        block: usize,
    ) -> ([u32; MAX_INFLUENCES], [f32; MAX_INFLUENCES]) {
        let influences = &self.skin.vertices[vertex];
        let mut indices = [block as u32; MAX_INFLUENCES];
        let mut weights = [0.0f32; MAX_INFLUENCES];
        for (slot, (&b, &w)) in influences.bones.iter().zip(&influences.weights).enumerate() {
            if b as usize != self.lattice_bone && w > 0.0 {
                indices[slot] = block as u32 + b as u32;
                weights[slot] = w as f32;
            }
        }
        (indices, weights)
    }

    /// One palette row of combined weights per vertex, for pruning: `block` entries for the
    /// lattice part (the FFD weights, or the inner joints' weights, times the lattice share),
    /// then one per bone (the lattice bone's is zero: it acts through the lattice part).
    #[must_use]
    pub fn combined_weights(
        &self,
        lattice: &Lattice,
        points: &[DVec3],
        target: LatticeTarget,
        block: usize,
    ) -> Vec<Vec<f64>> {
        let bones = self.bone_count();
        points
            .par_iter()
            .enumerate()
            .map(|(v, &p)| {
                let mut row = vec![0.0; block + bones];
                let share = self.lattice_share(v);
                match target {
                    LatticeTarget::Vertices => {
                        lattice.weights(p, &mut row[..lattice.cv_count()]);
                        for w in &mut row[..block] {
                            *w *= share;
                        }
                    }
                    LatticeTarget::Joints { .. } => {
                        let (a, b, t) = self.joint_pair(p);
                        row[a] += share * (1.0 - t);
                        row[b] += share * t;
                    }
                }
                let influences = &self.skin.vertices[v];
                for (&b, &w) in influences.bones.iter().zip(&influences.weights) {
                    if b as usize != self.lattice_bone {
                        row[block + b as usize] += w;
                    }
                }
                row
            })
            .collect()
    }

    /// The pruned weights of every vertex for K-matrix blending: the other bones kept as they
    /// are, the lattice part (FFD weights, or inner-joint weights for `target` joints) pruned to
    /// the slots left and scaled to the lattice share. Each vertex gets exactly `k` (index,
    /// weight) pairs into the palette (CV block of `block`, then bones); unused ones have
    /// weight zero.
    pub fn pruned_rows(
        &self,
        lattice: &Lattice,
        points: &[DVec3],
        target: LatticeTarget,
        block: usize,
        k: usize,
        mode: PruneMode,
    ) -> Result<Vec<(Vec<u16>, Vec<f64>)>> {
        if !(2..=64).contains(&k) {
            return Err(Error::Invalid(format!(
                "top-{k}: a skinned mesh needs K from 2 to 64"
            )));
        }
        let n = lattice.cv_count();
        Ok(points
            .par_iter()
            .enumerate()
            .map_init(
                || vec![0.0; n.max(self.joints.len())],
                |weights, (v, &p)| {
                    let influences = &self.skin.vertices[v];
                    let mut indices: Vec<u16> = Vec::with_capacity(k);
                    let mut kept: Vec<f64> = Vec::with_capacity(k);
                    for (&b, &w) in influences.bones.iter().zip(&influences.weights) {
                        if b as usize != self.lattice_bone && w > 0.0 {
                            indices.push((block + b as usize) as u16);
                            kept.push(w);
                        }
                    }
                    let share = self.lattice_share(v);
                    // More other bones than the slots leave (the lattice keeps one when it
                    // has a share): the largest stay, scaled to the skin's share of them.
                    let room = if share > 0.0 { k - 1 } else { k };
                    if indices.len() > room {
                        let mut order: Vec<usize> = (0..indices.len()).collect();
                        order.sort_by(|&a, &b| kept[b].total_cmp(&kept[a]).then(a.cmp(&b)));
                        order.truncate(room);
                        order.sort_unstable();
                        let total: f64 = kept.iter().sum();
                        let left: f64 = order.iter().map(|&i| kept[i]).sum();
                        let scale = if left > 0.0 { total / left } else { 1.0 };
                        indices = order.iter().map(|&i| indices[i]).collect();
                        kept = order.iter().map(|&i| kept[i] * scale).collect();
                    }
                    let slots = k.saturating_sub(indices.len()).max(1);
                    if share > 0.0 {
                        let part = match target {
                            LatticeTarget::Vertices => {
                                lattice.weights(p, &mut weights[..n]);
                                &weights[..n]
                            }
                            LatticeTarget::Joints { .. } => {
                                let count = self.joints.len();
                                weights[..count].fill(0.0);
                                let (a, b, t) = self.joint_pair(p);
                                weights[a] = 1.0 - t;
                                weights[b] += t;
                                &weights[..count]
                            }
                        };
                        let selection = select(part, slots, mode);
                        let total: f64 = part.iter().sum();
                        // Scaled so the lattice part sums to its share of the skin (what the
                        // selection sums to, relative to all of its weights).
                        let scale = if total.abs() > 1e-300 {
                            share / total
                        } else {
                            share
                        };
                        for (&i, &w) in selection.indices.iter().zip(&selection.weights) {
                            indices.push(i);
                            kept.push(w * scale);
                        }
                    }
                    indices.truncate(k);
                    kept.truncate(k);
                    while indices.len() < k {
                        indices.push(block as u16);
                        kept.push(0.0);
                    }
                    (indices, kept)
                },
            )
            .collect())
    }

    /// The two inner joints a rest point blends and the second one's share.
    fn joint_pair(&self, p: DVec3) -> (usize, usize, f64) {
        let bone = &self.skeleton.bones[self.lattice_bone];
        let axis = bone.tail - bone.head;
        let t = ((p - bone.head).dot(axis) / axis.length_squared()).clamp(0.0, 1.0);
        let segments = (self.joints.len() - 1) as f64;
        let a = ((t * segments).floor() as usize).min(self.joints.len() - 2);
        (a, a + 1, t * segments - a as f64)
    }

    /// The palette of [`LatticeTarget::Vertices`]: S_L·Cᵢ for every CV, then Sᵦ per bone.
    pub fn vertex_palette(
        &self,
        lattice: &Lattice,
        cvs: &Palette,
        skinning: &[DMat4],
    ) -> Result<Vec<DMat4>> {
        self.check_skinning(skinning)?;
        cvs.validate()?;
        let carrier = skinning[self.lattice_bone];
        let mut palette: Vec<DMat4> = cvs.matrices(lattice).iter().map(|c| carrier * *c).collect();
        palette.extend_from_slice(skinning);
        Ok(palette)
    }

    /// The palette of [`LatticeTarget::Joints`]: S_L·Mⱼ for every inner joint, padded with S_L
    /// to `block` entries, then Sᵦ per bone.
    pub fn joint_palette(
        &self,
        lattice: &Lattice,
        cvs: &Palette,
        skinning: &[DMat4],
        block: usize,
    ) -> Result<Vec<DMat4>> {
        self.check_skinning(skinning)?;
        cvs.validate()?;
        if self.joints.len() > block {
            return Err(Error::Invalid(format!(
                "{} joints do not fit a palette block of {block}",
                self.joints.len()
            )));
        }
        let affines = cvs.affines(lattice);
        let carrier = skinning[self.lattice_bone];
        let n = lattice.cv_count();
        let mut weights = vec![0.0; n];
        let mut gradients = vec![DVec3::ZERO; n];
        let mut palette: Vec<DMat4> = self
            .joints
            .iter()
            .map(|&p| {
                lattice.weights_and_gradients(p, &mut weights, &mut gradients);
                let local = ffd_at(&affines, p, &weights, &gradients, true);
                let jacobian = DMat3::IDENTITY + local.linear_minus_identity + local.gradient_term;
                let m = DMat4::from_cols(
                    jacobian.x_axis.extend(0.0),
                    jacobian.y_axis.extend(0.0),
                    jacobian.z_axis.extend(0.0),
                    (local.position - jacobian * p).extend(1.0),
                );
                carrier * m
            })
            .collect();
        palette.resize(block, carrier);
        palette.extend_from_slice(skinning);
        Ok(palette)
    }

    fn check_skinning(&self, skinning: &[DMat4]) -> Result<()> {
        if skinning.len() != self.bone_count() || skinning.iter().any(|m| !m.is_finite()) {
            return Err(Error::Invalid(format!(
                "{} skinning matrices for {} bones, or a non-finite one",
                skinning.len(),
                self.bone_count()
            )));
        }
        Ok(())
    }

    /// The exact layered deformation in f64, with `palette` from [`Self::vertex_palette`]: the
    /// CPU path and the reference the GPU modes are checked against.
    pub fn deform_reference(
        &self,
        lattice: &Lattice,
        palette: &[DMat4],
        points: &[DVec3],
        normals: &[DVec3],
        mode: NormalMode,
    ) -> Result<(Vec<DVec3>, Vec<DVec3>)> {
        let n = lattice.cv_count();
        if palette.len() != n + self.bone_count()
            || points.len() != normals.len()
            || points.len() != self.skin.vertices.len()
        {
            return Err(Error::Invalid(format!(
                "a layered deformation of {} points ({} normals, {} skinned) with a palette of {} for {n} CVs and {} bones",
                points.len(),
                normals.len(),
                self.skin.vertices.len(),
                palette.len(),
                self.bone_count()
            )));
        }
        let affines: Vec<Affine> = palette.iter().map(affine_of).collect();
        let (cv_affines, bone_affines) = affines.split_at(n);
        let jacobian = mode == NormalMode::Jacobian;
        let results: Vec<(DVec3, DVec3)> = points
            .par_iter()
            .zip(normals)
            .enumerate()
            .map_init(
                || (vec![0.0; n], vec![DVec3::ZERO; n]),
                |(weights, gradients), (v, (&x, &normal))| {
                    let share = self.lattice_share(v);
                    let mut position = x;
                    let mut linear = DMat3::ZERO;
                    if share > 0.0 {
                        if jacobian {
                            lattice.weights_and_gradients(x, weights, gradients);
                        } else {
                            lattice.weights(x, weights);
                        }
                        let local = ffd_at(cv_affines, x, weights, gradients, jacobian);
                        position += (local.position - x) * share;
                        let mut map = DMat3::IDENTITY + local.linear_minus_identity;
                        if jacobian {
                            map += local.gradient_term;
                        }
                        linear += map * share;
                    }
                    let influences = &self.skin.vertices[v];
                    for (&b, &w) in influences.bones.iter().zip(&influences.weights) {
                        if b as usize != self.lattice_bone && w > 0.0 {
                            let bone = &bone_affines[b as usize];
                            position += (bone.apply(x) - x) * w;
                            linear += bone.linear * w;
                        }
                    }
                    let deformed_normal = match mode {
                        NormalMode::Rest | NormalMode::Recompute => normal,
                        NormalMode::Blended | NormalMode::Jacobian => {
                            unit_or(cofactor_times(linear, normal), normal)
                        }
                    };
                    (position, deformed_normal)
                },
            )
            .collect();
        let (positions, normals): (Vec<DVec3>, Vec<DVec3>) = results.into_iter().unzip();
        if positions.iter().any(|p| !p.is_finite()) {
            return Err(Error::Invalid(
                "the layered deformation produced a non-finite position".into(),
            ));
        }
        Ok((positions, normals))
    }
}

fn affine_of(m: &DMat4) -> Affine {
    Affine {
        linear: DMat3::from_mat4(*m),
        translation: m.w_axis.truncate(),
    }
}

/// The lattice box around the rest points a bone owns (skin weight above one half), padded
/// by `padding` of its diagonal: where a lattice on that bone belongs.
pub fn bone_box(
    rig_skin: &SkinWeights,
    bone: usize,
    points: &[DVec3],
    padding: f64,
) -> Result<crate::ffd::LatticeBox> {
    let owned: Vec<DVec3> = points
        .iter()
        .zip(&rig_skin.vertices)
        .filter(|(_, inf)| inf.weight_of(bone) > 0.5)
        .map(|(p, _)| *p)
        .collect();
    if owned.is_empty() {
        return Err(Error::field(
            "skeleton",
            "lattice_bone",
            "no vertex belongs mostly to this bone, so there is nothing for its lattice to hold",
        ));
    }
    let (mut min, mut max) = (owned[0], owned[0]);
    for p in &owned {
        min = min.min(*p);
        max = max.max(*p);
    }
    let pad = (max - min).length() * padding;
    Ok(crate::ffd::LatticeBox::aligned(min - pad, max + pad))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ffd::{CvTransform, LatticeBox};
    use crate::skeleton::BoneKey;
    use glam::DQuat;

    /// Upper arm x 0..3 (the lattice bone), forearm 3..6, and points along and around both.
    fn rig() -> (LayeredRig, Lattice, Vec<DVec3>) {
        let mut skeleton = crate::skeleton::tests::arm();
        skeleton
            .add_key(
                0,
                BoneKey {
                    time: 1.0,
                    rotation: DQuat::from_rotation_y(0.4),
                },
            )
            .unwrap();
        skeleton
            .add_key(
                1,
                BoneKey {
                    time: 1.0,
                    rotation: DQuat::from_rotation_z(1.1),
                },
            )
            .unwrap();
        let points: Vec<DVec3> = (0..240)
            .map(|i| {
                let t = i as f64;
                DVec3::new(
                    6.0 * (t / 239.0),
                    0.6 * (t * 0.7).sin(),
                    0.6 * (t * 1.3).cos(),
                )
            })
            .collect();
        let skin = SkinWeights::from_segments(&skeleton, &points, 0.5).unwrap();
        let rig = LayeredRig::new(skeleton, skin, 0, 6).unwrap();
        let lattice = Lattice::new(
            [4, 4, 4],
            LatticeBox::aligned(DVec3::new(-0.2, -0.8, -0.8), DVec3::new(3.2, 0.8, 0.8)),
            crate::ffd::OutsidePolicy::Clamp,
        )
        .unwrap();
        (rig, lattice, points)
    }

    fn bulging(lattice: &Lattice) -> Palette {
        let mut palette = Palette::identity(lattice);
        for (i, t) in palette.transforms.iter_mut().enumerate() {
            let [ci, cj, ck] = lattice.ijk(i);
            let middle = (ci == 1 || ci == 2) as u8 as f64;
            let out = DVec3::new(0.0, cj as f64 - 1.5, ck as f64 - 1.5) * 0.15 * middle;
            *t = CvTransform {
                translate: out,
                rotate: DQuat::from_rotation_x(0.05 * i as f64),
                scale: DVec3::splat(1.0 + 0.02 * ck as f64),
            };
        }
        palette
    }

    #[test]
    fn combined_weights_sum_to_one() {
        let (rig, lattice, points) = rig();
        for target in [LatticeTarget::Vertices, LatticeTarget::Joints { count: 6 }] {
            let rows = rig.combined_weights(&lattice, &points, target, lattice.cv_count());
            for (v, row) in rows.iter().enumerate() {
                assert_eq!(row.len(), 64 + 2);
                let sum: f64 = row.iter().sum();
                assert!((sum - 1.0).abs() < 1e-12, "{target:?} vertex {v}: {sum}");
                assert_eq!(
                    row[64], 0.0,
                    "the lattice bone acts through the lattice part"
                );
            }
        }
    }

    #[test]
    fn the_flattened_palette_blend_is_the_layered_deformation() {
        let (rig, lattice, points) = rig();
        let cvs = bulging(&lattice);
        let skinning = rig.skeleton.skinning_matrices(1.0);
        let palette = rig.vertex_palette(&lattice, &cvs, &skinning).unwrap();
        let normals = vec![DVec3::Z; points.len()];
        let (reference, _) = rig
            .deform_reference(&lattice, &palette, &points, &normals, NormalMode::Rest)
            .unwrap();
        let rows = rig.combined_weights(&lattice, &points, LatticeTarget::Vertices, 64);
        for ((x, row), r) in points.iter().zip(&rows).zip(&reference) {
            let blended: DVec3 = row
                .iter()
                .zip(&palette)
                .map(|(w, m)| m.transform_point3(*x) * *w)
                .sum();
            assert!((blended - *r).length() < 1e-12, "{blended} vs {r}");
        }
    }

    #[test]
    fn the_lattice_deforms_in_bone_space_then_the_bone_carries_it() {
        let (rig, lattice, points) = rig();
        let cvs = bulging(&lattice);
        let skinning = rig.skeleton.skinning_matrices(1.0);
        let palette = rig.vertex_palette(&lattice, &cvs, &skinning).unwrap();
        let normals: Vec<DVec3> = points
            .iter()
            .map(|p| DVec3::new(0.0, p.y, p.z).normalize_or(DVec3::Z))
            .collect();
        let (layered, layered_normals) = rig
            .deform_reference(&lattice, &palette, &points, &normals, NormalMode::Jacobian)
            .unwrap();
        let (plain, plain_normals) =
            crate::ffd::deform_reference(&lattice, &cvs, &points, &normals, NormalMode::Jacobian)
                .unwrap();
        let carrier = skinning[0];
        let mut checked = 0;
        for v in 0..points.len() {
            if (rig.lattice_share(v) - 1.0).abs() < 1e-12 {
                let expected = carrier.transform_point3(plain[v]);
                assert!((layered[v] - expected).length() < 1e-9, "vertex {v}");
                let expected_normal = carrier.transform_vector3(plain_normals[v]);
                assert!(
                    (layered_normals[v] - expected_normal).length() < 1e-9,
                    "normal {v}"
                );
                checked += 1;
            }
        }
        assert!(
            checked > 20,
            "only {checked} vertices belong wholly to the upper arm"
        );
        // At rest everything is the identity.
        let rest_palette = rig
            .vertex_palette(
                &lattice,
                &Palette::identity(&lattice),
                &[DMat4::IDENTITY; 2],
            )
            .unwrap();
        let (rest, _) = rig
            .deform_reference(
                &lattice,
                &rest_palette,
                &points,
                &normals,
                NormalMode::Blended,
            )
            .unwrap();
        for (a, b) in rest.iter().zip(&points) {
            assert!((*a - *b).length() < 1e-12);
        }
    }

    #[test]
    fn joints_follow_the_ffd_at_the_joints() {
        let (rig, lattice, _) = rig();
        let cvs = bulging(&lattice);
        let skinning = rig.skeleton.skinning_matrices(1.0);
        let palette = rig.joint_palette(&lattice, &cvs, &skinning, 64).unwrap();
        let (plain, _) = crate::ffd::deform_reference(
            &lattice,
            &cvs,
            &rig.joints,
            &vec![DVec3::Z; rig.joints.len()],
            NormalMode::Rest,
        )
        .unwrap();
        for (j, joint) in rig.joints.iter().enumerate() {
            let moved = palette[j].transform_point3(*joint);
            let expected = skinning[0].transform_point3(plain[j]);
            assert!((moved - expected).length() < 1e-9, "joint {j}");
        }
        assert_eq!(palette.len(), 64 + 2);
    }
}
