//! Which runs of consecutive points can face a camera at all: a cheap bound per tile of points
//! (their bounding sphere and the cone of their normals), so that a pass over the points of one
//! side of a model (a texture's charts, in order) skips the tiles turned away from a photo
//! without testing each point's angle. The bound is conservative: a tile it rules out holds no
//! point whose angle factor ([`super::weights::angle_weight`]) is positive, so skipping it
//! changes no colour, weight or count.

use rayon::prelude::*;

use super::ProjectionParams;

/// Angles (radians) added to the bound before a tile is ruled out: far above the rounding of
/// the angles and of the per-point test (about 1e-15), far below any cone that matters.
const MARGIN: f64 = 1e-4;

/// One tile's bound: its points lie within `radius` of `centre`, its unit normals within
/// `half_angle` of `axis` (`None`: some normal is zero or not finite, or the normals spread
/// too wide to bound: never ruled out).
#[derive(Debug, Clone, Copy)]
struct Bound {
    centre: [f64; 3],
    radius: f64,
    cone: Option<([f64; 3], f64)>,
}

/// The facing bounds of `points` in tiles of `tile` consecutive points.
#[derive(Debug, Clone)]
pub struct FacingTiles {
    tile: usize,
    bounds: Vec<Bound>,
}

impl FacingTiles {
    /// Points per tile: small enough to follow a chart's edge, large enough that the bound
    /// costs nothing next to the points' own tests.
    pub const TILE: usize = 256;

    /// The bounds of `points` with `normals` (one per point) under `params`; `None` when the
    /// angle factor cannot rule a point out (it is off or two-sided, or the normals are not
    /// one per point).
    pub fn new(points: &[[f64; 3]], normals: &[[f32; 3]], params: &ProjectionParams) -> Option<FacingTiles> {
        if !params.use_angle || params.angle_two_sided || normals.len() != points.len() || points.is_empty() {
            return None;
        }
        let tile = Self::TILE;
        let bounds = points.par_chunks(tile).zip(normals.par_chunks(tile)).map(|(p, n)| bound(p, n)).collect();
        Some(FacingTiles { tile, bounds })
    }

    /// Per tile, whether some point of it may face a camera centred at `centre` (false: every
    /// point's angle factor is 0 there).
    pub fn facing(&self, centre: [f64; 3]) -> Vec<bool> {
        self.bounds.iter().map(|b| may_face(b, centre)).collect()
    }

    /// The tile that holds point `i`.
    #[inline]
    pub fn tile_of(&self, i: usize) -> usize {
        i / self.tile
    }

    /// Number of tiles.
    pub fn len(&self) -> usize {
        self.bounds.len()
    }

