//! Texture atlases: a triangle mesh cut into charts, each flattened and packed into power-of-two
//! atlases, every covered texel turned into a surface point (position, normal) and coloured by
//! a caller-given function in bounded batches, then unseen texels and gutters filled.
//!
//! [`build`] is the entry point; the colouring is the caller's (the one colouring engine), so a
//! texel is coloured exactly as a vertex at that point would be.

pub mod charts;
pub mod colour;
pub mod fill;
pub mod layout;
pub mod order;
pub mod output;
pub mod pack;
pub mod sample;
pub mod simplify;
pub mod texel_size;
pub mod unwrap;

use rayon::prelude::*;

use crate::camera::Camera;
use crate::error::{Error, Result};
use crate::io::textured_mesh::{Atlas, AtlasPixels, TexturedMesh};
use charts::{dot, norm, scale};
use fill::{EMPTY, KNOWN, UNSEEN};
use layout::{GUTTER, LaidChart};

/// Colours surface points: given positions and unit normals, returns per point a linear RGB
/// colour in 0..1 and whether any photo saw it.
pub type ColourFn<'a> = dyn FnMut(&[[f64; 3]], &[[f32; 3]]) -> Result<(Vec<[f32; 3]>, Vec<bool>)> + 'a;

/// Atlas charted texels are refused beyond this many (4 Gi texels = 48 GiB of colour).
pub const MAX_CHART_TEXELS: f64 = (1u64 << 32) as f64;

/// How to build the atlas.
#[derive(Debug, Clone, PartialEq)]
pub struct TextureParams {
    /// Model units per texel; `None`: the finest photo pixel footprint (see `footprint_percentile`).
    pub texel_size: Option<f64>,
    /// At most this many texels inside charts; the texel size is raised to fit.
    pub max_texels: Option<u64>,
    /// Largest atlas edge, a power of two, at least 64.
    pub max_texture_size: u32,
    /// Half-angle of the normal cone a chart's faces keep round its axis, in degrees (0, 80].
    pub max_cone_deg: f64,
    /// Percentile (0..1) over vertices of the finest footprint that sets the default texel size.
    pub footprint_percentile: f64,
    /// Texels passed to the colour function per call, at most.
    pub batch_texels: usize,
    /// 16-bit atlases instead of 8-bit.
    pub depth16: bool,
}

impl Default for TextureParams {
    fn default() -> Self {
        TextureParams {
            texel_size: None,
            max_texels: None,
            max_texture_size: 8192,
            max_cone_deg: 45.0,
            footprint_percentile: 0.05,
            batch_texels: 1 << 20,
            depth16: false,
        }
    }
}

impl TextureParams {
    /// Checks ranges; the error names the parameter, its value and the reason.
    pub fn validate(&self, n_faces: usize) -> Result<()> {
        let m = self.max_texture_size;
        if !m.is_power_of_two() || !(pack::MIN_ATLAS_SIZE..=32768).contains(&m) {
            return Err(Error::invalid_param(
                "max_texture_size",
                format!("{m} is not a power of two between {} and 32768", pack::MIN_ATLAS_SIZE),
            ));
        }
        if let Some(t) = self.texel_size
            && !(t.is_finite() && t > 0.0)
        {
            return Err(Error::invalid_param("texel_size", format!("{t} is not a positive finite size")));
        }
        if let Some(b) = self.max_texels
            && b < n_faces as u64
        {
            return Err(Error::invalid_param(
                "max_texels",
                format!("a budget of {b} texels is less than one texel for each of the mesh's {n_faces} faces"),
            ));
        }
        if !(self.max_cone_deg > 0.0 && self.max_cone_deg <= 80.0) {
            return Err(Error::invalid_param(
                "max_cone_deg",
                format!("{} is not in (0, 80] degrees", self.max_cone_deg),
            ));
        }
        if !(0.0..=1.0).contains(&self.footprint_percentile) {
            return Err(Error::invalid_param(
                "footprint_percentile",
                format!("{} is not in [0, 1]", self.footprint_percentile),
            ));
        }
        if self.batch_texels == 0 {
            return Err(Error::invalid_param("batch_texels", "must be at least 1"));
        }
        Ok(())
    }
}

