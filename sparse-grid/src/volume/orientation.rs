//! Placing a volume in the world from its file's affine (NIfTI's sform or
//! qform, NRRD's `space directions` and `space origin`), without
//! resampling.
//!
//! The voxels are always kept in the world's index order: a volume's index
//! axes x, y, z run along the world's +x, +y, +z (for anatomical data R, A,
//! S: RAS+, as nibabel's `as_closest_canonical` and FSL's `fslreorient2std`
//! give). A file whose affine is a signed permutation times a diagonal
//! (LPS, LAS, axes swapped, ...) is reoriented losslessly: its axes are
//! permuted and flipped into that order, so voxel for voxel it is the same
//! data, and the world spacing and the first voxel's centre come from the
//! affine exactly. An oblique affine is snapped to the nearest such
//! permutation (each world axis gets the index axis that runs most nearly
//! along it, largest component first); its spacing is the length of each
//! index axis's step and its box keeps the affine's centre of the volume,
//! and [`Orientation::obliquity_degrees`] names the largest angle dropped
//! (a note says so). Nothing is resampled.

use super::{Samples, Volume};

/// How a volume was placed in the world.
#[derive(Clone, Debug, PartialEq)]
pub struct Orientation {
    /// Where the index axes x, y, z run once read: `"RAS"` (right,
    /// anterior, superior) for anatomical data, `"xyz"` for a space with
    /// no anatomical meaning (a NRRD `space` of `3D-right-handed`, ...).
    pub axes: &'static str,
    /// Where the file's own index axes ran, before reorienting, in the same
    /// letters (e.g. `"LPS"`, `"LAS"`, `"ASR"`; `"-x+y+z"` style for a
    /// space without anatomical letters).
    pub file_axes: String,
    /// What gave the placement: `"sform"`, `"qform"`, `"pixdim"`, `"space
    /// directions"`.
    pub source: &'static str,
    /// The largest angle (degrees) between an index axis of the file and
    /// the world axis it was snapped to; 0 for an axis-aligned affine.
    pub obliquity_degrees: f64,
}

/// Below this angle (degrees) an affine counts as axis-aligned: float32
/// rounding of a rotation matrix's zeros.
const OBLIQUE_DEGREES: f64 = 1e-3;

impl Orientation {
    /// Whether the file's axes were oblique to the world's (more than
    /// float rounding).
    pub fn is_oblique(&self) -> bool {
        self.obliquity_degrees > OBLIQUE_DEGREES
    }

    /// What the user should know about the placement: that an oblique
    /// volume was snapped to the nearest axis-aligned orientation.
    pub fn note(&self) -> Option<String> {
        self.is_oblique().then(|| {
            format!(
                "the {} is oblique by {:.3} degrees: the voxels are shown along the nearest axis-aligned orientation ({} to {}), not resampled",
                self.source, self.obliquity_degrees, self.file_axes, self.axes
            )
        })
    }
}

/// The letters of a space's axes: the positive direction of each world
/// axis, and the negative.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Space {
    /// Right, anterior, superior positive (NIfTI's world; NRRD's RAS).
    Ras,
    /// No anatomical meaning: x, y, z.
    Plain,
}

impl Space {
    fn letter(self, axis: usize, positive: bool) -> String {
        match self {
            Space::Ras => {
                let letters = [["R", "L"], ["A", "P"], ["S", "I"]];
                letters[axis][usize::from(!positive)].into()
            }
            Space::Plain => format!(
                "{}{}",
                ["-", "+"][usize::from(positive)],
                ["x", "y", "z"][axis]
            ),
        }
    }
}

/// The affine from the index of a voxel centre to the world: world =
/// `origin + matrix · (i, j, k)` (row `r` of `matrix` is world axis `r`,
/// column `c` is index axis `c`'s step).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Affine {
    pub matrix: [[f64; 3]; 3],
    pub origin: [f64; 3],
}

/// How the file's index axes map onto the world's.
struct Snap {
    /// The world axis index axis `c` runs along.
    world_of: [usize; 3],
    /// Whether it runs toward that axis's negative end.
    flipped: [bool; 3],
    obliquity_degrees: f64,
}

impl Affine {
    /// The world axis each index axis is snapped to (largest remaining
    /// component first), or why the affine cannot place a volume.
    fn snap(&self) -> Result<Snap, String> {
        let m = &self.matrix;
        if m.iter()
            .flatten()
            .chain(&self.origin)
            .any(|v| !v.is_finite())
        {
            return Err("the affine is not finite".into());
        }
        let norm = |c: usize| (0..3).map(|r| m[r][c] * m[r][c]).sum::<f64>().sqrt();
        let norms = [norm(0), norm(1), norm(2)];
        if let Some(c) = norms.iter().position(|&n| n <= 0.0) {
            return Err(format!("index axis {c} has no length in the affine"));
        }
        let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
            - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
        if det.abs() <= 1e-9 * norms.iter().product::<f64>() {
            return Err("the affine's axes are degenerate (its determinant is 0)".into());
        }
        let mut world_of = [usize::MAX; 3];
        let mut taken = [false; 3];
        for _ in 0..3 {
            let mut best = (0.0, 0, 0);
            for c in (0..3).filter(|&c| world_of[c] == usize::MAX) {
                for r in (0..3).filter(|&r| !taken[r]) {
                    let share = m[r][c].abs() / norms[c];
                    if share > best.0 {
                        best = (share, r, c);
                    }
                }
            }
            let (_, r, c) = best;
            world_of[c] = r;
            taken[r] = true;
        }
        if world_of.contains(&usize::MAX) {
            return Err("the affine's axes are degenerate".into());
        }
        let flipped = std::array::from_fn(|c| m[world_of[c]][c] < 0.0);
        let obliquity_degrees = (0..3)
            .map(|c| {
                (m[world_of[c]][c].abs() / norms[c])
                    .min(1.0)
                    .acos()
                    .to_degrees()
            })
            .fold(0.0, f64::max);
        Ok(Snap {
            world_of,
            flipped,
            obliquity_degrees,
        })
    }
}