    /// True for no tiles.
    pub fn is_empty(&self) -> bool {
        self.bounds.is_empty()
    }
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

fn bound(points: &[[f64; 3]], normals: &[[f32; 3]]) -> Bound {
    let (mut lo, mut hi) = ([f64::INFINITY; 3], [f64::NEG_INFINITY; 3]);
    for p in points {
        for d in 0..3 {
            lo[d] = lo[d].min(p[d]);
            hi[d] = hi[d].max(p[d]);
        }
    }
    let centre = [0, 1, 2].map(|d| 0.5 * (lo[d] + hi[d]));
    // Every point lies within the box's half diagonal of its centre; the radius is grown by a
    // relative hair so that the rounding of the centre cannot leave a point outside.
    let radius = points.iter().map(|&p| norm(sub(p, centre))).fold(0.0, f64::max) * (1.0 + 1e-9) + 1e-12;
    let units: Option<Vec<[f64; 3]>> = normals
        .iter()
        .map(|n| {
            let n = n.map(f64::from);
            let l = norm(n);
            (l > 0.0 && l.is_finite()).then(|| n.map(|v| v / l))
        })
        .collect();
    let cone = units.and_then(|u| {
        let sum = u.iter().fold([0.0; 3], |s, n| [s[0] + n[0], s[1] + n[1], s[2] + n[2]]);
        let l = norm(sum);
        if !(l > 1e-6 * u.len() as f64) {
            return None;
        }
        let axis = sum.map(|v| v / l);
        let half = u.iter().map(|&n| dot(axis, n).clamp(-1.0, 1.0).acos()).fold(0.0, f64::max);
        // A cone wider than a half space rules nothing out.
        (half < std::f64::consts::FRAC_PI_2).then_some((axis, half))
    });
    Bound { centre, radius, cone }
}

/// Whether some point within `b.radius` of `b.centre` with a normal within the cone can have
/// a positive cosine to the direction towards `camera`. From the camera at distance D > r the
/// ball subtends asin(r / D); a point's direction to the camera is within that of the
/// direction to the centre, and its normal within the cone's half angle of the axis, so the
/// angle between them is at least the axis's angle to the centre's direction less both.
fn may_face(b: &Bound, camera: [f64; 3]) -> bool {
    let Some((axis, half)) = b.cone else { return true };
    let d = sub(camera, b.centre);
    let dist = norm(d);
    if !(dist > 2.0 * b.radius) || !dist.is_finite() {
        return true;
    }
    let spread = (b.radius / dist).asin();
    let angle = (dot(axis, d) / dist).clamp(-1.0, 1.0).acos();
    !(angle > std::f64::consts::FRAC_PI_2 + half + spread + MARGIN)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::projection::weights::angle_weight;
    use crate::synthetic::Rng;

    #[test]
    fn a_tile_ruled_out_holds_no_point_that_faces_the_camera() {
        // Seeded patches of points (small and large, flat and curved normals) against cameras
        // all around: whatever the bound rules out, no point of it has a positive angle factor;
        // and some tiles are ruled out (the bound is not vacuous).
        let mut rng = Rng::new(11);
        let params = ProjectionParams::default();
        let (mut ruled_out, mut tested) = (0, 0);
        for _ in 0..200 {
            let size = 10f64.powf(-3.0 + 3.0 * rng.uniform());
            let centre = [rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5];
            let spread = 1.5 * rng.uniform() * rng.uniform();
            let axis = {
                let a = [rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5];
                let l = norm(a).max(1e-9);
                a.map(|v| v / l)
            };
            let n = 1 + (rng.uniform() * 300.0) as usize;
            let points: Vec<[f64; 3]> =
                (0..n).map(|_| [0, 1, 2].map(|d| centre[d] + size * (rng.uniform() - 0.5))).collect();
            let normals: Vec<[f32; 3]> =
                (0..n).map(|_| [0, 1, 2].map(|d| (axis[d] + spread * (rng.uniform() - 0.5)) as f32)).collect();
            let tiles = FacingTiles::new(&points, &normals, &params).unwrap();
            for _ in 0..40 {
                let dir = [rng.uniform() - 0.5, rng.uniform() - 0.5, rng.uniform() - 0.5];
                let dist = 10f64.powf(-2.5 + 3.0 * rng.uniform());
                let l = norm(dir).max(1e-9);
                let camera = [0, 1, 2].map(|d| centre[d] + dist * dir[d] / l);
                let facing = tiles.facing(camera);
                for (i, (p, nrm)) in points.iter().zip(&normals).enumerate() {
                    if !facing[tiles.tile_of(i)] {
                        assert_eq!(angle_weight(*nrm, *p, camera, params.angle_exponent, false), 0.0);
                    }
                }
                tested += 1;
                ruled_out += facing.iter().filter(|f| !**f).count();
            }
        }
        assert!(ruled_out > tested / 5, "{ruled_out} of {tested}");
    }

    #[test]
    fn no_bound_without_a_one_sided_angle_factor() {
        let points = vec![[0.0, 0.0, 0.0]; 3];
        let normals = vec![[0.0, 0.0, 1.0]; 3];
        let p = ProjectionParams::default();
        assert!(FacingTiles::new(&points, &normals, &p).is_some());
        assert!(FacingTiles::new(&points, &normals, &ProjectionParams { use_angle: false, ..p.clone() }).is_none());
        assert!(FacingTiles::new(&points, &normals, &p.for_normals_without_sign()).is_none());
        assert!(FacingTiles::new(&points, &normals[..2], &p).is_none());
        // A zero normal: its tile is never ruled out.
        let zero = vec![[0.0, 0.0, 1.0], [0.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        let tiles = FacingTiles::new(&points, &zero, &p).unwrap();
        assert_eq!(tiles.facing([0.0, 0.0, -5.0]), vec![true]);
        let tiles = FacingTiles::new(&points, &normals, &p).unwrap();
        assert_eq!(tiles.facing([0.0, 0.0, -5.0]), vec![false]);
        assert_eq!(tiles.facing([0.0, 0.0, 5.0]), vec![true]);
    }
}