/// What the build made, in figures.
#[derive(Debug, Clone, PartialEq)]
pub struct TextureStats {
    /// Model units per texel used.
    pub texel_size: f64,
    /// The finest photo pixel footprint measured (when the texel size was not given).
    pub footprint: Option<f64>,
    /// Width and height of each atlas.
    pub atlas_sizes: Vec<(u32, u32)>,
    pub chart_count: usize,
    /// Texels inside charts (covered by a face) over all atlas texels.
    pub fill_ratio: f64,
    pub chart_texels: u64,
    /// Largest departure from the target texel size over faces: `max(s1, 1 / s2)` for the
    /// singular values of the 3D -> texel map in target texels (1 = exact), over the faces
    /// with area, measured on the layout before the UVs are rounded to `f32`.
    pub worst_stretch: f64,
    /// Largest distance, in texels along either axis, between a stored (`f32`) UV and the
    /// layout it rounds.
    pub uv_rounding_texels: f64,
    /// Chart texels no photo saw.
    pub unseen_texels: u64,
    /// Of those, filled from seen texels of their own chart (the rest from the atlas around).
    pub unseen_filled_from_chart: u64,
    /// Calls made to the colour function.
    pub colour_batches: usize,
    /// Faces with no area (or repeated indices).
    pub degenerate_faces: usize,
    pub non_manifold_edges: usize,
    pub border_edges: usize,
}

impl TextureStats {
    pub fn atlas_count(&self) -> usize {
        self.atlas_sizes.len()
    }
}

/// Checks `faces` index `positions` and that every vertex a face uses is finite (unused
/// vertices may be anything); the error names the face or the vertex.
pub(crate) fn check_face_vertices(positions: &[[f64; 3]], faces: &[[u32; 3]]) -> Result<()> {
    crate::projection::mesh::check_faces(faces, positions.len())?;
    let mut used = vec![false; positions.len()];
    for &v in faces.iter().flatten() {
        used[v as usize] = true;
    }
    match (0..positions.len()).find(|&i| used[i] && positions[i].iter().any(|c| !c.is_finite())) {
        None => Ok(()),
        Some(index) => {
            let [x, y, z] = positions[index];
            Err(Error::NonFinitePoint { what: "mesh vertex (in a face)".into(), index, x, y, z })
        }
    }
}

