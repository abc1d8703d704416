//! Chart layout at one texel size: each chart's rectangle (content, one texel of conservative
//! coverage and the gutter on every side), checked by rasterising. A chart that overlaps itself
//! or is larger than an atlas is split in two at the median of its faces along its longer side
//! (then into connected pieces), until every piece fits and none overlaps; a single face never
//! overlaps, so this ends.

use rayon::prelude::*;

use super::charts::{Adjacency, Chart, components};
use super::sample::{TexelSample, rasterise};
use super::unwrap::{ChartUv, project_chart};
use crate::error::{Error, Result};

/// Texels of gutter on each side of a chart's rectangle (so 2 x this between two charts).
pub const GUTTER: u32 = 4;
/// Content starts this far into the rectangle: the gutter plus the conservative rings (texel
/// centres up to 1.414 texels from a face).
pub const MARGIN: u32 = GUTTER + 2;

/// A chart placed in its own rectangle at the chosen texel size.
#[derive(Debug, Clone)]
pub struct LaidChart {
    pub chart: Chart,
    /// Per face, per corner: texel coordinates within the rectangle (column, row).
    pub corners: Vec<[[f64; 2]; 3]>,
    pub width: u32,
    pub height: u32,
    /// Texels its faces cover.
    pub texels: u64,
}

impl LaidChart {
    /// The covered texels (rasterised again: the layout keeps counts, not samples).
    pub fn samples(&self) -> Vec<TexelSample> {
        rasterise(&self.corners, self.width, self.height).unwrap_or_default()
    }
}

enum Outcome {
    Done(LaidChart),
    Split(Vec<(Chart, ChartUv)>),
}

/// Lays out `charts` (with their flattenings) at `texel_size`, every rectangle at most
/// `max_size` on a side; the result keeps the input order, a split chart's pieces in its place.
pub fn lay_out(
    positions: &[[f64; 3]],
    faces: &[[u32; 3]],
    adjacency: &Adjacency,
    charts: &[(Chart, ChartUv)],
    texel_size: f64,
    max_size: u32,
) -> Result<Vec<LaidChart>> {
    // Each item carries its path in the split tree (input index, then piece indices), so that
    // sorting by path puts a split chart's pieces in its place whatever the rounds.
    let mut work: Vec<(Vec<u32>, Chart, ChartUv)> =
        charts.iter().enumerate().map(|(i, (c, u))| (vec![i as u32], c.clone(), u.clone())).collect();
    let mut done: Vec<(Vec<u32>, LaidChart)> = Vec::new();
    while !work.is_empty() {
        let outcomes: Vec<Result<Outcome>> =
            work.par_iter().map(|(_, c, uv)| place(positions, faces, adjacency, c, uv, texel_size, max_size)).collect();
        let mut next = Vec::new();
        for (outcome, (path, _, _)) in outcomes.into_iter().zip(work) {
            match outcome? {
                Outcome::Done(l) => done.push((path, l)),
                Outcome::Split(pieces) => {
                    for (j, (c, u)) in pieces.into_iter().enumerate() {
                        let mut p = path.clone();
                        p.push(j as u32);
                        next.push((p, c, u));
                    }
                }
            }
        }
        work = next;
    }
    done.sort_by(|a, b| a.0.cmp(&b.0));
    Ok(done.into_iter().map(|(_, l)| l).collect())
}

fn place(
    positions: &[[f64; 3]],
    faces: &[[u32; 3]],
    adjacency: &Adjacency,
    chart: &Chart,
    uv: &ChartUv,
    texel_size: f64,
    max_size: u32,
) -> Result<Outcome> {
    let (corners, width, height) = if chart.collapsed {
        let c = MARGIN as f64 + 0.5;
        let side = (2 * MARGIN + 1) as f64;
        (vec![[[c, c]; 3]; chart.faces.len()], side, side)
    } else {
        let corners: Vec<[[f64; 2]; 3]> = uv
            .corners
            .iter()
            .map(|f| {
                f.map(|p| {
                    [(p[0] - uv.min[0]) / texel_size + MARGIN as f64, (p[1] - uv.min[1]) / texel_size + MARGIN as f64]
                })
            })
            .collect();
        let size = |k: usize| ((uv.max[k] - uv.min[k]) / texel_size).ceil() + 2.0 * MARGIN as f64;
        (corners, size(0).max(1.0), size(1).max(1.0))
    };
    if width > max_size as f64 || height > max_size as f64 {
        if chart.faces.len() == 1 {
            return Err(Error::invalid_param(
                "texel_size",
                format!(
                    "face {} alone needs {width} x {height} texels at a texel size of {texel_size:.4e}, more than the \
                     maximum texture size {max_size}; raise the texel size or the maximum texture size",
                    chart.faces[0]
                ),
            ));
        }
        return Ok(Outcome::Split(split(positions, faces, adjacency, chart, uv)));
    }
    let (width, height) = (width as u32, height as u32);
    match rasterise(&corners, width, height) {
        Ok(samples) => {
            Ok(Outcome::Done(LaidChart { chart: chart.clone(), corners, width, height, texels: samples.len() as u64 }))
        }
        Err(_) if chart.faces.len() > 1 => Ok(Outcome::Split(split(positions, faces, adjacency, chart, uv))),
        Err(o) => {
            Err(Error::invalid_param("mesh", format!("face {} overlaps itself in its chart ({o:?})", chart.faces[0])))
        }
    }
}

/// Halves a chart at the median of its faces' centres along its longer side, then splits each
/// half into connected pieces; each piece keeps the chart's axis.
fn split(
    positions: &[[f64; 3]],
    faces: &[[u32; 3]],
    adjacency: &Adjacency,
    chart: &Chart,
    uv: &ChartUv,
) -> Vec<(Chart, ChartUv)> {
    let k = if uv.max[0] - uv.min[0] >= uv.max[1] - uv.min[1] { 0 } else { 1 };
    let mut by_centre: Vec<(f64, usize)> =
        uv.corners.iter().enumerate().map(|(i, c)| ((c[0][k] + c[1][k] + c[2][k]) / 3.0, i)).collect();
    by_centre.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let half = by_centre.len() / 2;
    let mut halves = [Vec::new(), Vec::new()];
    for (rank, &(_, i)) in by_centre.iter().enumerate() {
        halves[(rank >= half) as usize].push(i);
    }
    let mut pieces = Vec::new();
    for mut h in halves {
        h.sort_unstable();
        let subset: Vec<u32> = h.iter().map(|&i| chart.faces[i]).collect();
        for piece in components(&subset, adjacency) {
            let c = Chart { faces: piece, axis: chart.axis, collapsed: chart.collapsed };
            let u = project_chart(positions, faces, &c);
            pieces.push((c, u));
        }
    }
    pieces
}
