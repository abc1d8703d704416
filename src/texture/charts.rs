//! Charts: the mesh cut into connected pieces whose face normals lie within a cone round the
//! chart's axis (the seed face's normal), so a planar projection along the axis never flips a
//! face and stretches it by at most `1 / cos(cone)`.
//!
//! Two faces are neighbours only across an edge that exactly two faces share: a border edge, a
//! non-manifold edge (three or more faces) and an edge between duplicated vertices (same position,
//! other index) all cut charts. Faces without a normal (zero area, collinear corners, repeated
//! indices, non-finite cross product) join a neighbouring chart; those with no charted neighbour
//! share one collapsed chart whose corners all map to one texel.

use std::collections::VecDeque;

/// One chart: its faces (indices into the mesh's faces, in the order they were grown) and the
/// unit axis it is projected along.
#[derive(Debug, Clone, PartialEq)]
pub struct Chart {
    pub faces: Vec<u32>,
    pub axis: [f64; 3],
    /// Every corner maps to one texel (the chart of faces that have no area and no neighbour).
    pub collapsed: bool,
}

/// Face-to-face adjacency across edges shared by exactly two faces, as compressed rows.
#[derive(Debug, Clone)]
pub struct Adjacency {
    offsets: Vec<u32>,
    neighbours: Vec<u32>,
    /// Edges with three or more faces.
    pub non_manifold_edges: usize,
    /// Edges with one face.
    pub border_edges: usize,
}

impl Adjacency {
    /// The faces across face `f`'s two-face edges.
    pub fn of(&self, f: u32) -> &[u32] {
        &self.neighbours[self.offsets[f as usize] as usize..self.offsets[f as usize + 1] as usize]
    }
}

/// Unit face normals (counter-clockwise winding); `None` for a face with no usable normal: a
/// repeated index, a non-finite corner, or corners so nearly collinear that the cross product is
/// below `1e-12` of the squared longest edge.
pub fn face_normals(positions: &[[f64; 3]], faces: &[[u32; 3]]) -> Vec<Option<[f64; 3]>> {
    faces
        .iter()
        .map(|f| {
            if f[0] == f[1] || f[1] == f[2] || f[0] == f[2] {
                return None;
            }
            let [a, b, c] = f.map(|i| positions[i as usize]);
            let e1 = sub(b, a);
            let e2 = sub(c, a);
            let n = cross(e1, e2);
            let len = norm(n);
            let longest = dot(e1, e1).max(dot(e2, e2)).max(dot(sub(c, b), sub(c, b)));
            (len.is_finite() && len > 1e-12 * longest).then(|| scale(n, 1.0 / len))
        })
        .collect()
}

/// The adjacency of `faces` across edges shared by exactly two distinct faces.
pub fn adjacency(faces: &[[u32; 3]]) -> Adjacency {
    let mut edges: Vec<(u64, u32)> = Vec::with_capacity(faces.len() * 3);
    for (i, f) in faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            if a != b {
                edges.push((crate::projection::mesh::undirected_edge_key(a, b), i as u32));
            }
        }
    }
    edges.sort_unstable();
    let mut pairs: Vec<(u32, u32)> = Vec::new();
    let (mut non_manifold_edges, mut border_edges) = (0, 0);
    let mut i = 0;
    while i < edges.len() {
        let mut j = i + 1;
        while j < edges.len() && edges[j].0 == edges[i].0 {
            j += 1;
        }
        match j - i {
            1 => border_edges += 1,
            2 if edges[i].1 != edges[i + 1].1 => {
                pairs.push((edges[i].1, edges[i + 1].1));
                pairs.push((edges[i + 1].1, edges[i].1));
            }
            2 => {}
            _ => non_manifold_edges += 1,
        }
        i = j;
    }
    pairs.sort_unstable();
    pairs.dedup();
    let mut offsets = vec![0u32; faces.len() + 1];
    for &(a, _) in &pairs {
        offsets[a as usize + 1] += 1;
    }
    for k in 0..faces.len() {
        offsets[k + 1] += offsets[k];
    }
    Adjacency { offsets, neighbours: pairs.into_iter().map(|(_, b)| b).collect(), non_manifold_edges, border_edges }
}

/// Grows charts from seeds in face order: a face joins the chart of a neighbour when its normal
/// is within `max_cone_rad` of that chart's axis (the seed's normal). Deterministic.
pub fn segment(normals: &[Option<[f64; 3]>], adjacency: &Adjacency, max_cone_rad: f64) -> Vec<Chart> {
    let n = normals.len();
    let cos_cone = max_cone_rad.cos();
    let mut chart_of = vec![u32::MAX; n];
    let mut charts: Vec<Chart> = Vec::new();
    let mut queue = VecDeque::new();
    for seed in 0..n {
        let Some(axis) = normals[seed] else { continue };
        if chart_of[seed] != u32::MAX {
            continue;
        }
        let id = charts.len() as u32;
        chart_of[seed] = id;
        let mut members = vec![seed as u32];
        queue.push_back(seed as u32);
        while let Some(f) = queue.pop_front() {
            for &g in adjacency.of(f) {
                if chart_of[g as usize] != u32::MAX {
                    continue;
                }
                if let Some(ng) = normals[g as usize]
                    && dot(ng, axis) >= cos_cone
                {
                    chart_of[g as usize] = id;
                    members.push(g);
                    queue.push_back(g);
                }
            }
        }
        charts.push(Chart { faces: members, axis, collapsed: false });
    }
    // Faces without a normal join a charted neighbour, in rounds so strips of them are reached.
    loop {
        let mut joined = Vec::new();
        for f in 0..n {
            if chart_of[f] == u32::MAX && normals[f].is_none() {
                if let Some(&g) = adjacency.of(f as u32).iter().find(|&&g| chart_of[g as usize] != u32::MAX) {
                    joined.push((f, chart_of[g as usize]));
                }
            }
        }
        if joined.is_empty() {
            break;
        }
        for (f, c) in joined {
            chart_of[f] = c;
            charts[c as usize].faces.push(f as u32);
        }
    }
    let orphans: Vec<u32> = (0..n as u32).filter(|&f| chart_of[f as usize] == u32::MAX).collect();
    if !orphans.is_empty() {
        charts.push(Chart { faces: orphans, axis: [0.0, 0.0, 1.0], collapsed: true });
    }
    charts
}