/// Builds the textured mesh of `positions` / `faces`: charts, flattening, packing, texel
/// samples coloured by `colour` (at most `params.batch_texels` per call, chart by chart, the
/// calls of about equal size, the charts facing the same camera together:
/// [`order::colouring_order`]), and the fills. `cameras` set the default texel size and the
/// colouring order. Errors: no faces, a face index out of range,
/// a non-finite vertex, bad parameters, a chart face too large for an atlas, a colour function
/// that returns the wrong counts or non-finite colours, or no texel seen by any photo.
pub fn build(
    positions: &[[f64; 3]],
    faces: &[[u32; 3]],
    cameras: &[Camera],
    params: &TextureParams,
    colour: &mut ColourFn<'_>,
) -> Result<(TexturedMesh, TextureStats)> {
    if faces.is_empty() {
        return Err(Error::invalid_param("faces", "the mesh has no faces: a texture atlas needs triangles"));
    }
    check_face_vertices(positions, faces)?;
    params.validate(faces.len())?;

    let face_normals = charts::face_normals(positions, faces);
    let adjacency = charts::adjacency(faces);
    let base = charts::segment(&face_normals, &adjacency, params.max_cone_deg.to_radians());
    let flat: Vec<(charts::Chart, unwrap::ChartUv)> = base
        .into_par_iter()
        .map(|c| {
            let uv = unwrap::project_chart(positions, faces, &c);
            (c, uv)
        })
        .collect();
    let chart_area: f64 = flat
        .iter()
        .flat_map(|(_, uv)| uv.corners.iter())
        .map(|q| ((q[1][0] - q[0][0]) * (q[2][1] - q[0][1]) - (q[1][1] - q[0][1]) * (q[2][0] - q[0][0])).abs() / 2.0)
        .sum();
    let vertex_normals = crate::projection::mesh::vertex_normals(positions, faces);
    let footprint = match params.texel_size {
        Some(_) => None,
        None => texel_size::finest_footprint(positions, &vertex_normals, cameras, params.footprint_percentile),
    };
    let mut texel = texel_size::choose(params.texel_size, footprint, chart_area, params.max_texels)?;

    // Lay out; a budget counts covered texels, which edges add to the area's estimate: raise the
    // texel size until the count fits.
    let mut laid;
    let mut attempt = 0;
    loop {
        let estimate = chart_area / (texel * texel);
        if estimate > MAX_CHART_TEXELS {
            return Err(Error::invalid_param(
                "texel_size",
                format!(
                    "a texel size of {texel:.4e} gives about {estimate:.3e} texels inside charts, more than {MAX_CHART_TEXELS:.3e}; \
                     raise it or give max_texels"
                ),
            ));
        }
        // Charts at most a third of the side of a square holding all texels: large round charts
        // waste the corners of their rectangles and shelf-pack poorly.
        let max_side = ((estimate.sqrt() / 3.0).ceil() as u32).clamp(64, params.max_texture_size);
        laid = layout::lay_out(positions, faces, &adjacency, &flat, texel, params.max_texture_size, max_side)?;
        let covered: u64 = laid.iter().map(|l| l.texels).sum();
        match params.max_texels {
            Some(b) if covered > b => {
                attempt += 1;
                if attempt > 8 {
                    return Err(Error::invalid_param(
                        "max_texels",
                        format!(
                            "{b} texels cannot hold the {} charts: {covered} needed at a texel size of {texel:.4e}",
                            laid.len()
                        ),
                    ));
                }
                texel *= (covered as f64 / b as f64).sqrt() * 1.02;
            }
            _ => break,
        }
    }

    let sizes: Vec<(u32, u32)> = laid.iter().map(|l| (l.width, l.height)).collect();
    let (placements, atlas_sizes) = pack::pack(&sizes, params.max_texture_size)?;

    // Wedge UVs.
    let mut face_uvs = vec![[[0f32; 2]; 3]; faces.len()];
    let mut face_atlas = vec![0u32; faces.len()];
    for (l, p) in laid.iter().zip(&placements) {
        let (w, h) = atlas_sizes[p.atlas as usize];
        for (&f, q) in l.chart.faces.iter().zip(&l.corners) {
            face_uvs[f as usize] =
                q.map(|c| [((c[0] + p.x as f64) / w as f64) as f32, ((c[1] + p.y as f64) / h as f64) as f32]);
            face_atlas[f as usize] = p.atlas;
        }
    }
    // The stretch of the parametrisation as laid out (f64 texel coordinates), over the faces
    // that have area: a face without a normal carries no texels and is counted apart
    // (`degenerate_faces`). Measured on the f32 UVs instead, a sliver whose height is below the
    // UV's rounding step (a few 1e-4 texel in an 8192 atlas) reads as flattened to a line,
    // though its planar projection keeps its shape; that rounding is reported on its own.
    let worst_stretch = laid
        .iter()
        .filter(|l| !l.chart.collapsed)
        .flat_map(|l| l.chart.faces.iter().zip(&l.corners))
        .filter(|&(&f, _)| face_normals[f as usize].is_some())
        .map(|(&f, q)| {
            let p3 = faces[f as usize].map(|v| positions[v as usize]);
            let uv = q.map(|c| [c[0] * texel, c[1] * texel]);
            // A face with a normal has area by the same test (`face_normals` measures against the
            // longest edge, `singular_values` against the longer of two), so `None` cannot occur;
            // were it to, it would show as an infinite stretch, not be dropped.
            unwrap::face_stretch(p3, uv).unwrap_or(f64::INFINITY)
        })
        .fold(1.0, f64::max);
    let stored_uvs = &face_uvs;
    let uv_rounding_texels = laid
        .iter()
        .zip(&placements)
        .flat_map(|(l, p)| {
            let (w, h) = atlas_sizes[p.atlas as usize];
            l.chart.faces.iter().zip(&l.corners).flat_map(move |(&f, q)| {
                let stored = stored_uvs[f as usize];
                (0..3).map(move |k| {
                    let du = stored[k][0] as f64 * w as f64 - (q[k][0] + p.x as f64);
                    let dv = stored[k][1] as f64 * h as f64 - (q[k][1] + p.y as f64);
                    du.abs().max(dv.abs())
                })
            })
        })
        .fold(0.0, f64::max);

    // Texel samples, coloured in batches of whole charts (a chart larger than a batch in parts),
    // the charts that face the same photos together, the batches of about equal size.
    let order = order::colouring_order(&laid, positions, faces, cameras);
    let all_chart_texels: u64 = laid.iter().map(|l| l.texels).sum();
    let n_batches = all_chart_texels.div_ceil(params.batch_texels as u64).max(1);
    // A sixteenth over the even share: whole charts then fill `n_batches` calls, not one more.
    let even = all_chart_texels.div_ceil(n_batches);
    let batch_texels = (even + even / 16).min(params.batch_texels as u64).max(1) as usize;
    let mut colours: Vec<Vec<[f32; 3]>> =
        atlas_sizes.iter().map(|&(w, h)| vec![[0f32; 3]; w as usize * h as usize]).collect();
    let mut states: Vec<Vec<u8>> = atlas_sizes.iter().map(|&(w, h)| vec![EMPTY; w as usize * h as usize]).collect();
    let mut colour_batches = 0;
    let mut seen_sum = [0f64; 3];
    let mut seen_count = 0u64;
    let mut start = 0;
    while start < laid.len() {
        let mut end = start + 1;
        let mut total = laid[order[start]].texels;
        while end < laid.len() && total + laid[order[end]].texels <= batch_texels as u64 {
            total += laid[order[end]].texels;
            end += 1;
        }
        let group: Vec<ChartPoints> = order[start..end]
            .par_iter()
            .map(|&c| {
                surface_points(
                    &laid[c],
                    placements[c],
                    atlas_sizes[placements[c].atlas as usize].0,
                    positions,
                    faces,
                    &face_normals,
                    &vertex_normals,
                )
            })
            .collect();
        let targets: Vec<(u32, u32)> = group.iter().flat_map(|g| g.0.iter().copied()).collect();
        let points: Vec<[f64; 3]> = group.iter().flat_map(|g| g.1.iter().copied()).collect();
        let normals: Vec<[f32; 3]> = group.iter().flat_map(|g| g.2.iter().copied()).collect();
        drop(group);
        for ((t, p), n) in
            targets.chunks(batch_texels).zip(points.chunks(batch_texels)).zip(normals.chunks(batch_texels))
        {
            let (rgb, seen) = colour(p, n)?;
            colour_batches += 1;
            if rgb.len() != p.len() || seen.len() != p.len() {
                return Err(Error::invalid_param(
                    "colour",
                    format!(
                        "the colour function returned {} colours and {} seen flags for {} texels",
                        rgb.len(),
                        seen.len(),
                        p.len()
                    ),
                ));
            }
            for ((&(a, i), c), s) in t.iter().zip(rgb).zip(seen) {
                if c.iter().any(|v| !v.is_finite()) {
                    return Err(Error::invalid_param(
                        "colour",
                        format!("the colour function returned a non-finite colour {c:?}"),
                    ));
                }
                let (a, i) = (a as usize, i as usize);
                if s {
                    let c = c.map(|v| v.clamp(0.0, 1.0));
                    colours[a][i] = c;
                    states[a][i] = KNOWN;
                    for k in 0..3 {
                        seen_sum[k] += c[k] as f64;
                    }
                    seen_count += 1;
                } else {
                    states[a][i] = UNSEEN;
                }
            }
        }
        start = end;
    }
    if seen_count == 0 {
        return Err(Error::invalid_param(
            "colour",
            "no texel was seen by any photo: the atlas would hold no photo colour (check cameras and masks)",
        ));
    }
    let chart_texels: u64 = states.iter().flatten().filter(|&&s| s != EMPTY).count() as u64;
    let unseen_texels: u64 = states.iter().flatten().filter(|&&s| s == UNSEEN).count() as u64;

    // Unseen texels from their own chart, then gutters, then push-pull for the rest.
    let mut unseen_filled_from_chart = 0u64;
    for (l, p) in laid.iter().zip(&placements) {
        let a = p.atlas as usize;
        let w = atlas_sizes[a].0;
        unseen_filled_from_chart +=
            fill::flood(&mut colours[a], &mut states[a], w, (p.x, p.y, l.width, l.height), UNSEEN, usize::MAX) as u64;
    }
    let fallback = seen_sum.map(|s| (s / seen_count as f64) as f32);
    let atlases: Vec<Atlas> = colours
        .into_par_iter()
        .zip(states.into_par_iter())
        .zip(atlas_sizes.par_iter())
        .map(|((mut c, mut s), &(w, h))| {
            for v in s.iter_mut() {
                if *v == UNSEEN {
                    *v = EMPTY;
                }
            }
            fill::flood(&mut c, &mut s, w, (0, 0, w, h), EMPTY, 2 * GUTTER as usize);
            fill::push_pull(&mut c, &s, w, h, fallback);
            let pixels = if params.depth16 {
                AtlasPixels::Rgb16(c.iter().flatten().map(|&v| (v.clamp(0.0, 1.0) * 65535.0).round() as u16).collect())
            } else {
                AtlasPixels::Rgb8(c.iter().flatten().map(|&v| (v.clamp(0.0, 1.0) * 255.0).round() as u8).collect())
            };
            Atlas { width: w, height: h, pixels }
        })
        .collect();

    let all_texels: u64 = atlas_sizes.iter().map(|&(w, h)| w as u64 * h as u64).sum();
    let stats = TextureStats {
        texel_size: texel,
        footprint,
        atlas_sizes,
        chart_count: laid.len(),
        fill_ratio: chart_texels as f64 / all_texels as f64,
        chart_texels,
        worst_stretch,
        uv_rounding_texels,
        unseen_texels,
        unseen_filled_from_chart,
        colour_batches,
        degenerate_faces: face_normals.iter().filter(|n| n.is_none()).count(),
        non_manifold_edges: adjacency.non_manifold_edges,
        border_edges: adjacency.border_edges,
    };
    // A vertex whose faces cancel (or that no face uses) has no normal; the writers need a unit one.
    let normals = vertex_normals.into_iter().map(|n| if n == [0.0; 3] { [0.0, 0.0, 1.0] } else { n }).collect();
    let mesh =
        TexturedMesh { positions: positions.to_vec(), normals, faces: faces.to_vec(), face_uvs, face_atlas, atlases };
    mesh.validate().map_err(|e| Error::invalid_param("texture", format!("internal inconsistency: {e}")))?;
    Ok((mesh, stats))
}