impl Volume {
    /// The volume (voxels in the file's index order) placed by `affine`
    /// in a world of `space`: reoriented into the world's index order,
    /// its spacing and origin set (see the module).
    pub(super) fn placed(
        mut self,
        affine: &Affine,
        space: Space,
        source: &'static str,
    ) -> Result<Volume, String> {
        let snap = affine.snap()?;
        let m = &affine.matrix;
        let old = self.dims;
        let mut dims = [0; 3];
        let mut spacing = [0.0; 3];
        for c in 0..3 {
            dims[snap.world_of[c]] = old[c];
            spacing[snap.world_of[c]] = (0..3).map(|r| m[r][c] * m[r][c]).sum::<f64>().sqrt();
        }
        // The affine's centre of the volume stays where it is.
        let centre: [f64; 3] = std::array::from_fn(|r| {
            affine.origin[r]
                + (0..3)
                    .map(|c| m[r][c] * (old[c] - 1) as f64 / 2.0)
                    .sum::<f64>()
        });
        let origin = std::array::from_fn(|r| centre[r] - spacing[r] * (dims[r] - 1) as f64 / 2.0);
        // Exactly the first voxel's centre where the affine is aligned.
        let origin = match snap.obliquity_degrees > OBLIQUE_DEGREES {
            true => origin,
            false => std::array::from_fn(|r| {
                let c = snap
                    .world_of
                    .iter()
                    .position(|&w| w == r)
                    .expect("a permutation");
                let first = if snap.flipped[c] { old[c] - 1 } else { 0 };
                affine.origin[r] + m[r][c] * first as f64
            }),
        };
        let identity = snap.world_of == [0, 1, 2] && snap.flipped == [false; 3];
        if !identity {
            self.samples = reordered(&self.samples, old, &snap);
        }
        let file_axes = (0..3)
            .map(|c| space.letter(snap.world_of[c], !snap.flipped[c]))
            .collect();
        self.dims = dims;
        self.spacing = spacing;
        self.origin = Some(origin);
        self.orientation = Some(Orientation {
            axes: match space {
                Space::Ras => "RAS",
                Space::Plain => "xyz",
            },
            file_axes,
            source,
            obliquity_degrees: snap.obliquity_degrees,
        });
        Ok(self)
    }
}

/// `samples` (`dims`, x fastest, in the file's index order) in the world's
/// index order: new voxel `n` is old voxel `o` with `o[c] = n[world_of[c]]`,
/// or `dims[c] - 1 - n[world_of[c]]` where flipped. One new allocation.
fn reordered(samples: &Samples, dims: [usize; 3], snap: &Snap) -> Samples {
    let old_stride = [1, dims[0], dims[0] * dims[1]];
    let mut new_dims = [0; 3];
    let mut step = [0isize; 3];
    let mut base = 0isize;
    for c in 0..3 {
        let r = snap.world_of[c];
        new_dims[r] = dims[c];
        let stride = old_stride[c] as isize;
        step[r] = if snap.flipped[c] { -stride } else { stride };
        if snap.flipped[c] {
            base += (dims[c] as isize - 1) * stride;
        }
    }
    let index = move |n: usize| {
        let (i, j, k) = (
            n % new_dims[0],
            n / new_dims[0] % new_dims[1],
            n / (new_dims[0] * new_dims[1]),
        );
        (base + i as isize * step[0] + j as isize * step[1] + k as isize * step[2]) as usize
    };
    fn pick<T: Copy>(v: &[T], index: impl Fn(usize) -> usize) -> Vec<T> {
        (0..v.len()).map(|n| v[index(n)]).collect()
    }
    match samples {
        Samples::U8(v) => Samples::U8(pick(v, index)),
        Samples::I8(v) => Samples::I8(pick(v, index)),
        Samples::U16(v) => Samples::U16(pick(v, index)),
        Samples::I16(v) => Samples::I16(pick(v, index)),
        Samples::U32(v) => Samples::U32(pick(v, index)),
        Samples::I32(v) => Samples::I32(pick(v, index)),
        Samples::F32(v) => Samples::F32(pick(v, index)),
        Samples::F64(v) => Samples::F64(pick(v, index)),
    }
}

#[cfg(test)]
mod tests;