/// Splits `faces` (a subset of the mesh) into pieces connected through `adjacency`, each in
/// the order of `faces`.
pub fn components(faces: &[u32], adjacency: &Adjacency) -> Vec<Vec<u32>> {
    let mut member: std::collections::HashMap<u32, u32> = faces.iter().map(|&f| (f, u32::MAX)).collect();
    let mut out: Vec<Vec<u32>> = Vec::new();
    for &seed in faces {
        if member[&seed] != u32::MAX {
            continue;
        }
        let id = out.len() as u32;
        member.insert(seed, id);
        let mut piece = vec![seed];
        let mut k = 0;
        while k < piece.len() {
            let f = piece[k];
            k += 1;
            for &g in adjacency.of(f) {
                if member.get(&g) == Some(&u32::MAX) {
                    member.insert(g, id);
                    piece.push(g);
                }
            }
        }
        out.push(piece);
    }
    out
}

pub(crate) fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}
pub(crate) fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}
pub(crate) fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
}
pub(crate) fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}
pub(crate) fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    [a[0] * s, a[1] * s, a[2] * s]
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A unit cube as 12 triangles (outward winding), vertices shared.
    fn cube() -> (Vec<[f64; 3]>, Vec<[u32; 3]>) {
        let p: Vec<[f64; 3]> = (0..8).map(|i| [(i & 1) as f64, ((i >> 1) & 1) as f64, ((i >> 2) & 1) as f64]).collect();
        let quads = [[0, 2, 3, 1], [4, 5, 7, 6], [0, 1, 5, 4], [2, 6, 7, 3], [0, 4, 6, 2], [1, 3, 7, 5]];
        let f = quads.iter().flat_map(|q| [[q[0], q[1], q[2]], [q[0], q[2], q[3]]]).collect();
        (p, f)
    }

    #[test]
    fn a_cube_gives_six_charts_at_a_45_degree_cone() {
        let (p, f) = cube();
        let normals = face_normals(&p, &f);
        let adj = adjacency(&f);
        assert_eq!((adj.border_edges, adj.non_manifold_edges), (0, 0));
        let charts = segment(&normals, &adj, 45f64.to_radians());
        assert_eq!(charts.len(), 6);
        for c in &charts {
            assert_eq!(c.faces.len(), 2);
            for &g in &c.faces {
                assert!(dot(normals[g as usize].unwrap(), c.axis) > 0.999);
            }
        }
        // A cone wider than 90 degrees lets neighbouring sides merge.
        assert!(segment(&normals, &adj, 95f64.to_radians()).len() < 6);
    }

    #[test]
    fn non_manifold_edges_cut_and_degenerate_faces_join_a_neighbour() {
        // Three faces on edge (0, 1), plus a zero-area face on edge (1, 2) and a lone one.
        let p = vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.5, 1.0, 0.0],
            [0.5, -1.0, 0.0],
            [0.5, 0.0, 1.0],
            [0.75, 0.5, 0.0],
            [9.0, 9.0, 9.0],
        ];
        let f = vec![[0, 1, 2], [1, 0, 3], [0, 1, 4], [1, 5, 2], [6, 6, 6]];
        let normals = face_normals(&p, &f);
        assert!(normals[4].is_none());
        let adj = adjacency(&f);
        assert_eq!(adj.non_manifold_edges, 1);
        assert!(adj.of(0).iter().all(|&g| g == 3));
        let charts = segment(&normals, &adj, 60f64.to_radians());
        let mut all: Vec<u32> = charts.iter().flat_map(|c| c.faces.clone()).collect();
        all.sort();
        assert_eq!(all, vec![0, 1, 2, 3, 4]);
        let c3 = charts.iter().find(|c| c.faces.contains(&3)).unwrap();
        assert!(c3.faces.contains(&0) && !c3.collapsed);
        assert!(charts.iter().any(|c| c.collapsed && c.faces == vec![4]));
    }

    #[test]
    fn components_follow_two_face_edges() {
        let (_, f) = cube();
        let adj = adjacency(&f);
        assert_eq!(components(&[0, 1, 2, 3], &adj).len(), 2);
        assert_eq!(components(&[0, 1], &adj), vec![vec![0, 1]]);
    }
}