/// One chart's covered texels as (atlas, texel index) targets with their surface points and unit
/// normals (interpolated vertex normals; the face normal, then the chart axis, where those cancel).
/// A chart's texel targets (atlas, texel index), surface points and unit normals.
type ChartPoints = (Vec<(u32, u32)>, Vec<[f64; 3]>, Vec<[f32; 3]>);

fn surface_points(
    l: &LaidChart,
    p: pack::Placement,
    atlas_width: u32,
    positions: &[[f64; 3]],
    faces: &[[u32; 3]],
    face_normals: &[Option<[f64; 3]>],
    vertex_normals: &[[f32; 3]],
) -> ChartPoints {
    let samples = l.samples();
    let mut targets = Vec::with_capacity(samples.len());
    let mut points = Vec::with_capacity(samples.len());
    let mut normals = Vec::with_capacity(samples.len());
    for s in samples {
        let (x, y) = (s.texel % l.width + p.x, s.texel / l.width + p.y);
        targets.push((p.atlas, y * atlas_width + x));
        let f = l.chart.faces[s.face as usize] as usize;
        let w = s.bary.map(|v| v as f64);
        let corners = faces[f].map(|v| v as usize);
        let mut point = [0.0; 3];
        let mut normal = [0.0; 3];
        for k in 0..3 {
            let (pk, nk) = (positions[corners[k]], vertex_normals[corners[k]]);
            for d in 0..3 {
                point[d] += w[k] * pk[d];
                normal[d] += w[k] * nk[d] as f64;
            }
        }
        let len = norm(normal);
        let unit = if len > 1e-9 { scale(normal, 1.0 / len) } else { face_normals[f].unwrap_or(l.chart.axis) };
        debug_assert!(dot(unit, unit) > 0.5);
        points.push(point);
        normals.push(unit.map(|v| v as f32));
    }
    (targets, points, normals)
}
